//! `evshutter bench-flow`: dense optical flow time on a synthetic textured pair with known
//! motion (24 px shift + 2° rotation), at the RS-ERGB resolution by default.
use anyhow::Result;
use clap::Args;
use evshutter::bench::flow::bench_flow;
use evshutter::sim::flow::FlowParams;

#[derive(Args)]
pub struct BenchFlowArgs {
    #[arg(long, default_value_t = 970)]
    width: usize,
    #[arg(long, default_value_t = 625)]
    height: usize,
    /// Timed repetitions (the median is reported).
    #[arg(long, default_value_t = 5)]
    repeats: usize,
    /// Skip the full-resolution level (FlowParams::fast).
    #[arg(long)]
    fast: bool,
    #[arg(long)]
    json: bool,
}

pub fn run(a: BenchFlowArgs) -> Result<()> {
    let params = if a.fast {
        FlowParams::fast()
    } else {
        FlowParams::default()
    };
    let r = bench_flow(a.width, a.height, a.repeats, &params)?;
    if a.json {
        outln!("{}", serde_json::to_string_pretty(&r)?);
        return Ok(());
    }
    outln!(
        "flow {}x{} ({} threads, median of {}{})",
        r.width,
        r.height,
        r.threads,
        r.repeats,
        if a.fast { ", fast" } else { "" }
    );
    outln!(
        "  prepare one frame (luma, pyramid)  {:8.1} ms",
        r.prepare_ms
    );
    match r.flow_cpu_ms {
        Some(cpu) => outln!(
            "  one direction                      {:8.1} ms  (CPU {:.0} ms, all threads)",
            r.flow_ms,
            cpu
        ),
        None => outln!("  one direction                      {:8.1} ms", r.flow_ms),
    }
    outln!(
        "  both directions from images        {:8.1} ms",
        r.bidirectional_ms
    );
    outln!(
        "  EPE mean {:.3} px (max true motion {:.1} px)",
        r.epe_mean,
        r.max_motion_px
    );
    Ok(())
}
