//! Reading an open sequence: the events of a time window through the index, all events, the
//! frames and their times.
use std::path::{Path, PathBuf};

use super::frames::FrameRecord;
use super::image_file::decode_image;
use super::index::{self, IndexEntry};
use super::losses::LossRecord;
use super::manifest::Manifest;
use super::open::Contents;
use super::recovery::RecoveryReport;
use super::FRAMES_FILE;
use crate::device::Image;
use crate::events::{EventBuffer, Geometry, TriggerEvent};
use crate::formats::file::{EventReader, OpenOptions};
use crate::formats::{DecodeStats, EventFormat, FormatError, StreamDecoder, TimePolicy};

/// Bytes read per step of a window read.
const WINDOW_STEP: usize = 64 << 10;

/// What one window read cost and gave.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct WindowRead {
    pub bytes_read: u64,
    pub events: usize,
    pub triggers: usize,
    pub decode: DecodeStats,
}

/// An open sequence. Opening checks every file and recovers what a stopped recording left;
/// [`SequenceReader::recovery`] says what was found.
pub struct SequenceReader {
    pub(super) contents: Contents,
}

impl SequenceReader {
    /// Opens the sequence at `dir`, recovering whatever a stopped recording left (see
    /// [`SequenceReader::recovery`]). Errors only where nothing sensible can be read: no
    /// `events.raw`, a stream that is not EVT 3.0, a manifest or table line that is corrupt
    /// (each error names the file, byte offset, field and value).
    pub fn open(dir: &Path) -> Result<Self, FormatError> {
        Ok(SequenceReader {
            contents: super::open::open(dir)?,
        })
    }

    /// The absolute time of `events.raw`'s stream time 0 (a multiple of 2²⁴ µs): what a
    /// decoder reading the stream from its start adds
    /// ([`Evt3Decoder::with_time_base`](crate::formats::evt3::Evt3Decoder::with_time_base)).
    pub fn time_base_us(&self) -> i64 {
        self.contents.time_base
    }

    pub fn dir(&self) -> &Path {
        &self.contents.dir
    }

    pub fn manifest(&self) -> &Manifest {
        &self.contents.manifest
    }

    /// What opening found and worked around.
    pub fn recovery(&self) -> &RecoveryReport {
        &self.contents.report
    }

    pub fn geometry(&self) -> Geometry {
        self.contents.geometry
    }

    /// CD events in the usable stream (known from the manifest or counted during recovery).
    pub fn event_count(&self) -> Option<u64> {
        self.contents.events_total
    }

    /// First and last event or trigger time, µs.
    pub fn time_range(&self) -> Option<(i64, i64)> {
        self.contents.time_range
    }

    /// The trigger edges of `triggers.csv`.
    pub fn triggers(&self) -> &[TriggerEvent] {
        &self.contents.triggers
    }

    /// The usable frames (rows whose file is whole), in recording order.
    pub fn frames(&self) -> &[FrameRecord] {
        &self.contents.frames
    }

    /// Losses the recorder reported while recording.
    pub fn losses(&self) -> &[LossRecord] {
        &self.contents.losses
    }

    /// The usable seek-index entries.
    pub fn index(&self) -> &[IndexEntry] {
        &self.contents.index
    }

    pub fn events_path(&self) -> PathBuf {
        self.contents.events_path()
    }

    /// Byte range of the EVT 3.0 stream in `events.raw` (after the header, before a torn byte).
    pub fn stream_range(&self) -> std::ops::Range<u64> {
        self.contents.header_len..self.contents.events_end
    }

    /// Appends every CD event and trigger with `t0 ≤ t < t1`, in order. Reads only the bytes
    /// between the index entries that bracket the window.
    pub fn read_window(
        &self,
        t0: i64,
        t1: i64,
        events: &mut EventBuffer,
        triggers: &mut Vec<TriggerEvent>,
    ) -> Result<WindowRead, FormatError> {
        if t1 <= t0 {
            return Ok(WindowRead::default());
        }
        let (start, end) = index::window(&self.contents.index, t0, t1);
        let from = start.map_or(self.contents.header_len, |e| e.offset);
        let to = end.map_or(self.contents.events_end, |e| e.offset);
        let (n0, m0) = (events.len(), triggers.len());
        let mut read = WindowRead::default();
        let mut decoder = self.contents.decoder_at(start);
        // Decoding goes straight into the caller's buffers, trimmed per step.
        self.contents.read_steps(from, to, WINDOW_STEP, |bytes| {
            read.bytes_read += bytes.len() as u64;
            let (len0, tlen0) = (events.len(), triggers.len());
            decoder.decode(bytes, events, triggers);
            let past_end = events.t.last().is_some_and(|&t| t >= t1)
                || triggers[tlen0..].last().is_some_and(|t| t.t >= t1);
            keep_window(events, len0, t0, t1);
            if triggers.len() > tlen0 {
                let new: Vec<TriggerEvent> = triggers
                    .drain(tlen0..)
                    .filter(|t| t.t >= t0 && t.t < t1)
                    .collect();
                triggers.extend(new);
            }
            !past_end
        })?;
        read.events = events.len() - n0;
        read.triggers = triggers.len() - m0;
        read.decode = decoder.stats().clone();
        Ok(read)
    }

    /// Streams every event of `events.raw` from the start (the Prophesee-file reader).
    pub fn event_reader(&self) -> Result<EventReader, FormatError> {
        EventReader::open(
            &self.events_path(),
            &OpenOptions {
                format: Some(EventFormat::Evt3),
                geometry: Some(self.contents.geometry),
                time_policy: TimePolicy::Monotonic,
            },
        )
    }

    /// Path of the `i`-th usable frame's file.
    pub fn frame_path(&self, i: usize) -> Option<PathBuf> {
        self.contents
            .frames
            .get(i)
            .map(|f| self.contents.dir.join(&f.file))
    }

    /// Decodes the `i`-th usable frame.
    pub fn read_frame(&self, i: usize) -> Result<Image, FormatError> {
        let record = self.contents.frames.get(i).ok_or_else(|| {
            FormatError::unusable(
                &self.contents.dir.join(FRAMES_FILE),
                format!(
                    "frame index {i} out of range ({} frames)",
                    self.contents.frames.len()
                ),
            )
        })?;
        let path = self.contents.dir.join(&record.file);
        let bytes = std::fs::read(&path).map_err(|e| FormatError::io(&path, e))?;
        decode_image(&bytes, &path)
    }

    /// Indices of the frames whose exposure overlaps `t0 ≤ t < t1` (frames without a known
    /// exposure are not included).
    pub fn frames_in(&self, t0: i64, t1: i64) -> Vec<usize> {
        (0..self.contents.frames.len())
            .filter(|&i| {
                self.contents.frames[i]
                    .exposure
                    .is_some_and(|w| w.start < t1 && w.end >= t0)
            })
            .collect()
    }
}

/// Keeps, of the events appended from `from` on, those with `t0 ≤ t < t1` (they are sorted).
fn keep_window(events: &mut EventBuffer, from: usize, t0: i64, t1: i64) {
    let a = from + events.t[from..].partition_point(|&t| t < t0);
    let b = from + events.t[from..].partition_point(|&t| t < t1);
    events.x.truncate(b);
    events.y.truncate(b);
    events.t.truncate(b);
    events.on.truncate(b);
    if a > from {
        events.x.drain(from..a);
        events.y.drain(from..a);
        events.t.drain(from..a);
        events.on.drain(from..a);
    }
}
