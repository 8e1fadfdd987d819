//! `evshutter info`: what a sequence holds and what recovery found.
use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use evshutter::recorder::sequence_info;

#[derive(Args)]
pub struct InfoArgs {
    /// The sequence folder.
    seq: PathBuf,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

pub fn run(args: InfoArgs) -> Result<()> {
    let info = sequence_info(&args.seq)?;
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&info.to_json())?);
    } else {
        out!("{}", info.to_text());
    }
    Ok(())
}
