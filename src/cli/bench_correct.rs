use anyhow::{ensure, Result};
use clap::Args;
use evshutter::bench::correct::{dense_scene, static_scene, time_method, MethodTiming};
use evshutter::correct::Method;

#[derive(Args)]
pub struct BenchCorrectArgs {
    /// Frame width.
    #[arg(long, default_value_t = 970)]
    width: usize,
    /// Frame height.
    #[arg(long, default_value_t = 625)]
    height: usize,
    /// Events of the dense scene (thinned evenly to this count).
    #[arg(long, default_value_t = 300_000)]
    events: usize,
    /// Timed runs of integrate/edi/none (warp and linear get a fifth, at least 2).
    #[arg(long, default_value_t = 20)]
    repeats: usize,
    /// Methods to time (comma-separated names); default all.
    #[arg(long, value_delimiter = ',')]
    methods: Vec<Method>,
    /// Only the dense scene (no skipping comparison).
    #[arg(long)]
    dense_only: bool,
    /// Also print each correction's statistics (events, tiles, deblur and motion decisions).
    #[arg(long)]
    stats: bool,
    /// Print JSON lines instead of a table.
    #[arg(long)]
    json: bool,
}

/// Builds a dense and a mostly static synthetic frame, then times each method on both, the
/// static one with and without skipping (outputs must agree exactly).
pub fn run(args: BenchCorrectArgs) -> Result<()> {
    evshutter::bench::correct::check_scene_size(args.width, args.height)
        .map_err(anyhow::Error::msg)?;
    let methods = if args.methods.is_empty() {
        Method::ALL.to_vec()
    } else {
        args.methods.clone()
    };
    eprintln!(
        "building synthetic scenes {}x{} (rayon threads: {}) …",
        args.width,
        args.height,
        rayon::current_num_threads()
    );
    let dense = dense_scene(args.width, args.height, args.events);
    let still = if args.dense_only {
        static_scene(16, 16)
    } else {
        static_scene(args.width, args.height)
    };
    let mut rows: Vec<MethodTiming> = Vec::new();
    let mut speedups = Vec::new();
    for &m in &methods {
        let repeats = match m {
            Method::Warp | Method::Linear => (args.repeats / 5).max(2),
            Method::Net => 2,
            _ => args.repeats,
        };
        let (timing, c) = time_method(&dense, m, true, repeats)?;
        if args.stats {
            eprintln!("dense: {}", c.stats);
        }
        rows.push(timing);
        if args.dense_only {
            continue;
        }
        let (with, a) = time_method(&still, m, true, repeats)?;
        let (without, b) = time_method(&still, m, false, repeats)?;
        if args.stats {
            eprintln!("mostly static, skipping: {}", a.stats);
            eprintln!("mostly static, not skipping: {}", b.stats);
        }
        ensure!(a.image == b.image, "{m}: skipping changed the output");
        let cpu = with
            .cpu_best_ms
            .zip(without.cpu_best_ms)
            .map(|(a, b)| b / a);
        speedups.push((m, without.best_ms / with.best_ms, cpu));
        rows.push(with);
        rows.push(without);
    }
    if args.json {
        for r in &rows {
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
    for r in &rows {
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
    for (m, wall, cpu) in speedups {
        outln!(
            "  {:<10} wall best {wall:.1}x, cpu best {}",
            m.name(),
            cpu.map_or("-".into(), |c: f64| format!("{c:.1}x"))
        );
    }
    Ok(())
}
