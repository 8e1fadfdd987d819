use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use evshutter::acquire::inspect::inspect_file;

use super::{byte_progress, InputArgs};

#[derive(Args)]
pub struct InspectArgs {
    /// Event file: .raw (EVT 2.0/2.1/3.0), headerless .evt3/.evt2/.evt21, .dat or .csv.
    file: PathBuf,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
    /// Exit with an error if the decoder had to drop or repair anything.
    #[arg(long)]
    strict: bool,
    #[command(flatten)]
    input: InputArgs,
}

pub fn run(args: InspectArgs) -> Result<()> {
    let bar = byte_progress(&args.file);
    let report = inspect_file(&args.file, &args.input.open_options(), Some(&bar))?;
    bar.finish_and_clear();
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&report.to_json())?);
    } else {
        out!("{}", report.to_text());
    }
    let warnings = report.warnings();
    if args.strict && !warnings.is_empty() {
        anyhow::bail!("{}: {}", args.file.display(), warnings.join("; "));
    }
    Ok(())
}
