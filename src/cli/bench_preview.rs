//! `evshutter bench-preview`: the preview pipeline's sustained frame rate and latency
//! (events complete → JPEGs ready) per method on a synthetic real-time RS stream; first, the
//! best times of the two panel stages that grow with the frame and its events.
use anyhow::Result;
use clap::Args;
use evshutter::acquire::preview::MethodChoice;
use evshutter::bench::preview::{
    run as bench, time_panels, BenchConfig, DEFAULT_METHODS, STEADY_AFTER_S,
};
use evshutter::correct::{Denoise, Options};

#[derive(Args)]
pub struct BenchPreviewArgs {
    /// Methods, comma-separated (auto too).
    #[arg(long, value_delimiter = ',')]
    methods: Vec<String>,
    #[command(flatten)]
    scene: super::bench_correct::SyntheticSceneArgs,
    /// Frames offered per second (real time).
    #[arg(long, default_value_t = 30.0)]
    fps: f64,
    /// Seconds of frames per method.
    #[arg(long, default_value_t = 5.0)]
    seconds: f64,
    #[arg(long, default_value_t = 2)]
    workers: usize,
    #[arg(long, default_value_t = 2)]
    queue: usize,
    /// Event denoising (as `preview --denoise`).
    #[arg(long, default_value = "auto")]
    denoise: Denoise,
    /// `warp`/`linear` start each tile from the worker's previous frame (as `preview` does;
    /// `--cold` turns it off there). The benchmark repeats one frame, so the motion a warm
    /// start finds is the same every frame: its best case.
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set)]
    warm_start: bool,
    #[arg(long)]
    json: bool,
}

pub fn run(a: BenchPreviewArgs) -> Result<()> {
    if !(a.fps.is_finite() && a.fps > 0.0 && a.seconds.is_finite() && a.seconds > 0.0) {
        anyhow::bail!("--fps and --seconds must be positive");
    }
    evshutter::bench::correct::check_scene_size(a.scene.width, a.scene.height)?;
    if a.scene.events == 0 || a.workers == 0 || a.queue == 0 {
        anyhow::bail!(
            "--events {}, --workers {}, --queue {}: each must be at least 1",
            a.scene.events,
            a.workers,
            a.queue
        );
    }
    let methods: Vec<MethodChoice> = if a.methods.is_empty() {
        DEFAULT_METHODS
            .iter()
            .map(|m| MethodChoice::Fixed(*m))
            .collect()
    } else {
        a.methods
            .iter()
            .map(|m| {
                m.parse::<MethodChoice>()
                    .map_err(|e| anyhow::anyhow!("--methods: {e}"))
            })
            .collect::<Result<_>>()?
    };
    let config = BenchConfig {
        width: a.scene.width,
        height: a.scene.height,
        events: a.scene.events,
        fps: a.fps,
        seconds: a.seconds,
        workers: a.workers,
        queue: a.queue,
        correct: Options {
            denoise: a.denoise,
            warm_start: a.warm_start,
            ..Options::default()
        },
    };
    let mut rows = Vec::new();
    if !a.json {
        outln!(
            "{}x{}, {} events/frame, offered {} frames/s for {} s, {} workers, queue {}",
            a.scene.width,
            a.scene.height,
            a.scene.events,
            a.fps,
            a.seconds,
            a.workers,
            a.queue
        );
        let p = time_panels(&config, 20);
        outln!(
            "panels (best of 20, one thread): 8-bit table {:.2} ms, event panel {:.2} ms ({} events)",
            p.table_ms,
            p.event_panel_ms,
            p.events
        );
        outln!(
            "{:<10} {:>8} {:>8} {:>8} {:>8} {:>11} {:>11} {:>11} {:>10} {:>9}",
            "method",
            "offered",
            "out",
            "out/s",
            "skipped",
            "p50 ms",
            "p95 ms",
            "max ms",
            "correct",
            "jpeg"
        );
    }
    for m in methods {
        let r = bench(&config, m)?;
        if !a.json {
            let f = |v: Option<f64>| v.map_or("–".to_string(), |v| format!("{v:.1}"));
            outln!(
                "{:<10} {:>8} {:>8} {:>8.1} {:>8} {:>11} {:>11} {:>11} {:>10} {:>9}",
                r.method,
                r.frames_offered,
                r.frames_out,
                r.output_fps,
                r.skipped,
                f(r.latency_p50_ms),
                f(r.latency_p95_ms),
                f(r.latency_max_ms),
                f(r.correct_p50_ms),
                f(r.jpeg_p50_ms)
            );
            if let Some(st) = &r.steady {
                outln!(
                    "{:<10} {:>8} {:>8} {:>8.1} {:>8} {:>11} {:>11} {:>11}",
                    format!("  after {STEADY_AFTER_S} s"),
                    "",
                    "",
                    st.output_fps,
                    st.skipped,
                    f(st.latency.p50_ms),
                    f(st.latency.p95_ms),
                    f(st.latency.max_ms),
                );
            }
        }
        rows.push(r);
    }
    if a.json {
        outln!("{}", serde_json::to_string_pretty(&rows)?);
    }
    Ok(())
}
