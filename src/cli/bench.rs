//! `evshutter bench`: run time against error of every correction method and its settings on
//! simulated benchmark scenes (clean and noisy events), printed as a table and drawn as a PNG.
use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use evshutter::bench::suite::{
    benchmark_scenes, run as run_bench, scene_table, select_scenes, settings_for, summarise, table,
    BenchConfig, BenchFolder, Events,
};
use evshutter::correct::{Denoise, Method};
use indicatif::{ProgressBar, ProgressStyle};

#[derive(Args)]
pub struct BenchArgs {
    /// Output folder: the plot (runtime_psnr.png), every row (bench.csv), the summary
    /// (summary.json) and the simulated sequences (sequences/).
    #[arg(short, long, default_value = "evshutter-bench")]
    out: PathBuf,
    /// Two scenes, default settings only, smaller frames: a check in under a minute.
    #[arg(long)]
    quick: bool,
    /// Frame width (default 320, quick 160; heights keep each scene's aspect).
    #[arg(long)]
    width: Option<usize>,
    /// Folder of texture photographs; a scene textured with `astronaut.png` is added when it
    /// is there.
    #[arg(long, default_value = "../shared/data/textures")]
    textures: PathBuf,
    /// Event sensors (comma-separated: noisy, clean).
    #[arg(long, value_delimiter = ',', default_value = "noisy,clean")]
    events: Vec<String>,
    /// Timed runs per setting (best reported; warp and linear get a fifth, at least one).
    #[arg(long, default_value_t = 10)]
    repeats: usize,
    /// Seeds of the noisy event sensor (comma-separated, e.g. `1,2,3`): each is simulated, and
    /// means are over scenes and seeds (one seed can flatter or wrong a method by a dB or two
    /// on a scene); clean events do not depend on it.
    #[arg(long, value_delimiter = ',', default_value = "1")]
    seed: Vec<u64>,
    /// Also print every scene's rows, not only the means over scenes.
    #[arg(long)]
    per_scene: bool,
    /// Only these scenes (comma-separated names, e.g. `static-mostly,photo`).
    #[arg(long, value_delimiter = ',')]
    scenes: Vec<String>,
    /// Event denoising for every method: off, baf or baf:DT_US (background-activity filter,
    /// a neighbour within ±DT_US µs); default: the correction's default.
    #[arg(long)]
    denoise: Option<String>,
    /// Default settings only (as --quick), at the full width and with every scene.
    #[arg(long)]
    defaults_only: bool,
    /// Network weights for `net` (default: the built-in weights).
    #[arg(long)]
    weights: Option<PathBuf>,
    /// Only these methods (comma-separated, e.g. `warp,linear`); `none` always runs, since the
    /// gains are measured against it.
    #[arg(long, value_delimiter = ',')]
    methods: Vec<Method>,
}

pub fn run(a: BenchArgs) -> Result<()> {
    let events: Vec<Events> = a
        .events
        .iter()
        .map(|e| e.parse())
        .collect::<Result<_, _>>()
        .context("--events")?;
    let config = BenchConfig {
        width: a.width.unwrap_or(if a.quick { 160 } else { 320 }),
        events,
        settings: settings_for(a.quick || a.defaults_only, &a.methods),
        repeats: a.repeats,
        seeds: a.seed.clone(),
        denoise: match &a.denoise {
            Some(d) => d.parse()?,
            None => Denoise::OFFLINE_DEFAULT,
        },
        net_weights: a.weights.clone(),
    };
    let textures = a.textures.is_dir().then_some(a.textures.as_path());
    let scenes =
        select_scenes(benchmark_scenes(textures, a.quick), &a.scenes).context("--scenes")?;
    if textures.is_none() {
        eprintln!(
            "note: {} not found, benchmarking built-in scenes only",
            a.textures.display()
        );
    }
    let folder = BenchFolder::create(&a.out)?;
    let bar = ProgressBar::new(0);
    bar.set_style(
        ProgressStyle::with_template("[{bar:30}] {pos}/{len} {elapsed} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    let rows = run_bench(
        &scenes,
        &config,
        &folder.sequences(),
        |done, total, what| {
            bar.set_length(total as u64);
            bar.set_position(done as u64);
            bar.set_message(what.to_string());
        },
    )?;
    bar.finish_and_clear();
    let summary = summarise(&rows);
    outln!(
        "scenes ({}×…, 1 RS frame each, readout 30 ms, blurry exposure 8 ms, C = {}): {}",
        config.width,
        Events::CONTRAST,
        scenes
            .iter()
            .map(|s| s.name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    );
    outln!("event denoising: {}", config.denoise);
    if config.events.contains(&Events::Noisy) {
        let seeds: Vec<String> = config.seeds.iter().map(u64::to_string).collect();
        outln!(
            "noisy-event seeds: {} (means over scenes and seeds)",
            seeds.join(", ")
        );
    }
    outln!(
        "means over scenes; gain = PSNR − that of `none` on the same input; runtime = best wall ms of one correction on {} rayon threads",
        rayon::current_num_threads()
    );
    out!("{}", table(&summary));
    if a.per_scene {
        outln!();
        out!("{}", scene_table(&rows));
    }
    folder.write(&rows, &summary)?;
    outln!(
        "plot: {}; rows: {}; summary: {}",
        folder.plot().display(),
        folder.rows().display(),
        folder.summary().display()
    );
    Ok(())
}
