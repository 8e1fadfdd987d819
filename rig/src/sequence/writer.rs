//! Creating and finishing a sequence; the two halves (events, frames) can run on their own
//! threads.
use std::path::Path;
use std::sync::Arc;

use super::durable::sync_dir;
use super::events_writer::{EventCounts, EventsWriter};
use super::frames::{FrameMeta, FrameRecord};
use super::frames_writer::FramesWriter;
use super::losses::LossRecord;
use super::manifest::{Manifest, Status};
use super::shared::Shared;
use super::writer_options::WriterOptions;

use super::MANIFEST_FILE;
use crate::device::ImageView;
use crate::events::{EventSlice, TriggerEvent};
use crate::formats::date::utc_now_string;
use crate::formats::FormatError;

/// Writes one sequence folder (see `docs/format.md`).
///
/// ```text
/// SequenceWriter::create(dir, &manifest, options)
///   ├─ write_events(events, triggers)   // time-sorted across calls
///   ├─ write_frame(&meta, image)        // each frame durable when it returns
///   ├─ note_loss(&loss)                 // device overflows, dropped frames, …
///   ├─ into_parts() → (EventsWriter, FramesWriter) for two threads, from_parts() to rejoin
///   └─ finish()                         // syncs, then marks the manifest complete
/// ```
///
/// Dropping the writer without [`SequenceWriter::finish`] (or a crash) leaves the sequence
/// readable up to the last checkpoint / frame, with the manifest saying it is incomplete.
pub struct SequenceWriter {
    events: EventsWriter,
    frames: FramesWriter,
}

impl SequenceWriter {
    /// Creates the folder `dir` (which must not exist or be empty) with all files, and the
    /// manifest marked incomplete.
    pub fn create(
        dir: &Path,
        manifest: &Manifest,
        options: WriterOptions,
    ) -> Result<Self, FormatError> {
        check_options(dir, &options)?;
        let manifest_path = dir.join(MANIFEST_FILE);
        manifest.validate(&manifest_path)?;
        if let Ok(mut entries) = std::fs::read_dir(dir) {
            if entries.next().is_some() {
                return Err(FormatError::unusable(
                    dir,
                    "the folder exists and is not empty: a sequence is never written over another",
                ));
            }
        }
        std::fs::create_dir_all(dir).map_err(|e| FormatError::io(dir, e))?;
        let mut m = manifest.clone();
        m.status = Status::default();
        m.store(&manifest_path, options.durability)?;
        let shared = Arc::new(Shared::create(dir, m, options)?);
        let events = EventsWriter::create(Arc::clone(&shared))?;
        let frames = FramesWriter::create(shared)?;
        sync_dir(dir, options.durability)?;
        Ok(Self { events, frames })
    }

    /// See [`EventsWriter::write`].
    pub fn write_events(
        &mut self,
        events: EventSlice<'_>,
        triggers: &[TriggerEvent],
    ) -> Result<(), FormatError> {
        self.events.write(events, triggers)
    }

    /// Commits a frame at a frame boundary: first a checkpoint of the event stream, then the
    /// frame ([`FramesWriter::write_frame`]). When it returns, the frame and every event and
    /// trigger written before it are durable, so a crash leaves the sequence whole up to its
    /// last frame. (Writers fed from two threads get the same by calling
    /// [`EventsWriter::checkpoint`] at their own frame boundaries.)
    pub fn write_frame(
        &mut self,
        meta: &FrameMeta,
        image: ImageView<'_>,
    ) -> Result<FrameRecord, FormatError> {
        self.events.checkpoint()?;
        self.frames.write_frame(meta, image)
    }

    pub fn note_loss(&self, loss: &LossRecord) -> Result<(), FormatError> {
        self.events.note_loss(loss)
    }

    /// See [`EventsWriter::checkpoint`].
    pub fn checkpoint(&mut self) -> Result<(), FormatError> {
        self.events.checkpoint()
    }

    pub fn events(&mut self) -> &mut EventsWriter {
        &mut self.events
    }

    pub fn frames(&mut self) -> &mut FramesWriter {
        &mut self.frames
    }

    pub fn dir(&self) -> &Path {
        &self.events.shared.dir
    }

    /// The two halves, to feed from two threads.
    pub fn into_parts(self) -> (EventsWriter, FramesWriter) {
        (self.events, self.frames)
    }

    /// Rejoins halves made by one [`SequenceWriter::into_parts`].
    pub fn from_parts(events: EventsWriter, frames: FramesWriter) -> Result<Self, FormatError> {
        if !Arc::ptr_eq(&events.shared, &frames.shared) {
            return Err(FormatError::unusable(
                &events.shared.dir,
                format!(
                    "the frames writer belongs to another sequence ({})",
                    frames.shared.dir.display()
                ),
            ));
        }
        Ok(Self { events, frames })
    }

    /// Syncs everything, then replaces the manifest with one marked complete and carrying the
    /// totals. Returns that manifest.
    pub fn finish(self) -> Result<Manifest, FormatError> {
        let shared = Arc::clone(&self.events.shared);
        let (counts, summary) = self.events.close()?;
        let frames = self.frames.close()?;
        let losses = shared.sync_losses()?;
        let EventCounts {
            events,
            on_events,
            triggers,
            t_first_us,
            t_last_us,
            raw_bytes,
            index_entries,
        } = counts;
        // Before the completion marker: a complete sequence always has its sums.
        super::sums::write_for(&shared.dir, shared.options.durability)?;
        let mut m = shared.manifest.clone();
        m.status = Status {
            complete: true,
            finished: Some(utc_now_string()),
            events: Some(events),
            on_events: Some(on_events),
            triggers: Some(triggers),
            frames: Some(frames),
            losses: Some(losses),
            t_first_us,
            t_last_us,
            events_raw_bytes: Some(raw_bytes),
            index_entries: Some(index_entries),
            digests: summary.map(|s| s.digests().into()),
        };
        m.store(&shared.dir.join(MANIFEST_FILE), shared.options.durability)?;
        Ok(m)
    }
}

fn check_options(dir: &Path, o: &WriterOptions) -> Result<(), FormatError> {
    let bad = |field: &str, value: String| {
        Err(FormatError::invalid(
            dir,
            0,
            field,
            value,
            "must be positive",
        ))
    };
    if o.index_interval_us <= 0 {
        return bad("index_interval_us", o.index_interval_us.to_string());
    }
    if o.index_interval_bytes == 0 {
        return bad("index_interval_bytes", "0".into());
    }
    if o.checkpoint_interval_us <= 0 {
        return bad(
            "checkpoint_interval_us",
            o.checkpoint_interval_us.to_string(),
        );
    }
    Ok(())
}
