//! What the `.dat` and CSV writers share: a buffered output file created, synced to disk at
//! the end, and the column check of what they are asked to write.
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use crate::events::EventSlice;
use crate::formats::FormatError;

const WRITE_BUFFER_BYTES: usize = 1 << 16;

/// Creates (or truncates) `path`, buffered.
pub(crate) fn create_buffered(path: &Path) -> Result<BufWriter<File>, FormatError> {
    let file = File::create(path).map_err(|e| FormatError::io(path, e))?;
    Ok(BufWriter::with_capacity(WRITE_BUFFER_BYTES, file))
}

/// Flushes `out` (the file at `path`) and syncs it to disk.
pub(crate) fn finish_file(path: &Path, mut out: BufWriter<File>) -> Result<(), FormatError> {
    out.flush().map_err(|e| FormatError::io(path, e))?;
    out.get_ref()
        .sync_all()
        .map_err(|e| FormatError::io(path, e))
}

/// Guards the indexing of the write loop: columns of different lengths are a caller bug, reported
/// instead of panicking.
pub(crate) fn check_columns(path: &Path, events: EventSlice<'_>) -> Result<(), FormatError> {
    let n = events.t.len();
    if events.x.len() == n && events.y.len() == n && events.on.len() == n {
        return Ok(());
    }
    Err(FormatError::unusable(
        path,
        format!(
            "event columns differ in length: t {n}, x {}, y {}, on {}",
            events.x.len(),
            events.y.len(),
            events.on.len()
        ),
    ))
}
