use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use super::{
    raw_time, time_base_for, DatClock, DatKind, MAX_COORDINATE, MAX_TIME_STEP_US,
    MAX_TRIGGER_CHANNEL, RECORD_SIZE, TIME_BASE_KEY,
};
use crate::events::{EventSlice, Geometry, TriggerEvent};
use crate::formats::date::utc_now_string;
use crate::formats::record_file::{check_columns, create_buffered, finish_file};
use crate::formats::FormatError;

/// Records encoded before each write (64 KiB of records).
const BATCH_RECORDS: usize = 1 << 13;

/// Streaming writer of one `.dat` file (version 2): CD events (type 12) or external triggers
/// (type 14), as chosen at [`DatWriter::create`].
///
/// The header is written with the first record (or by [`DatWriter::finish`] for an empty file)
/// because the first time decides the header's time base (see the module docs).
///
/// Every record is checked before it is written: the time must be non-negative and a reader must
/// unroll it back to exactly the same value (sorted input always satisfies this unless two
/// consecutive records are more than 2³¹ µs apart; small steps back stay within one wrap period),
/// coordinates must fit the geometry (or 14 bits without one), trigger channels 6 bits. A call that
/// meets a bad record writes the records before it and returns a [`FormatError::Invalid`] whose
/// `offset` is the index of the bad record in the file (the reason says so too); the writer stays
/// usable and the file stays valid.
#[derive(Debug)]
pub struct DatWriter {
    path: PathBuf,
    out: BufWriter<File>,
    kind: DatKind,
    geometry: Option<Geometry>,
    /// The clock a reader will run; `None` until the header is written.
    clock: Option<DatClock>,
    /// Records written (accepted) so far.
    records: u64,
    /// Encoded records of the current call.
    scratch: Vec<u8>,
}

impl DatWriter {
    /// Creates (or truncates) `path`. `geometry` goes into `% Width` / `% Height` and bounds the
    /// coordinates of CD events.
    pub fn create(
        path: &Path,
        kind: DatKind,
        geometry: Option<Geometry>,
    ) -> Result<Self, FormatError> {
        if let Some(g) = geometry {
            check_geometry(path, g)?;
        }
        Ok(Self {
            path: path.to_path_buf(),
            out: create_buffered(path)?,
            kind,
            geometry,
            clock: None,
            records: 0,
            scratch: Vec::new(),
        })
    }

    pub fn kind(&self) -> DatKind {
        self.kind
    }

    /// Records accepted so far.
    pub fn records_written(&self) -> u64 {
        self.records
    }

    /// Appends CD events (this writer must be [`DatKind::Cd`]).
    pub fn write_events(&mut self, events: EventSlice<'_>) -> Result<(), FormatError> {
        self.expect_kind(DatKind::Cd)?;
        check_columns(&self.path, events)?;
        self.write_batched(events.len(), |w, i| {
            w.encode_cd(events.t[i], events.x[i], events.y[i], events.on[i])
        })
    }

    /// Appends trigger edges (this writer must be [`DatKind::Trigger`]).
    pub fn write_triggers(&mut self, triggers: &[TriggerEvent]) -> Result<(), FormatError> {
        self.expect_kind(DatKind::Trigger)?;
        self.write_batched(triggers.len(), |w, i| w.encode_trigger(&triggers[i]))
    }

    /// Encodes records `0..count` with `encode` and writes them a batch at a time, so the scratch
    /// buffer stays small and cache-resident whatever the size of the call. The records before a
    /// bad one are written, then its error is returned.
    fn write_batched(
        &mut self,
        count: usize,
        mut encode: impl FnMut(&mut Self, usize) -> Result<(), FormatError>,
    ) -> Result<(), FormatError> {
        let mut begin = 0;
        while begin < count {
            let end = count.min(begin + BATCH_RECORDS);
            self.scratch.clear();
            let encoded = (begin..end).try_for_each(|i| encode(self, i));
            self.flush_scratch()?;
            encoded?;
            begin = end;
        }
        Ok(())
    }

    /// Writes the header if no record did, flushes and syncs the file to disk.
    pub fn finish(mut self) -> Result<(), FormatError> {
        if self.clock.is_none() {
            self.write_header(0)?;
        }
        finish_file(&self.path, self.out)
    }

    fn expect_kind(&self, wanted: DatKind) -> Result<(), FormatError> {
        if self.kind == wanted {
            return Ok(());
        }
        Err(FormatError::unusable(
            &self.path,
            format!(
                "this .dat file holds {:?} records; {wanted:?} records need a file of their own",
                self.kind
            ),
        ))
    }

    /// x = bits 13..0, y = bits 27..14, polarity = bits 31..28.
    fn encode_cd(&mut self, t: i64, x: u16, y: u16, on: bool) -> Result<(), FormatError> {
        self.check_coordinates(x, y)?;
        let ts = self.encode_time(t)?;
        let word = x as u32 | (y as u32) << 14 | (on as u32) << 28;
        self.push_record(ts, word);
        Ok(())
    }

    /// polarity = bits 3..0, id = bits 31..26.
    fn encode_trigger(&mut self, trigger: &TriggerEvent) -> Result<(), FormatError> {
        if trigger.channel > MAX_TRIGGER_CHANNEL {
            return Err(self.bad_record(
                "trigger channel",
                trigger.channel,
                format!("does not fit the 6-bit id field (max {MAX_TRIGGER_CHANNEL})"),
            ));
        }
        let ts = self.encode_time(trigger.t)?;
        let word = trigger.rising as u32 | (trigger.channel as u32) << 26;
        self.push_record(ts, word);
        Ok(())
    }

    fn push_record(&mut self, ts: u32, word: u32) {
        self.scratch.extend_from_slice(&ts.to_le_bytes());
        self.scratch.extend_from_slice(&word.to_le_bytes());
        self.records += 1;
    }

    /// Coordinates must lie in the geometry (the reader refuses others) or, without one, fit
    /// the 14-bit fields.
    #[inline]
    fn check_coordinates(&self, x: u16, y: u16) -> Result<(), FormatError> {
        let limit = MAX_COORDINATE + 1;
        let (width, height) = self
            .geometry
            .map_or((limit, limit), |g| (g.width, g.height));
        if x < width && y < height {
            return Ok(());
        }
        let bound = match self.geometry {
            Some(g) => format!("outside the {g} geometry of the file"),
            None => format!("does not fit 14 bits (max {MAX_COORDINATE})"),
        };
        Err(if x >= width {
            self.bad_record("x", x, bound)
        } else {
            self.bad_record("y", y, bound)
        })
    }

    /// The raw u32 time of the next record, after checking that a reader unrolls it back to `t`.
    /// Writes the header first if this is the first record.
    fn encode_time(&mut self, t: i64) -> Result<u32, FormatError> {
        if t < 0 {
            return Err(self.bad_record("t", t, "negative times cannot be written".into()));
        }
        let clock = match self.clock {
            Some(clock) => clock,
            None => {
                let base = time_base_for(t);
                self.write_header(base)?;
                *self.clock.insert(DatClock::new(base))
            }
        };
        if let Some(previous) = clock.previous() {
            if t - previous > MAX_TIME_STEP_US {
                return Err(self.bad_record(
                    "t",
                    t,
                    format!(
                        "{} µs after the previous record ({previous} µs): a step over 2^31 µs \
                         cannot be told from a step back across a wrap of the u32 clock",
                        t - previous
                    ),
                ));
            }
        }
        let raw = raw_time(t);
        let mut reader_clock = clock;
        let (decoded, _) = reader_clock.unroll(raw);
        if decoded != t {
            return Err(self.bad_record(
                "t",
                t,
                format!(
                    "a reader would decode {decoded} µs after the previous record ({} µs): steps \
                     back must stay within one 2^32 µs period and below 2^31 µs",
                    clock.previous().unwrap_or_default()
                ),
            ));
        }
        self.clock = Some(reader_clock);
        Ok(raw)
    }

    /// An error about the next record; `offset` is its record index (said in the reason).
    fn bad_record(&self, field: &str, value: impl ToString, reason: String) -> FormatError {
        let index = self.records;
        let reason = format!("record {index} (offset = record index): {reason}");
        FormatError::invalid(&self.path, index, field, value, reason)
    }

    fn flush_scratch(&mut self) -> Result<(), FormatError> {
        self.out
            .write_all(&self.scratch)
            .map_err(|e| FormatError::io(&self.path, e))
    }

    fn write_header(&mut self, time_base: i64) -> Result<(), FormatError> {
        let mut bytes =
            header_text(self.kind, self.geometry, time_base, &utc_now_string()).into_bytes();
        bytes.extend_from_slice(&[self.kind.event_type(), RECORD_SIZE as u8]);
        self.out
            .write_all(&bytes)
            .map_err(|e| FormatError::io(&self.path, e))
    }
}

fn check_geometry(path: &Path, g: Geometry) -> Result<(), FormatError> {
    let max = MAX_COORDINATE + 1;
    if g.width == 0 || g.height == 0 || g.width > max || g.height > max {
        return Err(FormatError::unusable(
            path,
            format!("geometry {g} cannot be written to .dat (1 to {max} pixels per axis)"),
        ));
    }
    Ok(())
}

/// The header text: date, version, geometry, time base (when not 0) and the record description.
fn header_text(kind: DatKind, geometry: Option<Geometry>, time_base: i64, date: &str) -> String {
    let mut text = format!("% Date {date}\n% Version 2\n");
    if let Some(g) = geometry {
        // Writing into a String cannot fail.
        let _ = write!(text, "% Width {}\n% Height {}\n", g.width, g.height);
    }
    if time_base != 0 {
        let _ = writeln!(text, "% {TIME_BASE_KEY} {time_base}");
    }
    let _ = writeln!(
        text,
        "% Data file containing {} events.",
        kind.record_name()
    );
    text
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::events::EventBuffer;
    use crate::formats::dat::{DatReader, TIME_PERIOD_US};

    fn writer(
        kind: DatKind,
        geometry: Option<Geometry>,
    ) -> (tempfile::TempDir, PathBuf, DatWriter) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.dat");
        let w = DatWriter::create(&path, kind, geometry).unwrap();
        (dir, path, w)
    }

    fn events(records: &[(i64, u16, u16)]) -> EventBuffer {
        let mut b = EventBuffer::new();
        for &(t, x, y) in records {
            b.push(x, y, t, true);
        }
        b
    }

    fn expect_invalid(
        result: Result<(), FormatError>,
        path: &Path,
        want_field: &str,
        want_index: u64,
    ) {
        let error = result.unwrap_err();
        let message = error.to_string();
        assert!(message.contains(&path.display().to_string()), "{message}");
        assert!(message.contains("record index"), "{message}");
        match error {
            FormatError::Invalid { field, offset, .. } => {
                assert_eq!(field, want_field, "{message}");
                assert_eq!(offset, want_index, "{message}");
            }
            other => panic!("expected Invalid, got {other:?}"),
        }
    }

    #[test]
    fn header_lines() {
        let text = header_text(
            DatKind::Cd,
            Some(Geometry::new(640, 480)),
            0,
            "1970-01-01 00:00:00",
        );
        assert_eq!(
            text,
            "% Date 1970-01-01 00:00:00\n% Version 2\n% Width 640\n% Height 480\n% Data file containing CD events.\n"
        );
        let text = header_text(DatKind::Trigger, None, 1 << 40, "1970-01-01 00:00:00");
        assert!(text.ends_with("% evshutter_time_base_us 1099511627776\n% Data file containing EventExtTrigger events.\n"));
    }

    #[test]
    fn writes_header_type_and_size() {
        let (_dir, path, mut w) = writer(DatKind::Cd, Some(Geometry::new(1280, 720)));
        w.write_events(events(&[(5, 1, 2)]).as_slice()).unwrap();
        w.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let text_end = bytes.len() - 2 - 8;
        assert!(bytes[..text_end].ends_with(b"% Data file containing CD events.\n"));
        assert_eq!(&bytes[text_end..text_end + 2], &[12, 8]);
        assert_eq!(&bytes[text_end + 2..text_end + 6], &5u32.to_le_bytes());
        let r = DatReader::open(&path).unwrap();
        assert_eq!(r.geometry(), Some(Geometry::new(1280, 720)));
        let date = &r.header()[0];
        assert_eq!(date.0, "Date");
        assert_eq!(date.1.len(), "2020-01-01 00:00:00".len());
    }

    #[test]
    fn empty_files_are_valid() {
        for kind in [DatKind::Cd, DatKind::Trigger] {
            let (_dir, path, w) = writer(kind, None);
            w.finish().unwrap();
            let mut r = DatReader::open(&path).unwrap();
            assert_eq!(r.kind(), kind);
            let (mut e, mut t) = (EventBuffer::new(), Vec::new());
            assert_eq!(r.read_chunk(10, &mut e, &mut t).unwrap(), 0);
        }
    }

    #[test]
    fn refuses_negative_time() {
        let (_dir, path, mut w) = writer(DatKind::Cd, None);
        expect_invalid(
            w.write_events(events(&[(-1, 0, 0)]).as_slice()),
            &path,
            "t",
            0,
        );
    }

    #[test]
    fn refuses_jumps_a_reader_cannot_unroll() {
        let (_dir, path, mut w) = writer(DatKind::Cd, None);
        let jump = events(&[(10, 0, 0), (20, 0, 0), (20 + MAX_TIME_STEP_US + 1, 0, 0)]);
        expect_invalid(w.write_events(jump.as_slice()), &path, "t", 2);
        assert_eq!(w.records_written(), 2);
        // A step back across a wrap boundary would be read as a forward step.
        let mut w = DatWriter::create(&path, DatKind::Cd, None).unwrap();
        let back = events(&[(TIME_PERIOD_US + 5, 0, 0), (TIME_PERIOD_US - 5, 0, 0)]);
        expect_invalid(w.write_events(back.as_slice()), &path, "t", 1);
        // Exactly 2^31 forward across a wrap would be read as a step back.
        let mut w = DatWriter::create(&path, DatKind::Cd, None).unwrap();
        let edge = events(&[
            (TIME_PERIOD_US - 10, 0, 0),
            (TIME_PERIOD_US - 10 + MAX_TIME_STEP_US, 0, 0),
        ]);
        expect_invalid(w.write_events(edge.as_slice()), &path, "t", 1);
    }

    #[test]
    fn records_before_an_error_stay_readable() {
        let (_dir, path, mut w) = writer(DatKind::Cd, None);
        let batch = events(&[(1, 1, 1), (2, 2, 2), (3, 1 << 14, 0)]);
        assert!(w.write_events(batch.as_slice()).is_err());
        w.write_events(events(&[(4, 4, 4)]).as_slice()).unwrap();
        w.finish().unwrap();
        let mut r = DatReader::open(&path).unwrap();
        let (mut e, mut t) = (EventBuffer::new(), Vec::new());
        while r.read_chunk(1000, &mut e, &mut t).unwrap() > 0 {}
        assert_eq!(e.t, vec![1, 2, 4]);
    }

    #[test]
    fn refuses_coordinates_that_do_not_fit() {
        let (_dir, path, mut w) = writer(DatKind::Cd, None);
        expect_invalid(
            w.write_events(events(&[(1, 1 << 14, 0)]).as_slice()),
            &path,
            "x",
            0,
        );
        expect_invalid(
            w.write_events(events(&[(1, 0, 1 << 14)]).as_slice()),
            &path,
            "y",
            0,
        );
        let (_dir, path, mut w) = writer(DatKind::Cd, Some(Geometry::new(640, 480)));
        expect_invalid(
            w.write_events(events(&[(1, 639, 479), (2, 640, 0)]).as_slice()),
            &path,
            "x",
            1,
        );
        expect_invalid(
            w.write_events(events(&[(2, 0, 480)]).as_slice()),
            &path,
            "y",
            1,
        );
    }

    #[test]
    fn refuses_wide_trigger_channels_and_wrong_kinds() {
        let (_dir, path, mut w) = writer(DatKind::Trigger, None);
        let trigger = TriggerEvent {
            t: 1,
            channel: 64,
            rising: true,
        };
        expect_invalid(w.write_triggers(&[trigger]), &path, "trigger channel", 0);
        let error = w.write_events(events(&[(1, 0, 0)]).as_slice()).unwrap_err();
        assert!(matches!(error, FormatError::Unusable { .. }), "{error}");
        let (_dir, _path, mut w) = writer(DatKind::Cd, None);
        assert!(w.write_triggers(&[]).is_err());
    }

    #[test]
    fn refuses_ragged_columns_and_bad_geometry() {
        let (_dir, path, mut w) = writer(DatKind::Cd, None);
        let t = [1i64, 2];
        let ragged = EventSlice {
            x: &[1],
            y: &[1, 2],
            t: &t,
            on: &[true, false],
        };
        let error = w.write_events(ragged).unwrap_err();
        assert!(error.to_string().contains("differ in length"), "{error}");
        let error = DatWriter::create(&path, DatKind::Cd, Some(Geometry::new(0, 10))).unwrap_err();
        assert!(error.to_string().contains("geometry"), "{error}");
    }
}
