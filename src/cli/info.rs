//! `evshutter info`: what a sequence holds and what recovery found; `--verify` also proves the
//! stream is what was recorded (checksums, a full decode, every manifest count).
use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::Args;
use evshutter::acquire::recorder::sequence_info;
use evshutter::rig::sequence::{SequenceReader, Verification};

#[derive(Args)]
pub struct InfoArgs {
    /// The sequence folder.
    seq: PathBuf,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
    /// Check events.raw against events.sums, decode the whole stream (time must not run
    /// backwards or leave the recorded range) and check every count of the manifest; for a
    /// recording that stopped, report what lies after its last checkpoint. Exits 1 on any
    /// failure.
    #[arg(long)]
    verify: bool,
}

pub fn run(args: InfoArgs) -> Result<()> {
    let info = sequence_info(&args.seq)?;
    let verification = if args.verify {
        let reader = SequenceReader::open(&args.seq)
            .with_context(|| format!("opening {}", args.seq.display()))?;
        Some(reader.verify()?)
    } else {
        None
    };
    if args.json {
        let mut json = info.to_json();
        if let (Some(v), Some(obj)) = (&verification, json.as_object_mut()) {
            obj.insert("verification".into(), serde_json::to_value(v)?);
        }
        outln!("{}", serde_json::to_string_pretty(&json)?);
    } else {
        out!("{}", info.to_text());
        match &verification {
            Some(v) => out!("{}", verification_text(v)),
            None => outln!("verified    no (info --verify checks every byte and count)"),
        }
    }
    if let Some(v) = verification.filter(|v| !v.ok()) {
        bail!(
            "{}: verification failed ({} problems)",
            args.seq.display(),
            v.problems.len()
        );
    }
    Ok(())
}

fn verification_text(v: &Verification) -> String {
    let mut s = String::new();
    let sums = v.blocks_checked.map_or("no events.sums".to_string(), |n| {
        format!("{n} blocks checksummed")
    });
    s += &format!(
        "verified    {}: {sums}; decoded {} CD events, {} triggers\n",
        if v.ok() { "ok" } else { "FAILED" },
        v.events,
        v.triggers
    );
    for p in &v.problems {
        s += &format!("  problem   {p}\n");
    }
    for n in &v.notes {
        s += &format!("  note      {n}\n");
    }
    if let Some(a) = &v.after_checkpoint {
        let at = match (a.checkpoint_t_us, a.checkpoint_offset) {
            (Some(t), Some(o)) => format!("the last checkpoint ({t} µs, byte {o})"),
            _ => "the start (no checkpoint was written)".to_string(),
        };
        s += &format!(
            "not durable after {at}: {} bytes, {} CD events, {} triggers (written but not synced when the recording stopped; what the recorder still held in memory is lost)\n",
            a.bytes, a.events, a.triggers
        );
    }
    s
}
