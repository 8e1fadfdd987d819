//! `evshutter replay`: play a sequence back through the mock devices and count what comes out.
use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use evshutter::mock::ReplayOptions;
use evshutter::recorder::{pacing_for_speed, replay_sequence};

#[derive(Args)]
pub struct ReplayArgs {
    /// The sequence folder.
    seq: PathBuf,
    /// 1 = real time (paced by the recorded timestamps), 2 = twice as fast, 0 = as fast as
    /// possible.
    #[arg(long, value_name = "X", default_value_t = 1.0)]
    speed: f64,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
}

pub fn run(args: ReplayArgs) -> Result<()> {
    let options = ReplayOptions {
        pacing: pacing_for_speed(args.speed)?,
        ..ReplayOptions::default()
    };
    let report = replay_sequence(&args.seq, &options, true)?;
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&report.to_json())?);
    } else {
        out!("{}", report.to_text());
    }
    Ok(())
}
