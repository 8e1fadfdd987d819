//! `evshutter bench-record`: recorder → disk throughput against `dd`, and window-read latency
//! on a long recording. (`evshutter bench-decode` is the decoder benchmark.)
use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use evshutter::bench::record::{bench_record, BenchRecordOptions};

#[derive(Args)]
pub struct BenchRecordArgs {
    /// Scratch folder on the disk to measure; what the benchmark writes there is removed after.
    #[arg(short, long)]
    out: PathBuf,
    /// MiB for the dd-equivalent (1 MiB blocks, fdatasync after each, like oflag=dsync).
    #[arg(long, default_value_t = 1024)]
    dd_mib: usize,
    /// Length of the replayed source, seconds of event time.
    #[arg(long, default_value_t = 20)]
    source_s: u64,
    /// Event rate of the replayed source, events/s (uniformly random pixels, ~6 bytes each).
    #[arg(long, default_value_t = 10_000_000)]
    source_rate: u64,
    /// Length of the long recording for window reads, seconds.
    #[arg(long, default_value_t = 600)]
    long_s: u64,
    /// Event rate of the long recording, events/s.
    #[arg(long, default_value_t = 1_000_000)]
    long_rate: u64,
    /// Random 20 ms windows to read.
    #[arg(long, default_value_t = 2_000)]
    windows: usize,
    /// Keep the generated sequences.
    #[arg(long)]
    keep: bool,
    #[arg(long)]
    json: bool,
}

pub fn run(a: BenchRecordArgs) -> Result<()> {
    let r = bench_record(&BenchRecordOptions {
        dir: a.out.clone(),
        dd_mib: a.dd_mib,
        source_s: a.source_s,
        source_rate: a.source_rate,
        long_s: a.long_s,
        long_rate: a.long_rate,
        windows: a.windows,
        keep: a.keep,
    })?;
    if a.json {
        outln!("{}", serde_json::to_string_pretty(&r)?);
        return Ok(());
    }
    outln!(
        "dd (1 MiB blocks, fdatasync each)   {:.1} MB/s",
        r.dd_mb_per_s
    );
    outln!(
        "mock replay → recorder → disk        {:.1} MB/s of EVT 3.0 ({:.1} Mev/s, {} events, {} MB), fdatasync checkpoints",
        r.record_mb_per_s,
        r.record_mev_per_s,
        r.source_events,
        r.source_raw_bytes / 1_000_000
    );
    outln!(
        "                                      = {:.2} × dd (camera bytes stored as they came)",
        r.fraction_of_dd
    );
    outln!(
        "  the same, re-encoding every event  {:.1} MB/s = {:.2} × dd",
        r.reencode_mb_per_s,
        r.reencode_fraction_of_dd
    );
    outln!(
        "                                      drops {}, loss records {}",
        r.drops,
        r.losses
    );
    outln!(
        "long recording                       {} events, {} MB, written in {:.1} s",
        r.long_events,
        r.long_raw_bytes / 1_000_000,
        r.long_write_s
    );
    outln!(
        "20 ms window read ({} random)       median {:.3} ms, p90 {:.3} ms, max {:.3} ms ({:.0} events each)",
        a.windows,
        r.window_ms_median,
        r.window_ms_p90,
        r.window_ms_max,
        r.window_events_median
    );
    Ok(())
}
