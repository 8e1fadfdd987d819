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
    Contrast, CorrectError, Correction, CorrectionInput, CorrectionStats, Corrector, Denoise,
    Method, Options,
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

/// A frame size the synthetic bench scenes cannot be built at, named as the `--width` or
/// `--height` flag of the commands that take it.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{flag} {value}: must be {}..={} pixels", SCENE_SIZES.start(), SCENE_SIZES.end())]
pub struct SceneSizeError {
    pub flag: &'static str,
    pub value: usize,
}

/// Sides the synthetic bench scenes can be built at: a scene of fewer than 16 rows or columns
/// has no tiles to time.
pub const SCENE_SIZES: std::ops::RangeInclusive<usize> = 16..=8192;

/// Checks a frame size against [`SCENE_SIZES`].
pub fn check_scene_size(width: usize, height: usize) -> Result<(), SceneSizeError> {
    for (flag, value) in [("--width", width), ("--height", height)] {
        if !SCENE_SIZES.contains(&value) {
            return Err(SceneSizeError { flag, value });
        }
    }
    Ok(())
}

/// A textured plane moving diagonally over the whole frame, its events thinned to `events`.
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

/// Runs `method` `repeats` times (after one warm-up) on a reused [`Corrector`] with `denoise`
/// before it; the output of every run is compared with the first so a timing never hides a
/// changing result. Returns the timings and the first correction.
pub fn time_method(
    scene: &BenchScene,
    method: Method,
    skip: bool,
    denoise: Denoise,
    repeats: usize,
) -> Result<(MethodTiming, Correction), CorrectError> {
    let mut corrector = Corrector::new(Options {
        skip,
        denoise,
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

/// What `evshutter bench-correct` times.
#[derive(Clone, Debug)]
pub struct CorrectBenchConfig {
    pub width: usize,
    pub height: usize,
    /// Events of the dense scene (thinned evenly to this count).
    pub events: usize,
    /// Timed runs of `integrate`, `edi` and `none`; `warp` and `linear` get a fifth (at least
    /// 2), `net` 2.
    pub repeats: usize,
    pub methods: Vec<Method>,
    /// Only the dense scene (no skipping comparison on the mostly static one).
    pub dense_only: bool,
    /// Event denoising before each method (the library's default is off; the live preview and
    /// the offline commands run `auto`: the background-activity filter for `integrate`, `edi`).
    pub denoise: Denoise,
}

/// How much skipping still tiles saves one method on the mostly static scene.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct SkipSpeedup {
    pub method: Method,
    /// Best wall time without skipping / with it.
    pub wall: f64,
    /// The same in on-CPU time, where the platform measures it.
    pub cpu: Option<f64>,
}

/// Every timing of a `bench-correct` run.
#[derive(Clone, Debug)]
pub struct CorrectBenchReport {
    /// Per method: the dense scene, then (unless dense only) the mostly static one with and
    /// without skipping.
    pub rows: Vec<MethodTiming>,
    pub speedups: Vec<SkipSpeedup>,
    /// Each first correction's statistics, labelled with its scene and skipping, in run order.
    pub stats: Vec<(&'static str, CorrectionStats)>,
}

/// Why `bench-correct` stopped.
#[derive(Debug, thiserror::Error)]
pub enum BenchCorrectError {
    #[error(transparent)]
    Size(#[from] SceneSizeError),
    #[error("{method} on the {scene} scene")]
    Correct {
        method: Method,
        scene: &'static str,
        #[source]
        source: CorrectError,
    },
    /// Skipping tiles without events must not change a pixel.
    #[error("{method}: skipping changed the output on the mostly static scene")]
    SkipChanged { method: Method },
}

/// Timed runs of `method` out of `repeats` (the warping methods and the network are slower).
pub fn repeats_for(method: Method, repeats: usize) -> usize {
    match method {
        Method::Warp | Method::Linear => (repeats / 5).max(2),
        Method::Net => 2,
        _ => repeats,
    }
}

/// Builds the dense and the mostly static scene and times every method of `config` on them,
/// the static one with and without skipping (whose outputs must agree exactly).
pub fn run(config: &CorrectBenchConfig) -> Result<CorrectBenchReport, BenchCorrectError> {
    check_scene_size(config.width, config.height)?;
    let dense = dense_scene(config.width, config.height, config.events);
    let still = (!config.dense_only).then(|| static_scene(config.width, config.height));
    let mut report = CorrectBenchReport {
        rows: Vec::new(),
        speedups: Vec::new(),
        stats: Vec::new(),
    };
    let time = |scene: &BenchScene, method, skip, repeats| {
        time_method(scene, method, skip, config.denoise, repeats).map_err(|source| {
            BenchCorrectError::Correct {
                method,
                scene: scene.name,
                source,
            }
        })
    };
    for &method in &config.methods {
        let repeats = repeats_for(method, config.repeats);
        let (timing, c) = time(&dense, method, true, repeats)?;
        report.stats.push(("dense", c.stats));
        report.rows.push(timing);
        let Some(still) = &still else {
            continue;
        };
        let (with, a) = time(still, method, true, repeats)?;
        let (without, b) = time(still, method, false, repeats)?;
        if a.image != b.image {
            return Err(BenchCorrectError::SkipChanged { method });
        }
        report.stats.push(("mostly static, skipping", a.stats));
        report.stats.push(("mostly static, not skipping", b.stats));
        report.speedups.push(SkipSpeedup {
            method,
            wall: without.best_ms / with.best_ms,
            cpu: with
                .cpu_best_ms
                .zip(without.cpu_best_ms)
                .map(|(a, b)| b / a),
        });
        report.rows.push(with);
        report.rows.push(without);
    }
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_outside_the_scene_range_name_their_flag() {
        assert_eq!(check_scene_size(16, 8192), Ok(()));
        let e = check_scene_size(64, 5).unwrap_err();
        assert_eq!(e.to_string(), "--height 5: must be 16..=8192 pixels");
        assert_eq!(check_scene_size(0, 0).unwrap_err().flag, "--width");
    }

    #[test]
    fn every_method_is_timed_on_both_scenes_with_and_without_skipping() {
        let config = CorrectBenchConfig {
            width: 64,
            height: 48,
            events: 2_000,
            repeats: 1,
            methods: vec![Method::None, Method::Integrate],
            dense_only: false,
            denoise: Denoise::Off,
        };
        let r = run(&config).unwrap();
        let rows: Vec<(&str, Method, bool)> = r
            .rows
            .iter()
            .map(|t| (t.scene.as_str(), t.method, t.skip))
            .collect();
        assert_eq!(
            rows,
            [
                ("dense", Method::None, true),
                ("mostly static", Method::None, true),
                ("mostly static", Method::None, false),
                ("dense", Method::Integrate, true),
                ("mostly static", Method::Integrate, true),
                ("mostly static", Method::Integrate, false),
            ]
        );
        assert_eq!(r.stats.len(), 6);
        assert!(r.stats.iter().all(|(_, s)| s.denoise.is_none()));
        assert_eq!(r.speedups.len(), 2);
        assert!(r.speedups.iter().all(|s| s.wall > 0.0));
        assert!(r.rows[0].events <= 2_000);
        let dense = run(&CorrectBenchConfig {
            dense_only: true,
            ..config.clone()
        })
        .unwrap();
        assert_eq!(dense.rows.len(), 2);
        assert!(dense.speedups.is_empty());
        // `--denoise` reaches the corrections it times: the filter ran before `integrate` and
        // removed some of the evenly thinned events (isolated ones have no neighbour).
        let filtered = run(&CorrectBenchConfig {
            dense_only: true,
            denoise: Denoise::baf(),
            ..config.clone()
        })
        .unwrap();
        let (_, integrate) = &filtered.stats[1];
        let d = integrate.denoise.expect("the filter ran");
        assert_eq!((d.dt_us, d.examined), (500, filtered.rows[1].events));
        assert!(d.removed > 0, "{d:?}");
        assert!(matches!(
            run(&CorrectBenchConfig { width: 8, ..config }),
            Err(BenchCorrectError::Size(_))
        ));
        assert_eq!(repeats_for(Method::Warp, 20), 4);
        assert_eq!(repeats_for(Method::Linear, 3), 2);
        assert_eq!(repeats_for(Method::Edi, 20), 20);
    }
}
