//! `evshutter bench-correct`: the correction methods' run time on synthetic frames at camera
//! resolution, with and without skipping still tiles.
use anyhow::Result;
use clap::Args;
use evshutter::bench::correct::{CorrectBenchConfig, SkipSpeedup};
use evshutter::correct::{Denoise, Method};

/// The synthetic scene of `bench-correct` and `bench-preview`: camera resolution, and the events
/// of one frame.
#[derive(Args)]
pub struct SyntheticSceneArgs {
    /// Frame width.
    #[arg(long, default_value_t = 970)]
    pub width: usize,
    /// Frame height.
    #[arg(long, default_value_t = 625)]
    pub height: usize,
    /// Events of one frame of the dense scene (thinned evenly to this count).
    #[arg(long, default_value_t = 300_000)]
    pub events: usize,
}

#[derive(Args)]
pub struct BenchCorrectArgs {
    #[command(flatten)]
    scene: SyntheticSceneArgs,
    /// Timed runs of integrate/edi/none (warp and linear get a fifth, at least 2).
    #[arg(long, default_value_t = 20)]
    repeats: usize,
    /// Methods to time (comma-separated names); default all.
    #[arg(long, value_delimiter = ',')]
    methods: Vec<Method>,
    /// Only the dense scene (no skipping comparison).
    #[arg(long)]
    dense_only: bool,
    /// Event denoising before each method: off (the library's default), auto (what `preview`
    /// and `correct` run: baf:500 for integrate and edi), baf or baf:DT_US.
    #[arg(long, default_value = "off")]
    denoise: Denoise,
    /// Also print each correction's statistics (events, tiles, deblur and motion decisions).
    #[arg(long)]
    stats: bool,
    /// Print JSON lines instead of a table.
    #[arg(long)]
    json: bool,
}

/// Times each method on the dense and the mostly static synthetic frame
/// ([`evshutter::bench::correct::run`]) and prints the table.
pub fn run(args: BenchCorrectArgs) -> Result<()> {
    let config = CorrectBenchConfig {
        width: args.scene.width,
        height: args.scene.height,
        events: args.scene.events,
        repeats: args.repeats,
        methods: if args.methods.is_empty() {
            Method::ALL.to_vec()
        } else {
            args.methods.clone()
        },
        dense_only: args.dense_only,
        denoise: args.denoise,
    };
    eprintln!(
        "timing synthetic scenes {}x{} (rayon threads: {}) …",
        args.scene.width,
        args.scene.height,
        rayon::current_num_threads()
    );
    let report = evshutter::bench::correct::run(&config)?;
    if args.stats {
        for (what, stats) in &report.stats {
            eprintln!("{what}: {stats}");
        }
    }
    let rows = &report.rows;
    if args.json {
        for r in rows {
            outln!("{}", serde_json::to_string(r)?);
        }
        return Ok(());
    }
    outln!(
        "{:<14} {:<10} {:>5} {:>8} {:>9} {:>9} {:>9} {:>9} {:>10} {:>8}",
        "scene",
        "method",
        "skip",
        "events",
        "best ms",
        "median",
        "cpu best",
        "cpu med",
        "tiles skip",
        "changed"
    );
    let ms = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.2}"));
    for r in rows {
        outln!(
            "{:<14} {:<10} {:>5} {:>8} {:>9.2} {:>9.2} {:>9} {:>9} {:>10} {:>8}",
            r.scene,
            r.method.name(),
            if r.skip { "on" } else { "off" },
            r.events,
            r.best_ms,
            r.median_ms,
            ms(r.cpu_best_ms),
            ms(r.cpu_median_ms),
            format!("{}/{}", r.tiles_skipped, r.tiles),
            r.pixels_changed
        );
    }
    outln!(
        "wall ms per frame on {} threads; cpu = on-CPU time of all threads (robust to other load)",
        rayon::current_num_threads()
    );
    outln!("skipping on the mostly static scene (without / with; identical output checked):");
    for SkipSpeedup { method, wall, cpu } in &report.speedups {
        outln!(
            "  {:<10} wall best {wall:.1}x, cpu best {}",
            method.name(),
            cpu.map_or("-".into(), |c: f64| format!("{c:.1}x"))
        );
    }
    Ok(())
}
