use std::fs::File;
use std::io::{self, BufRead, BufReader, Read};
use std::path::{Path, PathBuf};

use super::{
    DatClock, DatKind, TimeStep, MAX_COORDINATE, RECORD_SIZE, TIME_BASE_KEY, TIME_PERIOD_US,
};
use crate::events::{EventBuffer, Geometry, TriggerEvent};
use crate::formats::read_state::ReadState;
use crate::formats::{DecodeStats, FormatError};

/// Capacity of the file buffer: large reads keep the syscall count low on big recordings.
const READ_BUFFER_BYTES: usize = 1 << 16;
/// Records decoded per internal read, so a huge `max_records` does not mean a huge scratch buffer.
const BATCH_RECORDS: usize = 1 << 13;
/// A header line longer than this means the file is not a `.dat` file (or is corrupt); the limit
/// keeps random input from being read into memory as one endless "line".
const MAX_HEADER_LINE_BYTES: u64 = 1 << 16;
/// Same protection for the header as a whole.
const MAX_HEADER_BYTES: u64 = 1 << 20;

/// Streaming reader of one `.dat` file (CD events or external triggers).
///
/// [`DatReader::open`] parses the header; [`DatReader::read_chunk`] then decodes records in
/// chunks through a buffered reader, so files of any size stream in constant memory.
///
/// Bad input is an error, never skipped: an unknown event type or size, a coordinate outside the
/// header's geometry, a trigger polarity other than 0/1, a truncated last record. Every record
/// before the bad one is still delivered (the call that meets the problem returns the good records
/// and the next call returns the error), so a caller loses nothing that was readable. After an
/// error the reader stops.
///
/// Times are unrolled across u32 wraps (see the module docs); small backward steps are kept
/// as they are and counted in [`DatReader::time_regressions`].
#[derive(Debug)]
pub struct DatReader {
    input: BufReader<File>,
    header: DatHeader,
    decoder: RecordDecoder,
    /// Raw record bytes of the current batch (kept to reuse the allocation).
    scratch: Vec<u8>,
    state: ReadState,
}

/// What the header told.
#[derive(Debug)]
struct DatHeader {
    lines: Vec<(String, String)>,
    geometry: Option<Geometry>,
    time_base: i64,
    event_type: u8,
    kind: DatKind,
    /// Byte offset of the first record.
    data_offset: u64,
}

impl DatReader {
    /// Opens `path` and reads its header, event type and event size.
    pub fn open(path: &Path) -> Result<Self, FormatError> {
        let file = File::open(path).map_err(|e| FormatError::io(path, e))?;
        let mut input = BufReader::with_capacity(READ_BUFFER_BYTES, file);
        let header = read_header(path, &mut input)?;
        let decoder = RecordDecoder {
            path: path.to_path_buf(),
            kind: header.kind,
            geometry: header.geometry,
            clock: DatClock::new(header.time_base),
            stats: DecodeStats::default(),
            offset: header.data_offset,
        };
        Ok(Self {
            input,
            header,
            decoder,
            scratch: Vec::new(),
            state: ReadState::Reading,
        })
    }

    pub fn kind(&self) -> DatKind {
        self.header.kind
    }

    /// The event type byte as written (0 or 12 for CD, 14 for triggers).
    pub fn event_type(&self) -> u8 {
        self.header.event_type
    }

    /// Sensor size from `% Width` and `% Height`; `None` unless the header has both.
    pub fn geometry(&self) -> Option<Geometry> {
        self.header.geometry
    }

    /// The header lines as (first word, rest of the line), e.g. `("Width", "640")`, in file order
    /// (without `% end`).
    pub fn header(&self) -> &[(String, String)] {
        &self.header.lines
    }

    pub fn path(&self) -> &Path {
        &self.decoder.path
    }

    /// Bytes consumed so far, header included (for progress reports).
    pub fn bytes_read(&self) -> u64 {
        self.decoder.offset
    }

    /// Records whose time is before the previous record's (by at most 2³¹ µs; their time is kept).
    pub fn time_regressions(&self) -> u64 {
        self.decoder.stats.time_regressions
    }

    /// Counters of what was read so far: `words` (records), `cd_events`, `trigger_events`,
    /// `time_wraps`, `time_regressions`, `max_time_regression_us`, `trailing_bytes`.
    pub fn stats(&self) -> &DecodeStats {
        &self.decoder.stats
    }

    /// Appends up to `max_records` decoded records: CD records to `events`, trigger records to
    /// `triggers`. Returns how many it appended; 0 means the end of the file.
    pub fn read_chunk(
        &mut self,
        max_records: usize,
        events: &mut EventBuffer,
        triggers: &mut Vec<TriggerEvent>,
    ) -> Result<usize, FormatError> {
        if !self
            .state
            .begin(&self.decoder.path, "byte", self.decoder.offset)?
        {
            return Ok(0);
        }
        let mut total = 0;
        while total < max_records {
            let want = (max_records - total).min(BATCH_RECORDS);
            let len = want * RECORD_SIZE;
            if self.scratch.len() < len {
                self.scratch.resize(len, 0);
            }
            let filled = match fill(&mut self.input, &mut self.scratch[..len]) {
                Ok(filled) => filled,
                Err(e) => {
                    return self
                        .state
                        .stop(total, FormatError::io(&self.decoder.path, e))
                }
            };
            let whole = filled - filled % RECORD_SIZE;
            let decoded = self
                .decoder
                .decode(&self.scratch[..whole], events, triggers);
            total += decoded.records;
            if let Some(error) = decoded.error {
                return self.state.stop(total, error);
            }
            if filled < len {
                return self.finish_file(total, filled - whole);
            }
        }
        self.state = ReadState::Reading;
        Ok(total)
    }

    /// Handles the end of the file: clean, or `trailing` bytes of a truncated record.
    fn finish_file(&mut self, total: usize, trailing: usize) -> Result<usize, FormatError> {
        if trailing == 0 {
            self.state = ReadState::AtEnd;
            return Ok(total);
        }
        self.decoder.stats.trailing_bytes = trailing as u64;
        let error = FormatError::invalid(
            &self.decoder.path,
            self.decoder.offset,
            "record",
            format!("{trailing} trailing bytes"),
            format!(
                "truncated file: record {} has {trailing} of its {RECORD_SIZE} bytes",
                self.decoder.stats.words
            ),
        );
        self.state.stop(total, error)
    }
}

/// Reads until `buf` is full or the file ends; returns how many bytes it holds.
fn fill(input: &mut impl Read, buf: &mut [u8]) -> io::Result<usize> {
    let mut filled = 0;
    while filled < buf.len() {
        match input.read(&mut buf[filled..]) {
            Ok(0) => break,
            Ok(n) => filled += n,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(filled)
}

/// Decodes whole records; holds everything an error message needs.
#[derive(Debug)]
struct RecordDecoder {
    path: PathBuf,
    kind: DatKind,
    geometry: Option<Geometry>,
    clock: DatClock,
    stats: DecodeStats,
    /// Byte offset of the next record.
    offset: u64,
}

/// How many records a batch appended, and the error that stopped it, if one did.
struct Decoded {
    records: usize,
    error: Option<FormatError>,
}

impl RecordDecoder {
    fn decode(
        &mut self,
        bytes: &[u8],
        events: &mut EventBuffer,
        triggers: &mut Vec<TriggerEvent>,
    ) -> Decoded {
        let count = bytes.len() / RECORD_SIZE;
        match self.kind {
            DatKind::Cd => events.reserve(count),
            DatKind::Trigger => triggers.reserve(count),
        }
        for (records, record) in bytes.chunks_exact(RECORD_SIZE).enumerate() {
            let ts = u32::from_le_bytes([record[0], record[1], record[2], record[3]]);
            let word = u32::from_le_bytes([record[4], record[5], record[6], record[7]]);
            let result = match self.kind {
                DatKind::Cd => self.decode_cd(ts, word, events),
                DatKind::Trigger => self.decode_trigger(ts, word, triggers),
            };
            if let Err(error) = result {
                return Decoded {
                    records,
                    error: Some(error),
                };
            }
            self.stats.words += 1;
            self.offset += RECORD_SIZE as u64;
        }
        Decoded {
            records: count,
            error: None,
        }
    }

    /// CD record word: x = bits 13..0, y = bits 27..14, polarity = bits 31..28 (non-zero = ON).
    #[inline]
    fn decode_cd(
        &mut self,
        ts: u32,
        word: u32,
        events: &mut EventBuffer,
    ) -> Result<(), FormatError> {
        let x = (word & MAX_COORDINATE as u32) as u16;
        let y = ((word >> 14) & MAX_COORDINATE as u32) as u16;
        if let Some(geometry) = self.geometry {
            if !geometry.contains(x, y) {
                let (field, value) = if x >= geometry.width {
                    ("x", x)
                } else {
                    ("y", y)
                };
                return Err(self.bad_record(
                    field,
                    value,
                    format!("outside the {geometry} geometry of the header"),
                ));
            }
        }
        let t = self.unroll(ts);
        events.push(x, y, t, word >> 28 != 0);
        self.stats.cd_events += 1;
        Ok(())
    }

    /// Trigger record word: polarity = bits 3..0 (1 rising, 0 falling), id = bits 31..26.
    #[inline]
    fn decode_trigger(
        &mut self,
        ts: u32,
        word: u32,
        triggers: &mut Vec<TriggerEvent>,
    ) -> Result<(), FormatError> {
        let polarity = word & 0xF;
        if polarity > 1 {
            return Err(self.bad_record(
                "trigger polarity",
                polarity,
                "expected 1 (rising) or 0 (falling)".into(),
            ));
        }
        let t = self.unroll(ts);
        triggers.push(TriggerEvent {
            t,
            channel: (word >> 26) as u8,
            rising: polarity == 1,
        });
        self.stats.trigger_events += 1;
        Ok(())
    }

    #[inline]
    fn unroll(&mut self, ts: u32) -> i64 {
        let (t, step) = self.clock.unroll(ts);
        match step {
            TimeStep::Forward => {}
            TimeStep::Wrapped => self.stats.time_wraps += 1,
            TimeStep::Regressed(back) => {
                self.stats.time_regressions += 1;
                self.stats.max_time_regression_us = self.stats.max_time_regression_us.max(back);
            }
        }
        t
    }

    fn bad_record(&self, field: &str, value: impl ToString, reason: String) -> FormatError {
        let reason = format!("record {}: {reason}", self.stats.words);
        FormatError::invalid(&self.path, self.offset, field, value, reason)
    }
}

/// Reads the `% ` header lines, then the event type and size bytes.
///
/// The line that does not start with `"% "` is not a line at all: its first two bytes are the
/// event type and size, so they are read two bytes at a time without any look-ahead.
fn read_header(path: &Path, input: &mut BufReader<File>) -> Result<DatHeader, FormatError> {
    let mut fields = HeaderFields::default();
    let mut offset = 0u64;
    loop {
        let mut prefix = [0u8; 2];
        let n = fill(input, &mut prefix).map_err(|e| FormatError::io(path, e))?;
        if n < 2 {
            return Err(missing_type_error(path, offset, n, fields.lines.is_empty()));
        }
        if prefix != *b"% " || fields.ended {
            return fields.finish(path, offset, prefix);
        }
        let line = read_header_line(path, input, offset)?;
        fields.apply(path, offset, &line)?;
        offset += 2 + line.len() as u64;
        if offset > MAX_HEADER_BYTES {
            return Err(FormatError::invalid(
                path,
                offset,
                "header",
                format!("{offset} bytes"),
                format!("header longer than {MAX_HEADER_BYTES} bytes: not a .dat file?"),
            ));
        }
    }
}

/// The error for a file that ends before its event type and size bytes.
fn missing_type_error(path: &Path, offset: u64, have: usize, no_header: bool) -> FormatError {
    if offset == 0 && have == 0 {
        return FormatError::unusable(path, "empty file: no .dat header, event type or event size");
    }
    let (field, at) = if have == 0 {
        ("event type", offset)
    } else {
        ("event size", offset + 1)
    };
    let what = if no_header { "no header and " } else { "" };
    FormatError::invalid(
        path,
        at,
        field,
        "missing",
        format!("{what}the file ends before the {field} byte"),
    )
}

/// Reads the rest of a header line after its `"% "`, including the newline if there is one.
fn read_header_line(
    path: &Path,
    input: &mut BufReader<File>,
    offset: u64,
) -> Result<Vec<u8>, FormatError> {
    let mut line = Vec::new();
    input
        .by_ref()
        .take(MAX_HEADER_LINE_BYTES)
        .read_until(b'\n', &mut line)
        .map_err(|e| FormatError::io(path, e))?;
    if line.len() as u64 >= MAX_HEADER_LINE_BYTES && line.last() != Some(&b'\n') {
        return Err(FormatError::invalid(
            path,
            offset,
            "header line",
            format!("more than {MAX_HEADER_LINE_BYTES} bytes"),
            "header line too long: not a .dat file?",
        ));
    }
    Ok(line)
}

/// Header facts gathered line by line.
#[derive(Debug, Default)]
struct HeaderFields {
    lines: Vec<(String, String)>,
    width: Option<u16>,
    height: Option<u16>,
    time_base: i64,
    /// A `% end` line was seen: the next two bytes are the event type and size.
    ended: bool,
}

impl HeaderFields {
    /// Records one header line (the bytes after `"% "`) that starts at byte `offset`.
    fn apply(&mut self, path: &Path, offset: u64, raw: &[u8]) -> Result<(), FormatError> {
        let text = String::from_utf8_lossy(raw);
        let text = text.trim_end_matches(['\n', '\r']);
        let (key, value) = text.split_once(char::is_whitespace).unwrap_or((text, ""));
        let (key, value) = (key.trim(), value.trim());
        if key == "end" && value.is_empty() {
            self.ended = true;
            return Ok(());
        }
        if key.eq_ignore_ascii_case("Width") {
            self.width = Some(parse_size(path, offset, "Width", value)?);
        } else if key.eq_ignore_ascii_case("Height") {
            self.height = Some(parse_size(path, offset, "Height", value)?);
        } else if key.eq_ignore_ascii_case("Version") {
            check_version(path, offset, value)?;
        } else if key == TIME_BASE_KEY {
            self.time_base = parse_time_base(path, offset, value)?;
        }
        self.lines.push((key.to_string(), value.to_string()));
        Ok(())
    }

    /// Checks the event type and size bytes found at `offset` and completes the header.
    fn finish(
        self,
        path: &Path,
        offset: u64,
        [event_type, size]: [u8; 2],
    ) -> Result<DatHeader, FormatError> {
        let kind = DatKind::from_event_type(event_type).ok_or_else(|| {
            FormatError::invalid(
                path,
                offset,
                "event type",
                event_type,
                "unsupported .dat event type (known: 0 Event2D, 12 EventCD, 14 EventExtTrigger)",
            )
        })?;
        if size as usize != RECORD_SIZE {
            return Err(FormatError::invalid(
                path,
                offset + 1,
                "event size",
                size,
                format!("event type {event_type} records are {RECORD_SIZE} bytes"),
            ));
        }
        let geometry = match (self.width, self.height) {
            (Some(w), Some(h)) => Some(Geometry::new(w, h)),
            _ => None,
        };
        Ok(DatHeader {
            lines: self.lines,
            geometry,
            time_base: self.time_base,
            event_type,
            kind,
            data_offset: offset + 2,
        })
    }
}

/// A `% Width` / `% Height` value: 1 ..= 16384 (x and y are 14-bit fields).
fn parse_size(path: &Path, offset: u64, field: &str, value: &str) -> Result<u16, FormatError> {
    let max = MAX_COORDINATE as u32 + 1;
    match value.parse::<u32>() {
        Ok(n) if (1..=max).contains(&n) => Ok(n as u16),
        _ => Err(FormatError::invalid(
            path,
            offset,
            field,
            value,
            format!("expected a whole number of pixels from 1 to {max}"),
        )),
    }
}

/// Version 1 files pack x, y and p into 9, 8 and 1 bits; decoding them with the version 2 layout
/// would give wrong pixels silently, so they are refused.
fn check_version(path: &Path, offset: u64, value: &str) -> Result<(), FormatError> {
    match value.parse::<u32>() {
        Ok(v) if v < 2 => Err(FormatError::invalid(
            path,
            offset,
            "Version",
            value,
            "only version 2 .dat files are supported (version 1 uses a 9-bit x / 8-bit y layout)",
        )),
        _ => Ok(()),
    }
}

/// This crate's time base: a non-negative multiple of 2³² µs.
fn parse_time_base(path: &Path, offset: u64, value: &str) -> Result<i64, FormatError> {
    match value.parse::<i64>() {
        Ok(base) if base >= 0 && base % TIME_PERIOD_US == 0 => Ok(base),
        _ => Err(FormatError::invalid(
            path,
            offset,
            TIME_BASE_KEY,
            value,
            "expected a non-negative multiple of 2^32 µs",
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formats::dat::event_type;
    use crate::formats::error::assert_invalid;
    use proptest::prelude::*;

    const HEADER: &[u8] = b"% Date 2020-01-01 00:00:00\n% Version 2\n% Height 480\n% Width 640\n% Data file containing CD events.\n";

    fn cd_record(ts: u32, x: u32, y: u32, p: u32) -> [u8; 8] {
        let mut r = [0u8; 8];
        r[..4].copy_from_slice(&ts.to_le_bytes());
        r[4..].copy_from_slice(&(x | y << 14 | p << 28).to_le_bytes());
        r
    }

    fn file_with(bytes: &[u8]) -> (tempfile::TempDir, PathBuf) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("input_td.dat");
        std::fs::write(&path, bytes).unwrap();
        (dir, path)
    }

    fn cd_file(header: &[u8], records: &[[u8; 8]], tail: &[u8]) -> Vec<u8> {
        let mut bytes = header.to_vec();
        bytes.extend_from_slice(&[event_type::EVENT_CD, 8]);
        records.iter().for_each(|r| bytes.extend_from_slice(r));
        bytes.extend_from_slice(tail);
        bytes
    }

    /// Reads everything; returns the events and the error that stopped the reading, if any.
    fn read_all(
        path: &Path,
        chunk: usize,
    ) -> Result<(EventBuffer, Vec<TriggerEvent>, Option<FormatError>), FormatError> {
        let mut r = DatReader::open(path)?;
        let (mut events, mut triggers) = (EventBuffer::new(), Vec::new());
        loop {
            match r.read_chunk(chunk, &mut events, &mut triggers) {
                Ok(0) => return Ok((events, triggers, None)),
                Ok(_) => {}
                Err(e) => return Ok((events, triggers, Some(e))),
            }
        }
    }

    #[test]
    fn reads_header_and_records() {
        let records = [
            cd_record(5, 1, 2, 1),
            cd_record(9, 639, 479, 0),
            cd_record(9, 3, 4, 15),
        ];
        let (_dir, path) = file_with(&cd_file(HEADER, &records, b""));
        let r = DatReader::open(&path).unwrap();
        assert_eq!(r.geometry(), Some(Geometry::new(640, 480)));
        assert_eq!(r.header()[1], ("Version".to_string(), "2".to_string()));
        assert_eq!(r.header()[0].1, "2020-01-01 00:00:00");
        assert_eq!(r.event_type(), 12);
        let (events, triggers, error) = read_all(&path, 2).unwrap();
        assert!(error.is_none() && triggers.is_empty());
        assert_eq!(events.t, vec![5, 9, 9]);
        assert_eq!(events.x, vec![1, 639, 3]);
        assert_eq!(events.y, vec![2, 479, 4]);
        assert_eq!(events.on, vec![true, false, true]);
    }

    #[test]
    fn accepts_end_line_crlf_and_event2d() {
        let mut bytes = b"% Version 2\r\n% end\n".to_vec();
        bytes.extend_from_slice(&[event_type::EVENT_2D, 8]);
        bytes.extend_from_slice(&cd_record(1, 2, 3, 0));
        let (_dir, path) = file_with(&bytes);
        let r = DatReader::open(&path).unwrap();
        assert_eq!(r.kind(), DatKind::Cd);
        assert_eq!(r.geometry(), None);
        assert_eq!(r.header(), &[("Version".to_string(), "2".to_string())]);
        let (events, _, error) = read_all(&path, 10).unwrap();
        assert!(error.is_none());
        assert_eq!(events.len(), 1);
    }

    #[test]
    fn unrolls_wraps_and_counts_regressions() {
        let ts = [100, 50, 60, u32::MAX - 10, 5];
        let records: Vec<[u8; 8]> = ts.iter().map(|&t| cd_record(t, 0, 0, 1)).collect();
        let (_dir, path) = file_with(&cd_file(b"% Version 2\n", &records, b""));
        let mut r = DatReader::open(&path).unwrap();
        let (mut events, mut triggers) = (EventBuffer::new(), Vec::new());
        assert_eq!(r.read_chunk(100, &mut events, &mut triggers).unwrap(), 5);
        assert_eq!(r.read_chunk(100, &mut events, &mut triggers).unwrap(), 0);
        assert_eq!(
            events.t,
            vec![100, 50, 60, u32::MAX as i64 - 10, (1 << 32) + 5]
        );
        assert_eq!(r.time_regressions(), 1);
        assert_eq!(r.stats().time_wraps, 1);
        assert_eq!(r.stats().max_time_regression_us, 50);
    }

    #[test]
    fn empty_file_is_an_error() {
        let (_dir, path) = file_with(b"");
        let error = DatReader::open(&path).unwrap_err();
        let message = error.to_string();
        assert!(
            message.contains(&path.display().to_string()) && message.contains("empty"),
            "{message}"
        );
    }

    #[test]
    fn header_only_is_an_error() {
        let (_dir, path) = file_with(HEADER);
        let error = DatReader::open(&path).unwrap_err();
        assert_eq!(
            assert_invalid(&error, &path, "event type", "missing"),
            HEADER.len() as u64
        );
        let mut one_byte = HEADER.to_vec();
        one_byte.push(12);
        let (_dir, path) = file_with(&one_byte);
        let error = DatReader::open(&path).unwrap_err();
        assert_invalid(&error, &path, "event size", "missing");
    }

    #[test]
    fn wrong_type_or_size_byte_is_an_error() {
        let mut bytes = HEADER.to_vec();
        bytes.extend_from_slice(&[40, 8]);
        let (_dir, path) = file_with(&bytes);
        let error = DatReader::open(&path).unwrap_err();
        assert_eq!(
            assert_invalid(&error, &path, "event type", "40"),
            HEADER.len() as u64
        );
        let mut bytes = HEADER.to_vec();
        bytes.extend_from_slice(&[12, 16]);
        let (_dir, path) = file_with(&bytes);
        let error = DatReader::open(&path).unwrap_err();
        assert_eq!(
            assert_invalid(&error, &path, "event size", "16"),
            HEADER.len() as u64 + 1
        );
    }

    #[test]
    fn truncated_record_is_an_error_after_the_complete_ones() {
        let records = [cd_record(1, 1, 1, 1), cd_record(2, 2, 2, 0)];
        let (_dir, path) = file_with(&cd_file(HEADER, &records, &[1, 2, 3]));
        for chunk in [1, 7, 1000] {
            let (events, _, error) = read_all(&path, chunk).unwrap();
            assert_eq!(events.t, vec![1, 2], "chunk {chunk}");
            let error = error.expect("truncation must be reported");
            let offset = assert_invalid(&error, &path, "record", "3 trailing bytes");
            assert_eq!(offset, HEADER.len() as u64 + 2 + 16);
        }
    }

    #[test]
    fn coordinate_outside_geometry_is_an_error() {
        let records = [
            cd_record(1, 10, 10, 1),
            cd_record(2, 700, 10, 1),
            cd_record(3, 1, 1, 1),
        ];
        let (_dir, path) = file_with(&cd_file(HEADER, &records, b""));
        let (events, _, error) = read_all(&path, 1000).unwrap();
        assert_eq!(
            events.len(),
            1,
            "the good record before the bad one is delivered"
        );
        let offset = assert_invalid(&error.unwrap(), &path, "x", "700");
        assert_eq!(offset, HEADER.len() as u64 + 2 + 8);
        let records = [cd_record(1, 10, 480, 1)];
        let (_dir, path) = file_with(&cd_file(HEADER, &records, b""));
        let (_, _, error) = read_all(&path, 1).unwrap();
        assert_invalid(&error.unwrap(), &path, "y", "480");
    }

    #[test]
    fn reading_stops_after_an_error() {
        let (_dir, path) = file_with(&cd_file(HEADER, &[], &[1]));
        let mut r = DatReader::open(&path).unwrap();
        let (mut events, mut triggers) = (EventBuffer::new(), Vec::new());
        assert!(r.read_chunk(10, &mut events, &mut triggers).is_err());
        assert!(r.read_chunk(10, &mut events, &mut triggers).is_err());
        assert_eq!(r.stats().trailing_bytes, 1);
    }

    #[test]
    fn bad_header_values_are_errors() {
        let cases: [(&[u8], &str, &str); 4] = [
            (b"% Width abc\n% Height 480\n", "Width", "abc"),
            (b"% Width 640\n% Height 0\n", "Height", "0"),
            (b"% Version 1\n", "Version", "1"),
            (b"% evshutter_time_base_us 12\n", TIME_BASE_KEY, "12"),
        ];
        for (header, field, value) in cases {
            let (_dir, path) = file_with(&cd_file(header, &[], b""));
            let error = DatReader::open(&path).unwrap_err();
            assert_invalid(&error, &path, field, value);
        }
    }

    #[test]
    fn trigger_records_decode_and_bad_polarity_is_an_error() {
        let trigger = |ts: u32, p: u32, id: u32| {
            let mut r = [0u8; 8];
            r[..4].copy_from_slice(&ts.to_le_bytes());
            r[4..].copy_from_slice(&(p | 0x55 << 4 | id << 26).to_le_bytes());
            r
        };
        let mut bytes = b"% Data file containing EventExtTrigger events.\n".to_vec();
        bytes.extend_from_slice(&[event_type::EXT_TRIGGER, 8]);
        for r in [trigger(10, 1, 6), trigger(510, 0, 63), trigger(600, 3, 0)] {
            bytes.extend_from_slice(&r);
        }
        let (_dir, path) = file_with(&bytes);
        let (events, triggers, error) = read_all(&path, 1000).unwrap();
        assert!(events.is_empty());
        assert_eq!(
            triggers,
            vec![
                TriggerEvent {
                    t: 10,
                    channel: 6,
                    rising: true
                },
                TriggerEvent {
                    t: 510,
                    channel: 63,
                    rising: false
                },
            ]
        );
        assert_invalid(&error.unwrap(), &path, "trigger polarity", "3");
    }

    #[test]
    fn endless_header_line_is_an_error() {
        let mut bytes = b"% ".to_vec();
        bytes.resize(MAX_HEADER_LINE_BYTES as usize + 10, b'a');
        let (_dir, path) = file_with(&bytes);
        let error = DatReader::open(&path).unwrap_err();
        assert_invalid(
            &error,
            &path,
            "header line",
            &format!("more than {MAX_HEADER_LINE_BYTES} bytes"),
        );
    }

    #[test]
    fn random_garbage_is_an_error() {
        // A fixed pseudo-random byte string (xorshift) whose first byte is no event type.
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let bytes: Vec<u8> = (0..4099)
            .map(|_| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                (state >> 24) as u8
            })
            .collect();
        assert!(DatKind::from_event_type(bytes[0]).is_none());
        let (_dir, path) = file_with(&bytes);
        let error = DatReader::open(&path).unwrap_err();
        assert_invalid(&error, &path, "event type", &bytes[0].to_string());
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(crate::test_support::proptest_cases(128)))]

        /// Random bytes, bare or after a valid header, never panic; any problem is a FormatError
        /// that names the file.
        #[test]
        fn random_bytes_never_panic(
            with_header in any::<bool>(),
            body in prop::collection::vec(any::<u8>(), 0..200),
            chunk in 1usize..20,
        ) {
            let bytes = if with_header { cd_file(HEADER, &[], &body) } else { body };
            let (_dir, path) = file_with(&bytes);
            let error = match read_all(&path, chunk) {
                Ok((_, _, error)) => error,
                Err(error) => Some(error),
            };
            if let Some(error) = error {
                prop_assert!(error.to_string().contains(&path.display().to_string()));
            }
        }
    }
}
