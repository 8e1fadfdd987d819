use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use evshutter::acquire::convert::{convert, ConvertOptions};
use evshutter::rig::formats::EventFormat;

use super::{byte_progress, InputArgs};

#[derive(Args)]
pub struct ConvertArgs {
    input: PathBuf,
    /// Output file; `.dat` and `.csv` write triggers to a sibling file (`_trigger.dat`, `_triggers.csv`).
    output: PathBuf,
    /// Output format (default: from the output extension; `.raw` = EVT 3.0, `.h5` = DSEC HDF5): evt3, evt2, evt21, dat, csv, hdf5 (feature hdf5).
    #[arg(long)]
    to: Option<EventFormat>,
    /// Skip reading the output back to check its digests.
    #[arg(long)]
    no_verify: bool,
    #[command(flatten)]
    input_args: InputArgs,
}

pub fn run(args: ConvertArgs) -> Result<()> {
    let bar = byte_progress(&args.input);
    let options = ConvertOptions {
        to: args.to,
        open: args.input_args.open_options(),
        verify: !args.no_verify,
    };
    let report = convert(&args.input, &args.output, &options, Some(&bar))?;
    bar.finish_and_clear();
    outln!(
        "{} → {} ({} → {}): {} CD events, {} triggers{}",
        args.input.display(),
        args.output.display(),
        report.from,
        report.to,
        report.events,
        report.triggers,
        match report.verified {
            Some(true) => ", read back: all four digests match",
            _ => "",
        }
    );
    Ok(())
}
