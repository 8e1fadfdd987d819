use std::fs::File;
use std::io::Read;
use std::path::Path;

use crate::events::Geometry;
use crate::formats::common::EventFormat;
use crate::formats::error::FormatError;
use crate::formats::raw_header::RawHeader;

/// What a file is, before any event is read.
#[derive(Clone, Debug)]
pub struct Detected {
    pub format: EventFormat,
    pub geometry: Option<Geometry>,
    /// The `.raw` header, for EVT streams that have one.
    pub header: Option<RawHeader>,
}

/// The first bytes of every HDF5 file (its format signature at offset 0).
const HDF5_SIGNATURE: &[u8; 8] = b"\x89HDF\r\n\x1a\n";

/// How many bytes are read to find the header (real headers are well below 4 KiB).
const HEADER_PROBE: u64 = 64 * 1024;

/// Decides the format and geometry of `path`.
///
/// The format comes from `format` if given, else from the file's extension (`.dat`, `.csv`,
/// `.h5`/`.hdf5`), else from the HDF5 signature, else from the `.raw` header, else from an EVT extension (`.evt3`, `.evt2`, `.evt21`). The
/// geometry comes from the header (or `.dat` header, read later), else from `geometry`; the two
/// must agree when both exist.
pub fn detect(
    path: &Path,
    format: Option<EventFormat>,
    geometry: Option<Geometry>,
) -> Result<Detected, FormatError> {
    refuse_non_regular(path)?;
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default();
    let by_ext = match ext.as_str() {
        "dat" => Some(EventFormat::Dat),
        "csv" => Some(EventFormat::Csv),
        "h5" | "hdf5" => Some(EventFormat::Hdf5),
        _ => None,
    };
    if let Some(f @ (EventFormat::Dat | EventFormat::Csv | EventFormat::Hdf5)) = format.or(by_ext) {
        return Ok(Detected {
            format: f,
            geometry,
            header: None,
        });
    }
    let mut probe = Vec::new();
    File::open(path)
        .and_then(|f| f.take(HEADER_PROBE).read_to_end(&mut probe))
        .map_err(|e| FormatError::io(path, e))?;
    if probe.is_empty() {
        return Err(FormatError::unusable(path, "the file is empty"));
    }
    if format.is_none() && probe.starts_with(HDF5_SIGNATURE) {
        return Ok(Detected {
            format: EventFormat::Hdf5,
            geometry,
            header: None,
        });
    }
    let header = RawHeader::parse(&probe);
    let described = header
        .describe()
        .map_err(|reason| FormatError::unusable(path, reason))?;
    let by_evt_ext = match ext.as_str() {
        "evt3" => Some(EventFormat::Evt3),
        "evt2" => Some(EventFormat::Evt2),
        "evt21" => Some(EventFormat::Evt21 { legacy: true }),
        _ => None,
    };
    let format = match (format, described) {
        (Some(f), Some(d)) if !same_family(f, d.format) => {
            return Err(FormatError::unusable(
                path,
                format!(
                    "the header names {} but {} was asked for: drop --format (the header is right unless the file was mislabelled)",
                    d.format, f
                ),
            ))
        }
        (Some(f), _) => f,
        (None, Some(d)) => d.format,
        (None, None) => by_evt_ext.ok_or_else(|| {
            FormatError::unusable(
                path,
                if header.len > 0 {
                    "the .raw header names no format (no `format`, `evt` or known `system_ID` key); pass --format evt2|evt21|evt3"
                } else {
                    "no header and no known extension: pass --format evt2|evt21|evt3 (and --geometry WxH)"
                },
            )
        })?,
    };
    let header_geometry = described.and_then(|d| d.geometry);
    let geometry = match (header_geometry, geometry) {
        (Some(h), Some(g)) if h != g => {
            return Err(FormatError::unusable(
                path,
                format!("the header says geometry {h} but {g} was given"),
            ))
        }
        (h, g) => h.or(g),
    };
    Ok(Detected {
        format,
        geometry,
        header: (header.len > 0).then_some(header),
    })
}

/// EVT 2.1 and its legacy word order are one format as far as a header is concerned.
fn same_family(a: EventFormat, b: EventFormat) -> bool {
    match (a, b) {
        (EventFormat::Evt21 { .. }, EventFormat::Evt21 { .. }) => true,
        _ => a == b,
    }
}

/// Event files are read twice (the header probe, then the stream): a FIFO, a pipe or a
/// terminal would hang or fail with "Illegal seek", so only regular files are accepted.
fn refuse_non_regular(path: &Path) -> Result<(), FormatError> {
    let meta = std::fs::metadata(path).map_err(|e| FormatError::io(path, e))?;
    if meta.is_file() {
        return Ok(());
    }
    let what = if meta.is_dir() {
        "a folder"
    } else {
        "not a regular file (a FIFO, pipe or device)"
    };
    Err(FormatError::unusable(
        path,
        format!("{what}: event files are read twice (header, then stream), so give a regular file (save a stream to a file first)"),
    ))
}
