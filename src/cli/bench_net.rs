//! `evshutter bench-net`: the network's inference time, memory, parameters and FLOPs per frame.
use std::path::PathBuf;

use anyhow::{anyhow, Result};
use clap::Args;
use evshutter::bench::net::{bench_net, load_net, NetBenchOptions, NetChoice};
use evshutter::correct::model::Encoding;

#[derive(Args)]
pub struct BenchNetArgs {
    /// Built-in scene or spec file.
    #[arg(long, default_value = "translate")]
    scene: String,
    #[arg(long, default_value_t = 970)]
    width: usize,
    #[arg(long, default_value_t = 625)]
    height: usize,
    #[arg(long, default_value_t = 3)]
    repeats: usize,
    /// Weights file (default: the built-in weights).
    #[arg(long)]
    weights: Option<PathBuf>,
    /// Time an untrained network of this encoding instead (fnf or linearised).
    #[arg(long)]
    untrained: Option<String>,
    #[arg(long)]
    json: bool,
}

pub fn run(a: BenchNetArgs) -> Result<()> {
    let choice = match (&a.weights, &a.untrained) {
        (Some(p), _) => NetChoice::File(p.clone()),
        (None, Some(e)) => NetChoice::Untrained(
            Encoding::parse(e).ok_or_else(|| anyhow!("--untrained {e:?}: fnf or linearised"))?,
        ),
        (None, None) => NetChoice::Builtin,
    };
    let net = load_net(&choice)?;
    let r = bench_net(
        &NetBenchOptions {
            scene: a.scene,
            width: a.width,
            height: a.height,
            repeats: a.repeats,
            ..Default::default()
        },
        &net,
    )?;
    if a.json {
        outln!("{}", serde_json::to_string_pretty(&r)?);
        return Ok(());
    }
    outln!(
        "net ({}) on {} {}x{}: {} events, {} FnF; {} parameters, {:.1} GFLOP per frame, {} threads",
        r.weights,
        r.scene,
        r.width,
        r.height,
        r.events,
        r.fnf_events,
        r.parameters,
        r.gflop,
        r.threads
    );
    outln!(
        "median of {}: event tensor {:.1} ms, forward {:.1} ms, whole correction {:.1} ms; peak memory {}",
        a.repeats,
        r.event_tensor_ms,
        r.forward_ms,
        r.total_ms,
        r.peak_rss_mib.map_or("?".into(), |m| format!("{m:.0} MiB"))
    );
    outln!(
        "modulated deformable conv 24→24 at {}x{}: {:.1} ms (plain 3×3 conv {:.1} ms)",
        r.width / 4,
        r.height / 4,
        r.dcn_ms,
        r.conv_ms
    );
    Ok(())
}
