//! `evshutter bench-render`: frames per second of the simulator's renderer (GS, sharp RS,
//! blurry RS, luminance) on a built-in scene or a spec file.
use anyhow::Result;
use clap::Args;
use evshutter::bench::render::{bench_render, BenchRenderOptions};

#[derive(Args)]
pub struct BenchRenderArgs {
    /// Built-in scene (translate, rotate, zoom, perspective, accelerate, oscillate, jerky,
    /// objects, illumination, static-mostly, demo) or a scene spec file (.toml).
    #[arg(long, default_value = "demo")]
    scene: String,
    /// Render width (the scene is scaled); default the scene's (970 for built-ins).
    #[arg(long)]
    width: Option<usize>,
    /// Render height; default the scene's, scaled like the width.
    #[arg(long)]
    height: Option<usize>,
    /// Frames per mode.
    #[arg(long, default_value_t = 10)]
    frames: usize,
    /// RS readout, µs.
    #[arg(long, default_value_t = 6_000)]
    readout_us: i64,
    /// Exposure of the blurry renders, µs.
    #[arg(long, default_value_t = 20_000)]
    exposure_us: i64,
    #[arg(long)]
    json: bool,
}

pub fn run(a: BenchRenderArgs) -> Result<()> {
    let r = bench_render(&BenchRenderOptions {
        scene: a.scene,
        width: a.width,
        height: a.height,
        frames: a.frames,
        readout_us: a.readout_us,
        exposure_us: a.exposure_us,
        ..BenchRenderOptions::default()
    })?;
    if a.json {
        outln!("{}", serde_json::to_string_pretty(&r)?);
        return Ok(());
    }
    outln!(
        "scene {} at {}x{}, {} threads, {} frames per mode (built in {:.0} ms)",
        r.scene,
        r.width,
        r.height,
        r.threads,
        r.frames,
        r.build_ms
    );
    let cpu = |r: &evshutter::bench::render::Rate| {
        r.cpu_ms_per_frame
            .map_or(String::new(), |c| format!(", {c:.1} CPU-ms per frame"))
    };
    outln!(
        "GS (sharp, RGB)             {:8.2} frames/s{}",
        r.gs.fps,
        cpu(&r.gs)
    );
    outln!(
        "RS (sharp, readout {} µs)  {:8.2} frames/s{}",
        a.readout_us,
        r.rs.fps,
        cpu(&r.rs)
    );
    outln!(
        "RS blurry ({} µs)         {:8.2} frames/s{} ({:.1} time samples per row, ≤ {:.2} px apart)",
        a.exposure_us,
        r.blurry_rs.fps,
        cpu(&r.blurry_rs),
        r.blurry_samples_per_row,
        r.blurry_max_spacing_px
    );
    outln!(
        "GS luminance                {:8.2} frames/s{}",
        r.luma.fps,
        cpu(&r.luma)
    );
    Ok(())
}
