//! `evshutter bench-decode`: decode throughput on files and dense synthetic streams.
use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use evshutter::bench::decode::{
    bench_decode, bench_file, bench_read_file, dense_stream_bytes, DecodeBench,
};
use evshutter::rig::formats::raw_header::RawHeader;
use evshutter::rig::formats::EventFormat;

use super::InputArgs;

#[derive(Args)]
pub struct BenchDecodeArgs {
    /// EVT files to decode (headers skipped); none: only the synthetic streams.
    files: Vec<PathBuf>,
    /// Runs per input (best and median are reported).
    #[arg(long, default_value_t = 20)]
    repeats: usize,
    /// CD events in the dense synthetic streams (0: no synthetic streams).
    #[arg(long, default_value_t = 20_000_000)]
    dense_events: usize,
    /// Input piece size in bytes (default: OpenEB's 128 KiB USB bulk transfer); each piece's
    /// events are consumed and cleared, as a reader or a live camera does. 0 decodes each input
    /// whole into one buffer.
    #[arg(long, default_value_t = 128 << 10)]
    chunk: usize,
    /// Also write the dense synthetic EVT 3.0 stream to this `.raw` file (to time other tools
    /// on the same bytes).
    #[arg(long)]
    save_dense: Option<PathBuf>,
    /// Time each file as a program reads it instead (open, read every event into fresh
    /// buffers, file I/O included): the baseline of the Python binding's `evshutter.read`.
    #[arg(long)]
    read_file: bool,
    /// Print JSON lines instead of a table.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    input: InputArgs,
}

pub fn run(args: BenchDecodeArgs) -> Result<()> {
    let mut results: Vec<DecodeBench> = Vec::new();
    let chunk = (args.chunk > 0).then_some(args.chunk);
    for file in &args.files {
        results.push(if args.read_file {
            bench_read_file(file, &args.input.open_options(), args.repeats)?
        } else {
            bench_file(file, &args.input.open_options(), args.repeats, chunk)?
        });
    }
    let synthetic: &[EventFormat] = if args.dense_events > 0 {
        &[EventFormat::Evt3, EventFormat::Evt2]
    } else {
        &[]
    };
    for &format in synthetic {
        let (geometry, bytes) = dense_stream_bytes(format, args.dense_events)?;
        if let (EventFormat::Evt3, Some(path)) = (format, &args.save_dense) {
            let header = RawHeader::for_stream(format, geometry, None);
            let mut file = header.to_bytes();
            file.extend_from_slice(&bytes);
            std::fs::write(path, file).with_context(|| format!("writing {}", path.display()))?;
        }
        let name = format!("dense synthetic {format}");
        results.push(bench_decode(
            &name,
            format,
            Some(geometry),
            &bytes,
            args.repeats,
            chunk,
        )?);
    }
    if args.json {
        for r in &results {
            outln!("{}", serde_json::to_string(r)?);
        }
    } else {
        outln!(
            "input pieces: {}",
            chunk.map_or("whole stream into one buffer".to_string(), |c| format!(
                "{c} bytes"
            ))
        );
        outln!(
            "{:<56} {:>6} {:>11} {:>9} {:>9} {:>9} {:>8}",
            "input",
            "format",
            "events",
            "best ms",
            "Mev/s",
            "med Mev/s",
            "MB/s"
        );
        for r in &results {
            outln!(
                "{:<56} {:>6} {:>11} {:>9.2} {:>9.1} {:>9.1} {:>8.0}",
                r.name,
                r.format,
                r.events,
                r.best_ms,
                r.mev_per_s,
                r.mev_per_s_median,
                r.mb_per_s
            );
        }
    }
    Ok(())
}
