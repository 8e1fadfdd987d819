//! Rendering throughput: frames per second of GS, sharp RS, blurry RS and luminance renders.
use std::time::Instant;

use serde::Serialize;

use crate::sim::builtin::scene_or_file;
use crate::sim::render::{render, View};
use crate::sim::spec::{BuildOptions, SpecError};
use crate::timing::RowTiming;

/// What to measure.
#[derive(Clone, Debug, PartialEq)]
pub struct BenchRenderOptions {
    /// Built-in scene name or spec file.
    pub scene: String,
    /// Render size (default: the scene's, 970×625 for built-ins).
    pub width: Option<usize>,
    pub height: Option<usize>,
    /// Frames per mode (after one warm-up frame).
    pub frames: usize,
    /// Time of the first frame and the step between frames, µs.
    pub t0_us: i64,
    pub frame_interval_us: i64,
    pub readout_us: i64,
    /// Exposure of the blurry renders, µs.
    pub exposure_us: i64,
}

impl Default for BenchRenderOptions {
    fn default() -> Self {
        Self {
            scene: "demo".into(),
            width: None,
            height: None,
            frames: 10,
            t0_us: 100_000,
            frame_interval_us: 6_250,
            readout_us: 6_000,
            exposure_us: 20_000,
        }
    }
}

/// Frames per second of each mode.
#[derive(Clone, Debug, Serialize)]
pub struct BenchRenderReport {
    pub scene: String,
    pub width: usize,
    pub height: usize,
    pub threads: usize,
    pub frames: usize,
    /// Building the scene (rasterising procedural textures, mip pyramids).
    pub build_ms: f64,
    pub gs: Rate,
    pub rs: Rate,
    pub blurry_rs: Rate,
    pub luma: Rate,
    /// Mean time samples per row of the blurry renders.
    pub blurry_samples_per_row: f64,
    /// The largest motion between neighbouring time samples seen, px.
    pub blurry_max_spacing_px: f64,
}

/// Throughput of one mode.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Rate {
    /// Frames per second, wall clock, all threads.
    pub fps: f64,
    /// CPU time per frame summed over threads, ms (Linux; 10 ms resolution per run): on a
    /// shared machine this is the stable figure, wall-clock rates depend on the other load.
    pub cpu_ms_per_frame: Option<f64>,
}

/// Measures every mode on the same frame times.
pub fn bench_render(o: &BenchRenderOptions) -> Result<BenchRenderReport, SpecError> {
    let started = Instant::now();
    let scene = scene_or_file(
        &o.scene,
        &BuildOptions {
            width: o.width,
            height: o.height,
            ..BuildOptions::default()
        },
    )?;
    let build_ms = started.elapsed().as_secs_f64() * 1e3;
    let view = View::of(&scene);
    let h = scene.height as u32;
    let timing = |k: usize, readout: i64, exposure: i64| {
        RowTiming::new(
            h,
            o.t0_us + k as i64 * o.frame_interval_us,
            readout,
            exposure,
        )
        .expect("valid bench timing")
    };
    let frames = o.frames.max(1);
    let mut blurry_samples = 0u64;
    let mut spacing = 0.0f64;
    let fps = |readout: i64,
               exposure: i64,
               luma: bool,
               stats: &mut dyn FnMut(crate::sim::RenderStats)| {
        let run = |k: usize| {
            let t = timing(k, readout, exposure);
            if luma {
                render::<1>(&scene, &view, &t)
                    .expect("timing made for the scene")
                    .1
            } else {
                render::<3>(&scene, &view, &t)
                    .expect("timing made for the scene")
                    .1
            }
        };
        run(0);
        let cpu0 = crate::cpu_time::process();
        let start = Instant::now();
        for k in 1..=frames {
            stats(run(k));
        }
        let wall = start.elapsed().as_secs_f64();
        let cpu = crate::cpu_time::process()
            .zip(cpu0)
            .map(|(b, a)| b.saturating_sub(a).as_secs_f64() * 1e3 / frames as f64);
        Rate {
            fps: frames as f64 / wall,
            cpu_ms_per_frame: cpu,
        }
    };
    let gs = fps(0, 0, false, &mut |_| {});
    let rs = fps(o.readout_us, 0, false, &mut |_| {});
    let blurry_rs = fps(o.readout_us, o.exposure_us, false, &mut |s| {
        blurry_samples += s.samples;
        spacing = spacing.max(s.max_spacing_px);
    });
    let luma = fps(0, 0, true, &mut |_| {});
    Ok(BenchRenderReport {
        scene: scene.name.clone(),
        width: scene.width,
        height: scene.height,
        threads: rayon::current_num_threads(),
        frames,
        build_ms,
        gs,
        rs,
        blurry_rs,
        luma,
        blurry_samples_per_row: blurry_samples as f64 / (frames * scene.height) as f64,
        blurry_max_spacing_px: spacing,
    })
}
