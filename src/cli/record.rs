//! `evshutter record`: record devices into a sequence. Device selection is one group of flags
//! (`--mock`, `--mock-stream`; real cameras add theirs here), mapped to a library `DeviceSpec`.
use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use evshutter::mock::{EventFaults, ReplayOptions};
use evshutter::recorder::{pacing_for_speed, record, DeviceSpec, RecordConfig};
use evshutter::rig::sequence::{Durability, WriterOptions};
use evshutter::rig::Geometry;

#[derive(Args)]
#[command(group(clap::ArgGroup::new("devices").required(true).args(["mock", "mock_stream"])))]
pub struct RecordArgs {
    /// Replay this sequence through the mock event and frame cameras.
    #[arg(long, value_name = "SEQ")]
    mock: Option<PathBuf>,
    /// Replay this raw EVT 3.0 stream through the mock event camera, cut at the USB packet
    /// boundaries of --chunks.
    #[arg(long, value_name = "FILE.evt3", requires = "chunks")]
    mock_stream: Option<PathBuf>,
    /// The packet list of --mock-stream: one `host_time_ns byte_count` line per packet.
    #[arg(long, value_name = "FILE.chunks.txt", requires = "mock_stream")]
    chunks: Option<PathBuf>,
    /// Sensor size of a headerless --mock-stream, WIDTHxHEIGHT.
    #[arg(long)]
    geometry: Option<Geometry>,
    /// The new sequence folder (must not exist or be empty).
    #[arg(short, long, value_name = "OUT")]
    out: PathBuf,
    /// Stop after this many seconds of event time from the first event (default: until the
    /// devices end).
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// Replay speed of mock devices: 1 = real time (paced by the recorded timestamps), 2 = twice
    /// as fast, 0 = as fast as possible.
    #[arg(long, value_name = "X", default_value_t = 1.0)]
    speed: f64,
    /// As fast as possible (same as --speed 0).
    #[arg(long, conflicts_with = "speed")]
    fast: bool,
    /// Hand writes to the OS without fdatasync (survives a killed process, not a power cut).
    #[arg(long)]
    no_fsync: bool,
    /// Store the four SHA3 event digests in the manifest (CPU per event).
    #[arg(long)]
    digests: bool,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
}

pub fn run(args: RecordArgs) -> Result<()> {
    let pacing = pacing_for_speed(if args.fast { 0.0 } else { args.speed })?;
    let spec = match (&args.mock, &args.mock_stream, &args.chunks) {
        (Some(dir), _, _) => DeviceSpec::MockSequence {
            dir: dir.clone(),
            replay: ReplayOptions {
                pacing,
                ..ReplayOptions::default()
            },
        },
        (None, Some(stream), Some(chunks)) => DeviceSpec::MockStream {
            stream: stream.clone(),
            chunks: chunks.clone(),
            geometry: args.geometry,
            pacing,
            faults: EventFaults::none(),
        },
        _ => anyhow::bail!("choose the devices: --mock SEQ, or --mock-stream FILE --chunks FILE"),
    };
    let duration_us = match args.duration {
        None => None,
        Some(s) if s.is_finite() && s > 0.0 => Some((s * 1e6).round() as i64),
        Some(s) => anyhow::bail!("--duration {s}: must be a positive number of seconds"),
    };
    let devices = spec.open()?;
    let interrupt = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let flag = interrupt.clone();
    ctrlc::set_handler(move || flag.store(true, std::sync::atomic::Ordering::Relaxed))
        .context("installing the Ctrl-C handler")?;
    let config = RecordConfig {
        interrupt: Some(interrupt),
        writer: WriterOptions {
            durability: if args.no_fsync {
                Durability::Flush
            } else {
                Durability::Fsync
            },
            digests: args.digests,
            ..WriterOptions::default()
        },
        duration_us,
        progress: true,
        ..RecordConfig::default()
    };
    let rec = record(
        devices.events,
        devices.frames,
        &devices.manifest,
        &args.out,
        &config,
    )?;
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&rec.report.to_json())?);
    } else {
        out!("{}", rec.report.to_text());
    }
    if let Some(e) = &rec.report.error {
        anyhow::bail!(
            "the recording stopped early: {e} ({} is {}readable; losses.csv says what was lost)",
            args.out.display(),
            if rec.report.complete {
                "complete and "
            } else {
                "incomplete but "
            }
        );
    }
    Ok(())
}
