use std::path::{Path, PathBuf};

use hdf5_metno as h5;

use super::{EVENTS, HEIGHT, MS_TO_IDX, TRIGGERS, T_OFFSET, WIDTH};
use crate::events::{EventSlice, Geometry, TriggerEvent};
use crate::formats::FormatError;

/// Rows per HDF5 chunk: large enough that per-chunk overhead vanishes, small enough that a
/// reader of a short time window decompresses little.
const CHUNK_ROWS: usize = 1 << 16;
/// zlib level of the columns (1: most of the size gain at a fraction of the time of 6).
const DEFLATE_LEVEL: u8 = 1;

/// Writes a DSEC-style HDF5 event file (see the module docs), chunk by chunk.
///
/// `t_offset` is the time of the first event or trigger written; every later time is stored
/// as u32 µs after it, so a file spans at most 2³² µs (71.6 min) — a longer stream is refused
/// with an error naming the event, never wrapped. Input must be time-sorted across calls.
pub struct Hdf5Writer {
    path: PathBuf,
    file: h5::File,
    x: h5::Dataset,
    y: h5::Dataset,
    t: h5::Dataset,
    p: h5::Dataset,
    ms_to_idx: h5::Dataset,
    trigger_t: h5::Dataset,
    trigger_channel: h5::Dataset,
    trigger_rising: h5::Dataset,
    t_offset: Option<i64>,
    events_written: usize,
    triggers_written: usize,
    last_event_t: i64,
    last_trigger_t: i64,
    /// The next millisecond whose first event index is still to be found.
    next_ms: u64,
    ms_written: usize,
}

fn h5_error(path: &Path, what: &str) -> impl Fn(h5::Error) -> FormatError {
    let path = path.to_path_buf();
    let what = what.to_string();
    move |e| FormatError::unusable(&path, format!("HDF5: {what}: {e}"))
}

/// An empty, growable, chunked, compressed 1-D dataset.
fn column<T: h5::H5Type>(
    path: &Path,
    group: &h5::Group,
    name: &str,
) -> Result<h5::Dataset, FormatError> {
    let mut builder = group.new_dataset::<T>().chunk(CHUNK_ROWS);
    if h5::filters::deflate_available() {
        builder = builder.shuffle().deflate(DEFLATE_LEVEL);
    }
    builder
        .shape(0..)
        .create(name)
        .map_err(h5_error(path, &format!("creating {name}")))
}

/// Appends `values` to a growable 1-D dataset that holds `len` values.
fn append<T: h5::H5Type>(
    path: &Path,
    ds: &h5::Dataset,
    name: &str,
    len: usize,
    values: &[T],
) -> Result<(), FormatError> {
    if values.is_empty() {
        return Ok(());
    }
    let end = len + values.len();
    ds.resize(end)
        .and_then(|()| ds.write_slice(values, len..end))
        .map_err(h5_error(path, &format!("writing {name}")))
}

impl Hdf5Writer {
    pub fn create(path: &Path, geometry: Option<Geometry>) -> Result<Self, FormatError> {
        let file = super::builder()
            .create(path)
            .map_err(h5_error(path, "creating the file"))?;
        let events = file
            .create_group(EVENTS)
            .map_err(h5_error(path, "creating group events"))?;
        let triggers = file
            .create_group(TRIGGERS)
            .map_err(h5_error(path, "creating group triggers"))?;
        if let Some(g) = geometry {
            for (name, value) in [(WIDTH, g.width), (HEIGHT, g.height)] {
                file.new_attr::<u32>()
                    .create(name)
                    .and_then(|a| a.write_scalar(&u32::from(value)))
                    .map_err(h5_error(path, &format!("writing attribute {name}")))?;
            }
        }
        Ok(Self {
            path: path.to_path_buf(),
            x: column::<u16>(path, &events, "x")?,
            y: column::<u16>(path, &events, "y")?,
            t: column::<u32>(path, &events, "t")?,
            p: column::<u8>(path, &events, "p")?,
            ms_to_idx: column::<u64>(path, &file, MS_TO_IDX)?,
            trigger_t: column::<u32>(path, &triggers, "t")?,
            trigger_channel: column::<u8>(path, &triggers, "channel")?,
            trigger_rising: column::<u8>(path, &triggers, "rising")?,
            file,
            t_offset: None,
            events_written: 0,
            triggers_written: 0,
            last_event_t: i64::MIN,
            last_trigger_t: i64::MIN,
            next_ms: 0,
            ms_written: 0,
        })
    }

    /// Time of `t` after `t_offset` as stored, or an error naming `what`.
    fn relative(
        &self,
        t_offset: i64,
        t: i64,
        what: impl Fn() -> String,
    ) -> Result<u32, FormatError> {
        t.checked_sub(t_offset)
            .and_then(|d| u32::try_from(d).ok())
            .ok_or_else(|| {
                FormatError::unusable(
                    &self.path,
                    format!(
                        "{}: t = {t} µs is {} µs after t_offset = {t_offset} µs; a DSEC file stores u32 µs after t_offset (0..=4294967295, 71.6 min)",
                        what(),
                        t as i128 - t_offset as i128
                    ),
                )
            })
    }

    pub fn write(
        &mut self,
        events: EventSlice<'_>,
        triggers: &[TriggerEvent],
    ) -> Result<(), FormatError> {
        let t_offset = match self.t_offset {
            Some(t) => t,
            None => {
                let first = [events.t.first(), triggers.first().map(|t| &t.t)]
                    .into_iter()
                    .flatten()
                    .min();
                match first {
                    Some(&t) => *self.t_offset.insert(t),
                    None => return Ok(()),
                }
            }
        };
        let n = events.len();
        let mut t = Vec::with_capacity(n);
        let mut ms = Vec::new();
        for (i, &time) in events.t.iter().enumerate() {
            let index = self.events_written + i;
            if time < self.last_event_t {
                return Err(FormatError::unusable(
                    &self.path,
                    format!(
                        "event {index}: t = {time} µs is before the previous event's {} µs (input must be time-sorted)",
                        self.last_event_t
                    ),
                ));
            }
            self.last_event_t = time;
            let rel = self.relative(t_offset, time, || format!("event {index}"))?;
            while self.next_ms * 1000 <= u64::from(rel) {
                ms.push(index as u64);
                self.next_ms += 1;
            }
            t.push(rel);
        }
        let p: Vec<u8> = events.on.iter().map(|&on| u8::from(on)).collect();
        let len = self.events_written;
        append(&self.path, &self.x, "events/x", len, events.x)?;
        append(&self.path, &self.y, "events/y", len, events.y)?;
        append(&self.path, &self.t, "events/t", len, &t)?;
        append(&self.path, &self.p, "events/p", len, &p)?;
        append(&self.path, &self.ms_to_idx, MS_TO_IDX, self.ms_written, &ms)?;
        self.events_written += n;
        self.ms_written += ms.len();
        self.write_triggers(t_offset, triggers)
    }

    fn write_triggers(
        &mut self,
        t_offset: i64,
        triggers: &[TriggerEvent],
    ) -> Result<(), FormatError> {
        let mut t = Vec::with_capacity(triggers.len());
        for (i, trigger) in triggers.iter().enumerate() {
            let index = self.triggers_written + i;
            if trigger.t < self.last_trigger_t {
                return Err(FormatError::unusable(
                    &self.path,
                    format!(
                        "trigger {index}: t = {} µs is before the previous trigger's {} µs (input must be time-sorted)",
                        trigger.t, self.last_trigger_t
                    ),
                ));
            }
            self.last_trigger_t = trigger.t;
            t.push(self.relative(t_offset, trigger.t, || format!("trigger {index}"))?);
        }
        let channel: Vec<u8> = triggers.iter().map(|t| t.channel).collect();
        let rising: Vec<u8> = triggers.iter().map(|t| u8::from(t.rising)).collect();
        let len = self.triggers_written;
        append(&self.path, &self.trigger_t, "triggers/t", len, &t)?;
        append(
            &self.path,
            &self.trigger_channel,
            "triggers/channel",
            len,
            &channel,
        )?;
        append(
            &self.path,
            &self.trigger_rising,
            "triggers/rising",
            len,
            &rising,
        )?;
        self.triggers_written += triggers.len();
        Ok(())
    }

    /// Writes `t_offset`, flushes HDF5's buffers and syncs the file to disk.
    pub fn finish(self) -> Result<(), FormatError> {
        let path = self.path.clone();
        self.file
            .new_dataset::<i64>()
            .create(T_OFFSET)
            .and_then(|ds| ds.write_scalar(&self.t_offset.unwrap_or(0)))
            .map_err(h5_error(&path, "writing t_offset"))?;
        self.file.flush().map_err(h5_error(&path, "flushing"))?;
        drop(self);
        std::fs::File::open(&path)
            .and_then(|f| f.sync_all())
            .map_err(|e| FormatError::io(&path, e))
    }
}
