//! `evshutter bench-driver`: throughput of the EVK4 driver path with no disk and no USB
//! ([`evshutter::bench::driver`]): the best unlimited run, then the best run paced at
//! `--check-rate`, which must lose nothing.
use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use evshutter::bench::driver::{self, DriverBenchConfig, DriverStream};

#[derive(Args)]
pub struct BenchDriverArgs {
    /// EVT 3.0 recording the emulated camera streams (a `.raw` header is skipped) [default:
    /// the shared EVK4 recording if present, else a dense synthetic stream].
    file: Option<PathBuf>,
    /// Bytes to stream per run, MB (the recording repeats).
    #[arg(long, default_value_t = 2048)]
    megabytes: u64,
    /// Transfer size, KiB.
    #[arg(long, default_value_t = 128)]
    transfer_kib: usize,
    /// Transfers in flight.
    #[arg(long, default_value_t = 32)]
    in_flight: usize,
    /// Ring buffers between the transfers and the consumer.
    #[arg(long, default_value_t = 1024)]
    ring: usize,
    /// Rate of the lossless check run, MB/s (0: skip it).
    #[arg(long, default_value_t = 1000.0)]
    check_rate: f64,
    /// Runs of each kind; the best is reported (the machine's other load varies).
    #[arg(long, default_value_t = 3)]
    repeats: usize,
    /// Hand the packets to a consumer that only counts bytes (the ring alone, no decoder).
    #[arg(long)]
    no_decode: bool,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

pub fn run(args: BenchDriverArgs) -> Result<()> {
    let stream = DriverStream::choose(args.file.as_deref())?;
    let config = DriverBenchConfig {
        megabytes: args.megabytes,
        transfer_kib: args.transfer_kib,
        in_flight: args.in_flight,
        ring: args.ring,
        check_rate_mb_s: args.check_rate,
        repeats: args.repeats,
        decode: !args.no_decode,
    };
    let report = driver::run(&stream, &config)?;
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        outln!(
            "driver path: emulated EVK4 → ring ({} × {} KiB, {} in flight) → EVT 3.0 decoder; {}",
            args.ring,
            args.transfer_kib,
            args.in_flight,
            report.stream
        );
        for r in &report.runs {
            outln!(
                "  {:<42} {:>8.1} MB/s delivered ({:.0} MB in {:.2} s), {:>6.1} Mev/s, {} overflows, {} bytes lost",
                r.name,
                r.delivered_mb_s,
                r.delivered_bytes as f64 / 1e6,
                r.seconds,
                r.mev_s,
                r.overflows,
                r.lost_bytes
            );
            if let (Some(c), Some(o), Some(rate)) =
                (r.consumer_cpu_s, r.other_cpu_s, r.consumer_mb_per_cpu_s)
            {
                outln!(
                    "  {:<42} consumer {:.2} CPU-s = {:.0} MB per CPU-second; ring + emulated camera {:.2} CPU-s",
                    "",
                    c,
                    rate,
                    o
                );
            }
        }
    }
    report.check_lossless()?;
    Ok(())
}
