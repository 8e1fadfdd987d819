//! `evshutter convert`: lossless conversion between event formats.
//!
//! The input streams through chunk by chunk (any file size), its digests are computed on the
//! way, and with `verify` the output is read back and must give the same four digests, the same
//! trigger edges and the same Σt — so "lossless" is checked, not assumed.
use std::path::{Path, PathBuf};

use evshutter_rig::events::DigestHex;
use evshutter_rig::formats::file::{EventReader, EventWriter, OpenOptions};
use evshutter_rig::formats::{EventFormat, FormatError};
use indicatif::ProgressBar;

use crate::acquire::inspect::summarise_chunks;

/// Why a conversion failed; each names the file it is about.
#[derive(Debug, thiserror::Error)]
pub enum ConvertError {
    #[error("{}: input and output are the same file", path.display())]
    SameFile { path: PathBuf },
    #[error(
        "{}: cannot tell the output format from the extension; pass --to evt3|evt2|dat|csv|hdf5",
        path.display()
    )]
    UnknownFormat { path: PathBuf },
    /// Reading the input or writing the output failed (the error names the file).
    #[error(transparent)]
    Format(#[from] FormatError),
    /// The finished output could not take its name.
    #[error("renaming {} to {}", from.display(), to.display())]
    Rename {
        from: PathBuf,
        to: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The output, read back, could not be read.
    #[error("reading back {}", path.display())]
    ReadBack {
        path: PathBuf,
        #[source]
        source: Box<FormatError>,
    },
    /// The output, read back, holds other events than the input.
    #[error(
        "{}: read back differs from {} (events {} vs {}, triggers {} vs {})",
        output.display(), input.display(), events.0, events.1, triggers.0, triggers.1
    )]
    Differs {
        output: PathBuf,
        input: PathBuf,
        /// (read back, input)
        events: (u64, u64),
        triggers: (u64, u64),
    },
}

#[derive(Clone, Copy, Debug, Default)]
pub struct ConvertOptions {
    /// Output format; by default taken from the output file's extension.
    pub to: Option<EventFormat>,
    pub open: OpenOptions,
    /// Read the output back and compare digests.
    pub verify: bool,
}

#[derive(Clone, Debug)]
pub struct ConvertReport {
    pub from: EventFormat,
    pub to: EventFormat,
    pub events: u64,
    pub triggers: u64,
    pub digests: DigestHex,
    /// Some(true) when the output was read back and matched.
    pub verified: Option<bool>,
}

/// The format an output path asks for: `.raw`/`.evt3` → EVT 3.0, `.evt2` → EVT 2.0,
/// `.evt21` → EVT 2.1, `.dat`, `.csv`, `.h5`/`.hdf5` → DSEC-style HDF5.
pub fn format_for_output(path: &Path) -> Option<EventFormat> {
    let ext = path.extension()?.to_str()?.to_ascii_lowercase();
    match ext.as_str() {
        "raw" | "evt3" => Some(EventFormat::Evt3),
        "evt2" => Some(EventFormat::Evt2),
        "evt21" => Some(EventFormat::Evt21 { legacy: true }),
        "dat" => Some(EventFormat::Dat),
        "csv" => Some(EventFormat::Csv),
        "h5" | "hdf5" => Some(EventFormat::Hdf5),
        _ => None,
    }
}

pub fn convert(
    input: &Path,
    output: &Path,
    options: &ConvertOptions,
    progress: Option<&ProgressBar>,
) -> Result<ConvertReport, ConvertError> {
    if same_file(input, output) {
        return Err(ConvertError::SameFile {
            path: output.to_path_buf(),
        });
    }
    let to = match options.to.or_else(|| format_for_output(output)) {
        Some(f) => f,
        None => {
            return Err(ConvertError::UnknownFormat {
                path: output.to_path_buf(),
            })
        }
    };
    let mut reader = EventReader::open(input, &options.open)?;
    // A single-file format is written under a temporary name and renamed when whole, so a full
    // disk or a kill never leaves a partial file under the output's name; DAT and CSV (which
    // write sidecars named after the output) remove their partial output on error instead.
    let single_file = !matches!(to, EventFormat::Dat | EventFormat::Csv);
    let target = if single_file {
        crate::image::save::temporary_name(output)
    } else {
        output.to_path_buf()
    };
    let written = (|| -> Result<_, ConvertError> {
        let mut writer = EventWriter::create(&target, to, reader.geometry(), reader.header())?;
        let summary = summarise_chunks(&mut reader, progress, |events, triggers| {
            writer
                .write(events.as_slice(), triggers)
                .map_err(ConvertError::from)
        })?;
        writer.finish()?;
        if single_file {
            std::fs::rename(&target, output).map_err(|source| ConvertError::Rename {
                from: target.clone(),
                to: output.to_path_buf(),
                source,
            })?;
        }
        Ok(summary)
    })();
    let summary = match written {
        Ok(s) => s,
        Err(e) => {
            let _ = std::fs::remove_file(&target);
            return Err(e);
        }
    };
    if let Some(stats) = reader.decode_stats() {
        for warning in stats.anomalies() {
            tracing::warn!("{}: {warning}", input.display());
        }
    }
    let mut report = ConvertReport {
        from: reader.format(),
        to,
        events: summary.events,
        triggers: summary.triggers.count,
        digests: summary.digests(),
        verified: None,
    };
    if options.verify {
        let read_back = OpenOptions {
            format: Some(to),
            geometry: reader.geometry(),
            ..options.open
        };
        let again =
            crate::acquire::inspect::inspect_file(output, &read_back, None).map_err(|source| {
                ConvertError::ReadBack {
                    path: output.to_path_buf(),
                    source: Box::new(source),
                }
            })?;
        let same = again.summary.digests() == report.digests
            && again.summary.triggers == summary.triggers
            && again.summary.sum_t_us == summary.sum_t_us;
        if !same {
            return Err(ConvertError::Differs {
                output: output.to_path_buf(),
                input: input.to_path_buf(),
                events: (again.summary.events, summary.events),
                triggers: (again.summary.triggers.count, summary.triggers.count),
            });
        }
        report.verified = Some(true);
    }
    Ok(report)
}

fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}
