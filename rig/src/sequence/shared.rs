//! What the two halves of a [`super::SequenceWriter`] share (the events and the frames writer,
//! on their own threads): the folder, the manifest as created, the options and `losses.csv`.
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use super::durable::AppendFile;
use super::losses::{LossRecord, LOSS_COLUMNS};
use super::manifest::Manifest;
use super::writer_options::WriterOptions;
use super::LOSSES_FILE;
use crate::formats::FormatError;

pub(super) struct Shared {
    pub dir: PathBuf,
    pub manifest: Manifest,
    pub options: WriterOptions,
    losses: Mutex<LossFile>,
}

/// `losses.csv`, appended to and synced one row at a time (a loss is never lost with a crash).
struct LossFile {
    file: AppendFile,
    rows: u64,
    row: String,
}

impl Shared {
    /// Creates `losses.csv` (its header synced) in `dir`, which holds `manifest`.
    pub fn create(
        dir: &Path,
        manifest: Manifest,
        options: WriterOptions,
    ) -> Result<Self, FormatError> {
        let mut losses = AppendFile::create(&dir.join(LOSSES_FILE), options.durability, 1 << 12)?;
        losses.write(format!("{}\n", LOSS_COLUMNS.join(",")).as_bytes())?;
        losses.sync()?;
        Ok(Shared {
            dir: dir.to_path_buf(),
            manifest,
            options,
            losses: Mutex::new(LossFile {
                file: losses,
                rows: 0,
                row: String::new(),
            }),
        })
    }

    pub fn note_loss(&self, loss: &LossRecord) -> Result<(), FormatError> {
        let mut f = self.losses.lock().unwrap_or_else(|e| e.into_inner());
        let f = &mut *f;
        f.row.clear();
        loss.to_row(&mut f.row);
        f.file.write(f.row.as_bytes())?;
        f.file.sync()?;
        f.rows += 1;
        Ok(())
    }

    /// Syncs `losses.csv`; returns the rows it holds.
    pub fn sync_losses(&self) -> Result<u64, FormatError> {
        let mut f = self.losses.lock().unwrap_or_else(|e| e.into_inner());
        f.file.sync()?;
        Ok(f.rows)
    }
}
