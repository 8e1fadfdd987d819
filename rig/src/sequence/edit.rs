//! Changes to a finished sequence that no live recorder can make: exposure windows that trigger
//! sync computes afterwards, and the calibration slot of the manifest. Each file is replaced
//! atomically (a reader sees the old version or the new one), never edited in place.
use std::path::Path;

use super::durable::{write_atomic, Durability};
use super::frames::{FrameRecord, FRAME_COLUMNS};
use super::manifest::Manifest;
use super::table;
use super::{FRAMES_FILE, MANIFEST_FILE};
use crate::formats::FormatError;
use crate::sync::ExposureWindow;

/// Sets the exposure window of frames, by file name (`frames/000012.png`, as in
/// [`FrameRecord::file`]), and rewrites `frames.csv` atomically. Returns how many rows changed.
/// Every name must be a row of `frames.csv`; a torn last line is dropped from the new file.
pub fn update_exposures(
    dir: &Path,
    updates: &[(String, Option<ExposureWindow>)],
) -> Result<usize, FormatError> {
    let path = dir.join(FRAMES_FILE);
    let mut rows = Vec::new();
    table::read(&path, &FRAME_COLUMNS, |row| {
        rows.push(FrameRecord::from_row(row)?);
        Ok(())
    })?;
    let mut changed = 0;
    for (file, window) in updates {
        if let Some(w) = window.filter(|w| w.end < w.start || w.start < 0) {
            return Err(FormatError::invalid(
                &path,
                0,
                format!("exposure of {file}"),
                format!("{}..{}", w.start, w.end),
                "an exposure is 0 ≤ start ≤ end",
            ));
        }
        let row = rows.iter_mut().find(|r| &r.file == file).ok_or_else(|| {
            FormatError::invalid(&path, 0, "file", file, "no frames.csv row names this file")
        })?;
        if row.exposure != *window {
            row.exposure = *window;
            changed += 1;
        }
    }
    let mut text = FRAME_COLUMNS.join(",") + "\n";
    for r in &rows {
        r.to_row(&mut text);
    }
    write_atomic(&path, text.as_bytes(), Durability::Fsync)?;
    Ok(changed)
}

/// Loads the manifest, lets `change` edit it (e.g. fill `[calibration]`), checks it and
/// replaces `sequence.toml` atomically. The completion marker and totals are kept as they were.
pub fn update_manifest(
    dir: &Path,
    change: impl FnOnce(&mut Manifest),
) -> Result<Manifest, FormatError> {
    let path = dir.join(MANIFEST_FILE);
    let mut m = Manifest::load(&path)?;
    let status = m.status.clone();
    change(&mut m);
    m.status = status;
    m.validate(&path)?;
    m.store(&path, Durability::Fsync)?;
    Ok(m)
}
