//! Writing frame files and `frames.csv`, one committed frame at a time.
use std::path::PathBuf;
use std::sync::Arc;

use super::durable::{sync_dir, write_new_file, AppendFile};
use super::frames::{frame_file_name, FrameMeta, FrameRecord, FRAMES_DIR, FRAME_COLUMNS};
use super::image_file::{encode_image, FrameFileFormat};
use super::shared::Shared;
use super::{LossRecord, FRAMES_FILE};
use crate::device::{ImageLayout, ImageView};
use crate::formats::FormatError;

/// The frame half of a sequence writer.
///
/// A frame is committed in this order: its file is written and synced, the folder entry is
/// synced, then its `frames.csv` row is appended and synced. So a row on disk always has its
/// whole file, and a crash loses at most the frame being written (its file is left without a
/// row, and the reader reports it as an orphan).
pub struct FramesWriter {
    pub(super) shared: Arc<Shared>,
    csv: AppendFile,
    dir: PathBuf,
    layout: Option<ImageLayout>,
    next_ordinal: u64,
    row: String,
    failed: Option<String>,
}

impl FramesWriter {
    pub(super) fn create(shared: Arc<Shared>) -> Result<Self, FormatError> {
        let durability = shared.options.durability;
        let dir = shared.dir.join(FRAMES_DIR);
        std::fs::create_dir_all(&dir).map_err(|e| FormatError::io(&dir, e))?;
        let mut csv = AppendFile::create(&shared.dir.join(FRAMES_FILE), durability, 1 << 12)?;
        csv.write(format!("{}\n", FRAME_COLUMNS.join(",")).as_bytes())?;
        csv.sync()?;
        let layout = shared
            .manifest
            .frame_sensor
            .as_ref()
            .map(|f| ImageLayout::new(f.width, f.height, f.pixel_format));
        Ok(Self {
            shared,
            csv,
            dir,
            layout,
            next_ordinal: 0,
            row: String::new(),
            failed: None,
        })
    }

    /// Encodes (PNG or EXR by pixel format), stores and commits one frame. When this returns,
    /// the frame is durable. The image must have the manifest's frame size and pixel format.
    pub fn write_frame(
        &mut self,
        meta: &FrameMeta,
        image: ImageView<'_>,
    ) -> Result<FrameRecord, FormatError> {
        self.check_layout(meta, image.layout())?;
        let bytes = encode_image(image, self.shared.options.png_compression).map_err(|e| {
            FormatError::unusable(
                &self.dir,
                format!("frame {}: cannot encode: {e}", meta.frame_id),
            )
        })?;
        self.write_encoded(meta, &bytes)
    }

    /// Stores a frame file encoded elsewhere (e.g. by a pool of encoder threads with
    /// [`super::encode_image`]) and commits it. The bytes are stored as given.
    pub fn write_encoded(
        &mut self,
        meta: &FrameMeta,
        file_bytes: &[u8],
    ) -> Result<FrameRecord, FormatError> {
        if let Some(why) = &self.failed {
            return Err(FormatError::unusable(
                self.csv.path(),
                format!("an earlier write failed ({why}); the writer stopped, the sequence is readable up to its last frame"),
            ));
        }
        let Some(layout) = self.layout else {
            return Err(self.no_sensor());
        };
        if let Some(w) = meta.exposure.filter(|w| w.end < w.start) {
            return Err(FormatError::invalid(
                self.csv.path(),
                self.csv.len(),
                format!("frame {} exposure", meta.frame_id),
                format!("{}..{}", w.start, w.end),
                "the exposure ends before it starts",
            ));
        }
        let result = self.commit(meta, layout, file_bytes);
        if let Err(e) = &result {
            self.failed = Some(e.to_string());
        }
        result
    }

    fn commit(
        &mut self,
        meta: &FrameMeta,
        layout: ImageLayout,
        file_bytes: &[u8],
    ) -> Result<FrameRecord, FormatError> {
        let durability = self.shared.options.durability;
        let ext = FrameFileFormat::for_pixel_format(layout.format).extension();
        let file = frame_file_name(self.next_ordinal, ext);
        write_new_file(&self.shared.dir.join(&file), file_bytes, durability)?;
        sync_dir(&self.dir, durability)?;
        let record = FrameRecord {
            frame_id: meta.frame_id,
            exposure: meta.exposure,
            device_ns: meta.device_ns,
            host_ns: meta.host_ns,
            file,
            file_bytes: file_bytes.len() as u64,
        };
        self.row.clear();
        record.to_row(&mut self.row);
        self.csv.write(self.row.as_bytes())?;
        self.csv.sync()?;
        self.next_ordinal += 1;
        Ok(record)
    }

    /// Records a loss in `losses.csv` (synced at once).
    pub fn note_loss(&self, loss: &LossRecord) -> Result<(), FormatError> {
        self.shared.note_loss(loss)
    }

    /// Frames committed so far.
    pub fn frames(&self) -> u64 {
        self.next_ordinal
    }

    pub(super) fn close(mut self) -> Result<u64, FormatError> {
        self.csv.sync()?;
        Ok(self.next_ordinal)
    }

    fn no_sensor(&self) -> FormatError {
        FormatError::unusable(
            self.csv.path(),
            "the manifest has no [frame_sensor]: this sequence stores no frames",
        )
    }

    fn check_layout(&self, meta: &FrameMeta, got: ImageLayout) -> Result<(), FormatError> {
        let Some(want) = self.layout else {
            return Err(self.no_sensor());
        };
        if got != want {
            return Err(FormatError::invalid(
                self.csv.path(),
                self.csv.len(),
                format!("frame {} image", meta.frame_id),
                got,
                format!("the manifest's [frame_sensor] says {want}"),
            ));
        }
        Ok(())
    }
}
