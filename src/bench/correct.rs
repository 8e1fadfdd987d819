//! `evshutter bench-correct`: per-method timings on synthetic inputs built from the analytic
//! [`scene`](crate::correct::analytic_scene)s — a dense one (a textured plane moving everywhere, events thinned
//! evenly to a target count) and a mostly static one (a small disc moving over a still
//! background), each corrected with and without skipping.
use std::time::Instant;

use evshutter_rig::{EventBuffer, Geometry};
use serde::Serialize;

use crate::correct::alignment::EventToFrame;
use crate::correct::analytic_scene::{AnalyticLayer, AnalyticScene, AnalyticTexture, Disc, Motion};
use crate::correct::{
    Contrast, CorrectError, Correction, CorrectionInput, Corrector, Method, Options,
};
use crate::image::FloatImage;
use crate::timing::RowTiming;

/// One synthetic frame with its events.
pub struct BenchScene {
    pub name: &'static str,
    pub rs: FloatImage,
    pub timing: RowTiming,
    pub events: EventBuffer,
    pub alignment: EventToFrame,
    pub contrast: Contrast,
    pub log_eps: f32,
    pub t_ref_us: i64,
}

impl BenchScene {
    pub fn input(&self) -> CorrectionInput<'_> {
        CorrectionInput {
            rs: &self.rs,
            timing: self.timing,
            events: self.events.as_slice(),
            t_ref_us: self.t_ref_us,
            contrast: self.contrast,
            log_eps: self.log_eps,
            alignment: &self.alignment,
        }
    }
}

const READOUT_US: i64 = 6_000;
const EXPOSURE_US: i64 = 2_000;
const T0_US: i64 = 1_000_000;

fn build(name: &'static str, scene: AnalyticScene, max_events: Option<usize>) -> BenchScene {
    let (w, h) = (scene.width, scene.height);
    let timing = RowTiming::new(h as u32, T0_US, READOUT_US, EXPOSURE_US).expect("valid timing");
    let contrast = Contrast::symmetric(0.2);
    let log_eps = 1e-3;
    let (s, e) = timing.span_us();
    let mut events = scene.events(s, e, contrast, log_eps, 100);
    if let Some(n) = max_events.filter(|&n| n < events.len()) {
        // Thin evenly: the same spatial and temporal structure, fewer events.
        let mut kept = EventBuffer::with_capacity(n);
        let step = events.len() as f64 / n as f64;
        for k in 0..n {
            let i = (k as f64 * step) as usize;
            kept.push(events.x[i], events.y[i], events.t[i], events.on[i]);
        }
        events = kept;
    }
    BenchScene {
        name,
        rs: scene.render_rs(&timing, 8),
        timing,
        events,
        alignment: EventToFrame::identity(Geometry::new(w as u16, h as u16), w, h)
            .expect("equal sizes"),
        contrast,
        log_eps,
        t_ref_us: timing.middle_mid_us(),
    }
}

/// A textured plane moving diagonally over the whole frame, its events thinned to `events`.
/// Frame sizes the synthetic bench scenes can be built at (a scene of fewer than 16 rows or
/// columns has no tiles to time), as `--width`/`--height` errors.
pub fn check_scene_size(width: usize, height: usize) -> Result<(), String> {
    const RANGE: std::ops::RangeInclusive<usize> = 16..=8192;
    for (name, v) in [("--width", width), ("--height", height)] {
        if !RANGE.contains(&v) {
            return Err(format!("{name} {v}: must be 16..=8192 pixels"));
        }
    }
    Ok(())
}

pub fn dense_scene(width: usize, height: usize, events: usize) -> BenchScene {
    let motion = Motion {
        velocity: [400.0, 150.0],
        acceleration: [0.0; 2],
        t0_us: T0_US + READOUT_US / 2,
    };
    build(
        "dense",
        AnalyticScene::translating(width, height, 21, motion),
        Some(events),
    )
}

/// A still background with a small disc (radius height/16) moving across it at 800 px/s: most
/// tiles see no event at all, and the events are those of the few moving pixels.
pub fn static_scene(width: usize, height: usize) -> BenchScene {
    let scene = AnalyticScene {
        width,
        height,
        background: AnalyticLayer {
            texture: AnalyticTexture::new(22),
            motion: Motion::still(),
        },
        disc: Some(Disc {
            layer: AnalyticLayer {
                texture: AnalyticTexture::new(23),
                motion: Motion {
                    velocity: [800.0, 200.0],
                    acceleration: [0.0; 2],
                    t0_us: T0_US + READOUT_US / 2,
                },
            },
            centre: [width as f64 * 0.3, height as f64 * 0.4],
            radius: height as f64 / 16.0,
        }),
    };
    build("mostly static", scene, None)
}

/// Timings of one method on one scene.
#[derive(Clone, Debug, Serialize)]
pub struct MethodTiming {
    pub scene: String,
    pub method: Method,
    pub skip: bool,
    pub width: usize,
    pub height: usize,
    pub events: usize,
    pub repeats: usize,
    pub best_ms: f64,
    pub median_ms: f64,
    /// On-CPU time of all the process's threads per run (best and median): unlike wall time it
    /// does not grow when other processes share the cores. Idle rayon workers spin briefly
    /// before sleeping, which counts here too.
    pub cpu_best_ms: Option<f64>,
    pub cpu_median_ms: Option<f64>,
    pub tiles: usize,
    pub tiles_skipped: usize,
    pub pixels_changed: usize,
}

/// Runs `method` `repeats` times (after one warm-up) on a reused [`Corrector`]; the output of
/// every run is compared with the first so a timing never hides a changing result. Returns
/// the timings and the first correction.
pub fn time_method(
    scene: &BenchScene,
    method: Method,
    skip: bool,
    repeats: usize,
) -> Result<(MethodTiming, Correction), CorrectError> {
    let mut corrector = Corrector::new(Options {
        skip,
        ..Options::default()
    })?;
    let input = scene.input();
    let first = corrector.correct(method, &input)?;
    let mut times = Vec::with_capacity(repeats);
    let mut cpu = Vec::with_capacity(repeats);
    for _ in 0..repeats.max(1) {
        let cpu_start = crate::cpu_time::process();
        let start = Instant::now();
        let c = corrector.correct(method, &input)?;
        times.push(start.elapsed().as_secs_f64() * 1e3);
        if let (Some(a), Some(b)) = (cpu_start, crate::cpu_time::process()) {
            cpu.push(b.saturating_sub(a).as_secs_f64() * 1e3);
        }
        assert!(
            c.image == first.image,
            "{method}: output changed between runs"
        );
    }
    times.sort_by(f64::total_cmp);
    cpu.sort_by(f64::total_cmp);
    let complete = cpu.len() == times.len();
    let (w, h, _) = scene.rs.dims();
    Ok((
        MethodTiming {
            scene: scene.name.to_string(),
            method,
            skip,
            width: w,
            height: h,
            events: scene.events.len(),
            repeats: times.len(),
            best_ms: times[0],
            median_ms: times[times.len() / 2],
            cpu_best_ms: complete.then(|| cpu[0]),
            cpu_median_ms: complete.then(|| cpu[cpu.len() / 2]),
            tiles: first.stats.tiles,
            tiles_skipped: first.stats.tiles_skipped,
            pixels_changed: first.stats.pixels_changed,
        },
        first,
    ))
}
