//! `evshutter capture`: record a synchronised sequence from the devices a rig description
//! names (`--rig`), or from mock devices replaying a sequence (`--mock`).
use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use evshutter::acquire::capture::{capture, CaptureOptions};
use evshutter::acquire::devices::{pacing_for_speed, DeviceSpec};
use evshutter::acquire::rigfile::RigDescription;
use evshutter::mock::ReplayOptions;

#[derive(Args)]
pub struct CaptureArgs {
    /// The rig description (docs/rig.md).
    #[arg(long, value_name = "RIG.toml")]
    rig: PathBuf,
    /// The new sequence folder (must not exist or be empty).
    #[arg(short, long, value_name = "OUT")]
    out: PathBuf,
    /// Stop after this many seconds of event time (default: the description's
    /// `output.duration_s`; a replay otherwise ends with its sequence).
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// Run the identical pipeline on mock devices replaying this sequence.
    #[arg(long, value_name = "SEQ")]
    mock: Option<PathBuf>,
    /// Replay speed of --mock: 1 = real time, 0 = as fast as possible.
    #[arg(long, value_name = "X", default_value_t = 1.0, requires = "mock")]
    speed: f64,
    /// As fast as possible (same as --speed 0).
    #[arg(long, conflicts_with = "speed", requires = "mock")]
    fast: bool,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
}

pub fn run(args: CaptureArgs) -> Result<()> {
    let rig = RigDescription::load(&args.rig)?;
    let devices = match &args.mock {
        Some(seq) => DeviceSpec::MockSequence {
            dir: seq.clone(),
            replay: ReplayOptions {
                pacing: pacing_for_speed(if args.fast { 0.0 } else { args.speed })?,
                ..ReplayOptions::default()
            },
        },
        None => DeviceSpec::Rig,
    };
    let options = CaptureOptions {
        duration_s: args.duration,
        progress: true,
    };
    let report = capture(&rig, &devices, &args.out, &options)?;
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&report.to_json())?);
    } else {
        out!("{}", report.to_text());
    }
    if let Some(e) = &report.record.error {
        anyhow::bail!("the capture stopped early: {e}");
    }
    Ok(())
}
