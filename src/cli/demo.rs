//! `evshutter demo`: the main job on an embedded default ([`evshutter::demo`]): the built-in
//! `demo` scene simulated, corrected by every method, and written as PNGs (with a labelled
//! comparison figure) and a metrics table.
use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use evshutter::demo::{self, DemoConfig, BLURRY_EXPOSURE_US, READOUT_US};

#[derive(Args)]
pub struct DemoArgs {
    /// Folder for the demo's files (the simulated sequence goes into OUT/sequence).
    #[arg(short, long, default_value = "evshutter-demo")]
    out: PathBuf,
    /// Width of the simulated frames (height follows the scene's aspect).
    #[arg(long, default_value_t = 320)]
    width: usize,
    /// RS frames.
    #[arg(long, default_value_t = 2)]
    frames: usize,
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

pub fn run(args: DemoArgs) -> Result<()> {
    if args.frames == 0 {
        anyhow::bail!("--frames 0: the demo needs at least one RS frame");
    }
    let config = DemoConfig {
        out: args.out,
        width: args.width,
        frames: args.frames,
        seed: args.seed,
    };
    let scene = demo::scene(config.width, config.seed)?;
    outln!(
        "simulating {} RS frames of the built-in demo scene at {}×{} (readout {} ms, blurry exposure {} ms, noisy events) …",
        config.frames,
        scene.width,
        scene.height,
        READOUT_US / 1000,
        BLURRY_EXPOSURE_US / 1000
    );
    let report = demo::run(&config, |sim| {
        outln!(
            "  {} events, {} latent renders, {:.1} s",
            sim.events,
            sim.samples_rendered,
            sim.elapsed.as_secs_f64(),
        );
        Ok(())
    })?;
    outln!("  sequence: {}", report.sequence.display());
    outln!(
        "\nframe 0 … {} corrected to the mid-exposure of the central row:",
        config.frames - 1
    );
    out!("{}", report.table);
    outln!(
        "\ncomparison figure (each input and method with its error map): {}",
        report.figure.display()
    );
    outln!(
        "per-method images of frame 0: {} files in {}",
        report.images.len(),
        config.out.display()
    );
    outln!("metrics: {}", report.metrics.display());
    Ok(())
}
