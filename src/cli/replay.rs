//! `evshutter replay`: play a sequence back through the mock devices and count what comes out.
//! A complete sequence is checked first (checksums, size) and its replay after (counts and
//! time range against the manifest): a corrupt stream is an error, not a report of wrong times.
use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::Args;
use evshutter::acquire::devices::pacing_for_speed;
use evshutter::acquire::recorder::{replay_sequence, ReplayReport};
use evshutter::mock::ReplayOptions;
use evshutter::rig::sequence::{Manifest, SequenceReader};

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
    /// Replay a sequence whose integrity checks fail, printing the failures as warnings.
    #[arg(long)]
    salvage: bool,
}

pub fn run(args: ReplayArgs) -> Result<()> {
    let options = ReplayOptions {
        pacing: pacing_for_speed(args.speed)?,
        ..ReplayOptions::default()
    };
    let reader = SequenceReader::open(&args.seq)
        .with_context(|| format!("opening {}", args.seq.display()))?;
    let mut problems = reader.integrity_problems()?;
    // Checked before playing: a replay paced by corrupt times could take hours.
    check(&args, &problems)?;
    let manifest = reader.manifest().clone();
    let complete = reader.recovery().complete;
    drop(reader);
    let report = replay_sequence(&args.seq, &options, true)?;
    if complete {
        problems.extend(disagreements(&manifest, &report));
        check(&args, &problems)?;
    }
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&report.to_json())?);
    } else {
        out!("{}", report.to_text());
    }
    Ok(())
}

fn check(args: &ReplayArgs, problems: &[String]) -> Result<()> {
    if problems.is_empty() {
        return Ok(());
    }
    if !args.salvage {
        bail!(
            "{} fails its integrity checks (--salvage replays it anyway):\n  {}",
            args.seq.display(),
            problems.join("\n  ")
        );
    }
    for p in problems {
        eprintln!("warning (--salvage): {p}");
    }
    Ok(())
}

/// What the replay decoded that the complete manifest contradicts.
fn disagreements(m: &Manifest, r: &ReplayReport) -> Vec<String> {
    let s = &m.status;
    let mut out = Vec::new();
    let mut differs = |key: &str, recorded: Option<String>, found: Option<String>| {
        if let Some(rec) = recorded.filter(|x| Some(x) != found.as_ref()) {
            out.push(format!(
                "sequence.toml [status] {key} = {rec}, but the replay decoded {}",
                found.unwrap_or_else(|| "none".into())
            ));
        }
    };
    differs(
        "events",
        s.events.map(|x| x.to_string()),
        Some(r.events.to_string()),
    );
    differs(
        "triggers",
        s.triggers.map(|x| x.to_string()),
        Some(r.triggers.to_string()),
    );
    // The manifest's range covers triggers too: CD events must lie inside it.
    if let (Some((lo, hi)), Some((a, b))) =
        (s.t_first_us.zip(s.t_last_us), r.t_first_us.zip(r.t_last_us))
    {
        if a < lo || b > hi {
            out.push(format!(
                "the replay decoded events from {a} to {b} µs, outside the recorded range {lo} ..= {hi} µs: a time word is corrupt"
            ));
        }
    }
    out
}
