//! `evshutter demo`: the main job on an embedded default. A small sequence is simulated from the
//! built-in `demo` scene (procedural texture, non-linear camera motion, a moving object, noisy
//! events), every correction method corrects it, and the RS inputs, corrections, ground truth and
//! a side-by-side image are written as PNGs with the metrics table.
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::Args;
use evshutter::correct::{Denoise, Method, Options};
use evshutter::evaluate::{default_cases, evaluate, summarise, summary_table, InputKind};
use evshutter::image::{io::save_png, FloatImage, Transfer};
use evshutter::rig::sequence::{Durability, WriterOptions};
use evshutter::sim::builtin;
use evshutter::sim::events::{AdaptiveConfig, EventSimConfig};
use evshutter::sim::output::SimSequence;
use evshutter::sim::pipeline::{simulate_scene, RefPoint, SceneSimSettings};
use evshutter::sim::spec::BuildOptions;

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

/// A previous demo's sequence may be replaced; anything else in the way is an error.
fn clear_previous(seq: &Path) -> Result<()> {
    if !seq.exists() {
        return Ok(());
    }
    let manifest = std::fs::read_to_string(seq.join("sequence.toml")).unwrap_or_default();
    if !manifest.contains("evshutter simulate") {
        bail!(
            "{} exists and is not a simulated sequence: choose another --out",
            seq.display()
        );
    }
    std::fs::remove_dir_all(seq).with_context(|| format!("removing {}", seq.display()))
}

/// Images side by side in one row (all the same height), with a 4 px gap.
fn side_by_side(images: &[&FloatImage]) -> Result<FloatImage> {
    let h = images[0].height();
    let w: usize = images.iter().map(|i| i.width()).sum::<usize>() + 4 * (images.len() - 1);
    let mut out = FloatImage::filled(w, h, 3, 1.0)?;
    let mut x0 = 0;
    for img in images {
        let rgb = img.to_rgb();
        for y in 0..h.min(rgb.height()) {
            let src = rgb.row(y);
            out.row_mut(y)[x0 * 3..x0 * 3 + src.len()].copy_from_slice(src);
        }
        x0 += img.width() + 4;
    }
    Ok(out)
}

pub fn run(args: DemoArgs) -> Result<()> {
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let seq_dir = args.out.join("sequence");
    clear_previous(&seq_dir)?;
    let scene = builtin::scene(
        "demo",
        &BuildOptions {
            width: Some(args.width),
            seed: Some(args.seed),
            ..BuildOptions::default()
        },
    )
    .map_err(|e| anyhow::anyhow!("{e}"))?;
    let settings = SceneSimSettings {
        frames: args.frames,
        frame_rate_hz: 30.0,
        // 1.5 s in, the accelerating pan moves several pixels over the readout.
        start_us: 1_500_000,
        readout_us: 30_000,
        blurry_exposure_us: 8_000,
        t_refs: vec![RefPoint::Middle],
        events: EventSimConfig::noisy().with_seed(args.seed),
        adaptive: AdaptiveConfig::default(),
        event_sensor: None,
        scene_name: "demo".into(),
        writer: WriterOptions {
            durability: Durability::Flush,
            ..WriterOptions::default()
        },
        strobe: None,
    };
    outln!(
        "simulating {} RS frames of the built-in demo scene at {}×{} (readout 30 ms, blurry exposure 8 ms, noisy events) …",
        args.frames,
        scene.width,
        scene.height
    );
    let sim = simulate_scene(&scene, &settings, &seq_dir, |_, _| {})?;
    outln!(
        "  {} events, {} latent renders, {:.1} s → {}",
        sim.events,
        sim.samples_rendered,
        sim.elapsed.as_secs_f64(),
        seq_dir.display()
    );

    let seq = SimSequence::open(&seq_dir)?;
    let transfer = seq.transfer();
    let cases = default_cases();
    let mut saved = Vec::new();
    let mut strip: Vec<(String, FloatImage)> = Vec::new();
    let options = Options {
        denoise: Denoise::OFFLINE_DEFAULT,
        ..Options::default()
    };
    let rows = evaluate(&seq, &cases, &options, |im| {
        if im.row.frame != 0 {
            return;
        }
        let name = format!(
            "{}_{}.png",
            im.row.case.input.name(),
            im.row.case.method.name()
        );
        let path = args.out.join(&name);
        if save_png(&path, im.output, 8, transfer).is_ok() {
            saved.push(path);
        }
        if im.row.case.method == Method::None && im.row.case.input == InputKind::Sharp {
            let _ = save_png(&args.out.join("ground_truth.png"), im.truth, 8, transfer);
            strip.push(("ground truth".into(), im.truth.clone()));
        }
        strip.push((im.row.case.label(), im.output.clone()));
    })?;
    let summary = summarise(&rows, &cases);
    outln!(
        "\nframe 0 … {} corrected to the mid-exposure of the central row:",
        args.frames - 1
    );
    out!("{}", summary_table(&summary));

    // Side by side: sharp RS, integrate, warp, net, blurry RS, edi, ground truth.
    let pick = |label: &str| strip.iter().find(|(l, _)| l == label).map(|(_, i)| i);
    let order = [
        "sharp none",
        "sharp integrate",
        "sharp warp",
        "sharp net",
        "blurry none",
        "blurry edi",
        "ground truth",
    ];
    let images: Vec<&FloatImage> = order.iter().filter_map(|l| pick(l)).collect();
    if !images.is_empty() {
        let sbs = side_by_side(&images)?;
        let path = args.out.join("side_by_side.png");
        save_png(&path, &sbs, 8, Transfer::Srgb)?;
        outln!("\nside by side ({}): {}", order.join(" | "), path.display());
    }
    let json = serde_json::json!({ "summary": summary, "images": rows });
    let metrics = args.out.join("metrics.json");
    std::fs::write(&metrics, serde_json::to_string_pretty(&json)?)
        .with_context(|| format!("writing {}", metrics.display()))?;
    outln!(
        "per-method images of frame 0: {} files in {}",
        saved.len(),
        args.out.display()
    );
    outln!("metrics: {}", metrics.display());
    Ok(())
}
