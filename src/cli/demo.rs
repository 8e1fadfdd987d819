use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use evshutter::convert::{convert, ConvertOptions};
use evshutter::inspect::inspect_file;
use evshutter::rig::formats::file::{EventWriter, OpenOptions};
use evshutter::rig::formats::EventFormat;
use evshutter::rig::Geometry;
use evshutter::synthetic::moving_bar;

#[derive(Args)]
pub struct DemoArgs {
    /// Folder for the demo's files.
    #[arg(long, default_value = "evshutter-demo")]
    out: PathBuf,
}

/// What exists today of the main job: synthetic events of a moving bar (with GS-strobe trigger
/// edges) are recorded as a Metavision-compatible EVT 3.0 `.raw`, inspected, and converted to
/// every other format with the digests checked. Correction joins the demo with its issue.
pub fn run(args: DemoArgs) -> Result<()> {
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let geometry = Geometry::new(640, 480);
    let (events, triggers) = moving_bar(geometry, 1_000_000, 800.0, 1);
    let raw = args.out.join("moving_bar.raw");
    let mut writer = EventWriter::create(&raw, EventFormat::Evt3, Some(geometry), None)?;
    writer.write(events.as_slice(), &triggers)?;
    writer.finish()?;
    let report = inspect_file(&raw, &OpenOptions::default(), None)?;
    out!("{}", report.to_text());
    for (name, format) in [
        ("moving_bar_evt2.raw", EventFormat::Evt2),
        ("moving_bar_td.dat", EventFormat::Dat),
        ("moving_bar.csv", EventFormat::Csv),
    ] {
        let out = args.out.join(name);
        let options = ConvertOptions {
            to: Some(format),
            verify: true,
            ..ConvertOptions::default()
        };
        let r = convert(&raw, &out, &options, None)?;
        outln!(
            "converted to {:<28} {} events, {} triggers, digests match",
            out.display(),
            r.events,
            r.triggers
        );
    }
    Ok(())
}
