//! `evshutter render`: one simulator image (GS, sharp RS or blurry RS) of a scene, as a PNG,
//! EXR or JPEG (the extension of `-o` picks).
use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use evshutter::image::save::{self, ImageFileKind};
use evshutter::image::Transfer;
use evshutter::sim::builtin::scene_or_file;
use evshutter::sim::render_rs;
use evshutter::sim::spec::BuildOptions;
use evshutter::timing::RowTiming;

#[derive(Args)]
pub struct RenderArgs {
    /// Built-in scene or scene spec file (.toml).
    #[arg(long, default_value = "demo")]
    scene: String,
    /// Output image: .png (16-bit sRGB), .exr (linear float) or .jpg/.jpeg (8-bit sRGB).
    #[arg(short, long)]
    out: PathBuf,
    /// Mid-exposure of row 0, µs.
    #[arg(long, default_value_t = 100_000)]
    t_us: i64,
    /// RS readout, µs (0: a global-shutter frame).
    #[arg(long, default_value_t = 0)]
    readout_us: i64,
    /// Exposure, µs (0: sharp).
    #[arg(long, default_value_t = 0)]
    exposure_us: i64,
    #[arg(long)]
    width: Option<usize>,
    #[arg(long)]
    seed: Option<u64>,
}

pub fn run(a: RenderArgs) -> Result<()> {
    ImageFileKind::of_path(&a.out)?;
    super::guard::refuse_overwrite(&a.out, &[std::path::Path::new(&a.scene)])?;
    let scene = scene_or_file(
        &a.scene,
        &BuildOptions {
            width: a.width,
            seed: a.seed,
            ..BuildOptions::default()
        },
    )?;
    let timing = RowTiming::new(scene.height as u32, a.t_us, a.readout_us, a.exposure_us)?;
    let img = render_rs(&scene, &timing)?;
    save::save(&a.out, &img, Transfer::Srgb)
        .with_context(|| format!("writing {}", a.out.display()))?;
    outln!(
        "{}: {}x{} {} at t_0 = {} µs, readout {} µs, exposure {} µs",
        a.out.display(),
        scene.width,
        scene.height,
        scene.name,
        a.t_us,
        a.readout_us,
        a.exposure_us
    );
    Ok(())
}
