//! `evshutter bench-events`: the event simulator's throughput on a moving texture
//! ([`evshutter::bench::events`]), per case and thread count.
use anyhow::Result;
use clap::Args;
use evshutter::bench::events::EventBenchConfig;
use evshutter::rig::Geometry;

#[derive(Args)]
pub struct BenchEventsArgs {
    /// Event sensor size (default: Prophesee Gen4).
    #[arg(long, default_value = "1280x720")]
    size: Geometry,
    /// Simulated time per case, ms.
    #[arg(long, default_value_t = 200)]
    duration_ms: i64,
    /// Frame interval of the fixed-step cases, µs.
    #[arg(long, default_value_t = 1000)]
    step_us: i64,
    /// Speed of the moving texture, pixels per second.
    #[arg(long, default_value_t = 1500.0)]
    speed: f64,
    /// Thread counts to measure, comma-separated (default: 1 and all cores).
    #[arg(long, value_delimiter = ',')]
    threads: Vec<usize>,
    /// Runs per case (best and median are reported).
    #[arg(long, default_value_t = 3)]
    repeats: usize,
    /// Print JSON lines instead of a table.
    #[arg(long)]
    json: bool,
}

pub fn run(args: BenchEventsArgs) -> Result<()> {
    let all = std::thread::available_parallelism().map_or(1, |n| n.get());
    let (width, height) = (args.size.width as usize, args.size.height as usize);
    let config = EventBenchConfig {
        width,
        height,
        duration_us: args.duration_ms * 1000,
        step_us: args.step_us,
        speed_px_per_s: args.speed,
        threads: if args.threads.is_empty() {
            vec![1, all]
        } else {
            args.threads.clone()
        },
        repeats: args.repeats,
    };
    let results = evshutter::bench::events::run(&config)?;
    if args.json {
        for r in &results {
            outln!("{}", serde_json::to_string(r)?);
        }
        return Ok(());
    }
    outln!(
        "moving texture {}x{} at {} px/s, {} ms simulated, best of {} runs; rendering not timed; \
         CPU Mev/s: per second of the simulating thread's CPU time (1 thread)",
        width,
        height,
        args.speed,
        args.duration_ms,
        args.repeats
    );
    outln!(
        "{:<32} {:>7} {:>6} {:>11} {:>9} {:>8} {:>8} {:>9} {:>10} {:>9}",
        "case",
        "threads",
        "steps",
        "events",
        "ev/px/st",
        "best s",
        "Mev/s",
        "med Mev/s",
        "Mpx·st/s",
        "CPU Mev/s"
    );
    for r in &results {
        outln!(
            "{:<32} {:>7} {:>6} {:>11} {:>9.3} {:>8.3} {:>8.1} {:>9.1} {:>10.0} {:>9}",
            r.name,
            r.threads,
            r.steps,
            r.events,
            r.events_per_pixel_step,
            r.sim_s,
            r.mev_per_s,
            r.mev_per_s_median,
            r.mpix_steps_per_s,
            r.cpu_mev_per_s
                .map_or_else(|| "-".to_string(), |v| format!("{v:.1}"))
        );
    }
    Ok(())
}
