//! `evshutter bench-decode`: decode throughput on files and dense synthetic streams.
use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use evshutter::bench::decode::DecodeConfig;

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
    let chunk = (args.chunk > 0).then_some(args.chunk);
    let results = evshutter::bench::decode::run(&DecodeConfig {
        files: args.files.clone(),
        open: args.input.open_options(),
        read_file: args.read_file,
        dense_events: args.dense_events,
        chunk,
        repeats: args.repeats,
        save_dense: args.save_dense.clone(),
    })?;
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
