use std::fs::File;
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};

use super::CsvKind;
use crate::events::{EventBuffer, TriggerEvent};
use crate::formats::read_state::ReadState;
use crate::formats::FormatError;

const READ_BUFFER_BYTES: usize = 1 << 16;
/// No valid line comes near this (the longest is about 45 bytes); the limit keeps a file without
/// line ends from being read into memory as one line.
const MAX_LINE_BYTES: u64 = 4096;
/// Longest value quoted in an error message.
const MAX_QUOTED_BYTES: usize = 60;
const UTF8_BOM: &[u8] = b"\xEF\xBB\xBF";

/// Streaming reader of one CSV file: the events file (`t,x,y,p`, [`CsvReader::open`]) or the
/// triggers file (`t,channel,rising`, [`CsvReader::open_triggers`]) of a recording.
///
/// The triggers of `foo.csv` are read with a second reader:
/// `CsvReader::open_triggers(&trigger_csv_path_for(path))` (the file exists only when the
/// recording has triggers).
///
/// Every line is checked: column count, integer syntax and range, flags 0/1. The first bad line
/// stops the reading with a [`FormatError::Invalid`] whose `offset` is the byte offset of the line
/// and whose reason starts with `line N` (1-based); the good lines before it are still delivered
/// (by the call that meets the bad line; the next call returns the error). Blank lines are
/// skipped. Times need not be sorted: backward steps are kept and counted in
/// [`CsvReader::time_regressions`].
#[derive(Debug)]
pub struct CsvReader {
    path: PathBuf,
    input: BufReader<File>,
    kind: CsvKind,
    /// The current line, without its line end.
    line: Vec<u8>,
    /// 1-based number of the current line.
    line_number: u64,
    /// Byte offset of the current line.
    line_offset: u64,
    /// Byte offset of the next line.
    next_offset: u64,
    previous_t: Option<i64>,
    time_regressions: u64,
    records: u64,
    state: ReadState,
}

impl CsvReader {
    /// Opens an events file (header `t,x,y,p`).
    pub fn open(path: &Path) -> Result<Self, FormatError> {
        Self::open_kind(path, CsvKind::Events)
    }

    /// Opens a triggers file (header `t,channel,rising`), e.g. the sibling
    /// [`super::trigger_csv_path_for`] of an events file.
    pub fn open_triggers(path: &Path) -> Result<Self, FormatError> {
        Self::open_kind(path, CsvKind::Triggers)
    }

    fn open_kind(path: &Path, kind: CsvKind) -> Result<Self, FormatError> {
        let file = File::open(path).map_err(|e| FormatError::io(path, e))?;
        let mut reader = Self {
            path: path.to_path_buf(),
            input: BufReader::with_capacity(READ_BUFFER_BYTES, file),
            kind,
            line: Vec::new(),
            line_number: 0,
            line_offset: 0,
            next_offset: 0,
            previous_t: None,
            time_regressions: 0,
            records: 0,
            state: ReadState::Reading,
        };
        reader.read_header()?;
        Ok(reader)
    }

    pub fn kind(&self) -> CsvKind {
        self.kind
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Records whose time is before the previous record's (kept as they are).
    pub fn time_regressions(&self) -> u64 {
        self.time_regressions
    }

    /// Bytes consumed so far (for progress reports).
    pub fn bytes_read(&self) -> u64 {
        self.next_offset
    }

    /// Records read so far.
    pub fn records_read(&self) -> u64 {
        self.records
    }

    /// Appends up to `max_records` records: events to `events` (events file) or edges to
    /// `triggers` (triggers file). Returns how many it appended; 0 means the end of the file.
    pub fn read_chunk(
        &mut self,
        max_records: usize,
        events: &mut EventBuffer,
        triggers: &mut Vec<TriggerEvent>,
    ) -> Result<usize, FormatError> {
        if !self.state.begin(&self.path, "line", self.line_number)? {
            return Ok(0);
        }
        let mut count = 0;
        while count < max_records {
            match self.next_record_line() {
                Ok(true) => {}
                Ok(false) => {
                    self.state = ReadState::AtEnd;
                    return Ok(count);
                }
                Err(error) => return self.state.stop(count, error),
            }
            let parsed = match self.kind {
                CsvKind::Events => self.parse_event(events),
                CsvKind::Triggers => self.parse_trigger(triggers),
            };
            if let Err(error) = parsed {
                return self.state.stop(count, error);
            }
            count += 1;
        }
        self.state = ReadState::Reading;
        Ok(count)
    }

    /// Checks the first line against the header of `self.kind`.
    fn read_header(&mut self) -> Result<(), FormatError> {
        let expected = self.kind.header();
        if !self.read_line()? {
            self.line_number = 1;
            return Err(self.line_error(
                "header",
                b"",
                format!("empty file: expected the header `{expected}`"),
            ));
        }
        if self.line.starts_with(UTF8_BOM) {
            self.line.drain(..UTF8_BOM.len());
        }
        if header_matches(&self.line, self.kind) {
            return Ok(());
        }
        let line = self.line.clone();
        let reason = if header_matches(&line, self.kind.other()) {
            let (other, opener) = match self.kind.other() {
                CsvKind::Triggers => ("a triggers file", "CsvReader::open_triggers"),
                CsvKind::Events => ("an events file", "CsvReader::open"),
            };
            format!("this is {other}; open it with {opener} (expected `{expected}`)")
        } else if line
            .split(|&b| b == b',')
            .next()
            .is_some_and(|f| parse_i64(f).is_some())
        {
            format!("missing header: the file starts with data (expected `{expected}`)")
        } else {
            format!("unexpected header (expected `{expected}`)")
        };
        Err(self.line_error("header", &line, reason))
    }

    /// Reads the next non-blank line into `self.line`; `false` at the end of the file.
    fn next_record_line(&mut self) -> Result<bool, FormatError> {
        loop {
            if !self.read_line()? {
                return Ok(false);
            }
            if !self.line.iter().all(u8::is_ascii_whitespace) {
                return Ok(true);
            }
        }
    }

    /// Reads one line into `self.line` without its `\n` / `\r\n`; `false` at the end of the file.
    fn read_line(&mut self) -> Result<bool, FormatError> {
        self.line.clear();
        let n = self
            .input
            .by_ref()
            .take(MAX_LINE_BYTES + 1)
            .read_until(b'\n', &mut self.line)
            .map_err(|e| FormatError::io(&self.path, e))?;
        if n == 0 {
            return Ok(false);
        }
        self.line_number += 1;
        self.line_offset = self.next_offset;
        self.next_offset += n as u64;
        let ended = self.line.last() == Some(&b'\n');
        if !ended && n as u64 > MAX_LINE_BYTES {
            return Err(self.line_error(
                "line",
                format!("more than {MAX_LINE_BYTES} bytes").as_bytes(),
                "line too long: not a CSV event file?".into(),
            ));
        }
        if ended {
            self.line.pop();
            if self.line.last() == Some(&b'\r') {
                self.line.pop();
            }
        }
        Ok(true)
    }

    /// `t,x,y,p`
    fn parse_event(&mut self, events: &mut EventBuffer) -> Result<(), FormatError> {
        let line = std::mem::take(&mut self.line);
        let result = self.parse_event_fields(&line);
        self.line = line;
        let (t, x, y, on) = result?;
        self.note_time(t);
        events.push(x, y, t, on);
        Ok(())
    }

    fn parse_event_fields(&self, line: &[u8]) -> Result<(i64, u16, u16, bool), FormatError> {
        let [t, x, y, p] = self.split_fields(line)?;
        Ok((
            self.time_field(t)?,
            self.unsigned_field("x", x)?,
            self.unsigned_field("y", y)?,
            self.flag_field("p", p)?,
        ))
    }

    /// `t,channel,rising`
    fn parse_trigger(&mut self, triggers: &mut Vec<TriggerEvent>) -> Result<(), FormatError> {
        let line = std::mem::take(&mut self.line);
        let result = self.parse_trigger_fields(&line);
        self.line = line;
        let trigger = result?;
        self.note_time(trigger.t);
        triggers.push(trigger);
        Ok(())
    }

    fn parse_trigger_fields(&self, line: &[u8]) -> Result<TriggerEvent, FormatError> {
        let [t, channel, rising] = self.split_fields(line)?;
        Ok(TriggerEvent {
            t: self.time_field(t)?,
            channel: self.unsigned_field("channel", channel)?,
            rising: self.flag_field("rising", rising)?,
        })
    }

    fn note_time(&mut self, t: i64) {
        if self.previous_t.is_some_and(|previous| t < previous) {
            self.time_regressions += 1;
        }
        self.previous_t = Some(t);
        self.records += 1;
    }

    /// Splits a line into exactly `N` comma-separated fields.
    fn split_fields<'a, const N: usize>(
        &self,
        line: &'a [u8],
    ) -> Result<[&'a [u8]; N], FormatError> {
        let mut fields: [&[u8]; N] = [&[]; N];
        let mut count = 0;
        for field in line.split(|&b| b == b',') {
            if count < N {
                fields[count] = field;
            }
            count += 1;
        }
        if count != N {
            let columns = self.kind.header();
            return Err(self.line_error(
                "columns",
                count.to_string().as_bytes(),
                format!("expected {N} columns ({columns}), found {count}"),
            ));
        }
        Ok(fields)
    }

    fn time_field(&self, field: &[u8]) -> Result<i64, FormatError> {
        parse_i64(field).ok_or_else(|| {
            self.line_error(
                "t",
                field,
                "expected an integer number of microseconds".into(),
            )
        })
    }

    fn unsigned_field<T: TryFrom<u64>>(&self, name: &str, field: &[u8]) -> Result<T, FormatError> {
        parse_u64(field)
            .and_then(|v| T::try_from(v).ok())
            .ok_or_else(|| {
                let max = u64::MAX >> (64 - 8 * std::mem::size_of::<T>().min(8));
                self.line_error(name, field, format!("expected an integer from 0 to {max}"))
            })
    }

    fn flag_field(&self, name: &str, field: &[u8]) -> Result<bool, FormatError> {
        match trim(field) {
            b"1" => Ok(true),
            b"0" => Ok(false),
            _ => Err(self.line_error(name, field, "expected 1 or 0".into())),
        }
    }

    /// An error about the current line; the reason is prefixed with its line number.
    fn line_error(&self, field: &str, value: &[u8], reason: String) -> FormatError {
        let shown = &value[..value.len().min(MAX_QUOTED_BYTES)];
        FormatError::invalid(
            &self.path,
            self.line_offset,
            field,
            String::from_utf8_lossy(shown),
            format!("line {}: {reason}", self.line_number),
        )
    }
}

fn header_matches(line: &[u8], kind: CsvKind) -> bool {
    let columns = kind.columns();
    let mut fields = line.split(|&b| b == b',').map(trim);
    columns.iter().all(|c| fields.next() == Some(c.as_bytes())) && fields.next().is_none()
}

/// Strips spaces and tabs around a field (tools often write `1, 2, 3`).
fn trim(field: &[u8]) -> &[u8] {
    field.trim_ascii()
}

/// A decimal integer with an optional sign; `None` on any other text or on overflow.
fn parse_i64(field: &[u8]) -> Option<i64> {
    let field = trim(field);
    match field.split_first()? {
        (b'-', digits) => {
            let magnitude = parse_digits(digits)?;
            0i64.checked_sub_unsigned(magnitude)
        }
        (b'+', digits) => i64::try_from(parse_digits(digits)?).ok(),
        _ => i64::try_from(parse_digits(field)?).ok(),
    }
}

fn parse_u64(field: &[u8]) -> Option<u64> {
    parse_digits(trim(field))
}

/// One or more ASCII digits as a u64; `None` on anything else or on overflow.
fn parse_digits(digits: &[u8]) -> Option<u64> {
    if digits.is_empty() {
        return None;
    }
    digits.iter().try_fold(0u64, |value, &d| {
        if !d.is_ascii_digit() {
            return None;
        }
        value.checked_mul(10)?.checked_add((d - b'0') as u64)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formats::error::assert_invalid;
    use proptest::prelude::*;

    fn file_with(bytes: &[u8]) -> (tempfile::TempDir, PathBuf) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("input.csv");
        std::fs::write(&path, bytes).unwrap();
        (dir, path)
    }

    /// Reads all events; returns them and the error that stopped the reading, if any.
    fn read_events(
        path: &Path,
        chunk: usize,
    ) -> Result<(EventBuffer, Option<FormatError>), FormatError> {
        let mut r = CsvReader::open(path)?;
        let (mut events, mut triggers) = (EventBuffer::new(), Vec::new());
        loop {
            match r.read_chunk(chunk, &mut events, &mut triggers) {
                Ok(0) => return Ok((events, None)),
                Ok(_) => {}
                Err(e) => return Ok((events, Some(e))),
            }
        }
    }

    /// Checks that `error` names the file, `line N`, the field and the value; returns the offset.
    fn assert_line_error(
        error: &FormatError,
        path: &Path,
        line: u64,
        want_field: &str,
        want_value: &str,
    ) -> u64 {
        let offset = assert_invalid(error, path, want_field, want_value);
        if let FormatError::Invalid { reason, .. } = error {
            assert!(reason.starts_with(&format!("line {line}:")), "{error}");
        }
        offset
    }

    fn first_error(bytes: &[u8]) -> (tempfile::TempDir, PathBuf, FormatError) {
        let (dir, path) = file_with(bytes);
        let error = match read_events(&path, 1000) {
            Ok((_, Some(error))) | Err(error) => error,
            Ok((events, None)) => panic!("expected an error, read {} events", events.len()),
        };
        (dir, path, error)
    }

    #[test]
    fn accepts_crlf_missing_final_newline_bom_spaces_and_blank_lines() {
        let (_dir, path) =
            file_with(b"\xEF\xBB\xBFt, x, y, p\r\n5,1,2,1\r\n\r\n-7, 3 ,4,0\n9,65535,0,1");
        let (events, error) = read_events(&path, 2).unwrap();
        assert!(error.is_none());
        assert_eq!(events.t, vec![5, -7, 9]);
        assert_eq!(events.x, vec![1, 3, 65535]);
        assert_eq!(events.on, vec![true, false, true]);
        let mut r = CsvReader::open(&path).unwrap();
        let (mut e, mut t) = (EventBuffer::new(), Vec::new());
        while r.read_chunk(1, &mut e, &mut t).unwrap() > 0 {}
        assert_eq!(r.time_regressions(), 1);
        assert_eq!(r.records_read(), 3);
    }

    #[test]
    fn header_only_is_an_empty_recording() {
        let (_dir, path) = file_with(b"t,x,y,p\n");
        let (events, error) = read_events(&path, 10).unwrap();
        assert!(events.is_empty() && error.is_none());
    }

    #[test]
    fn empty_file_is_an_error() {
        let (_dir, path, error) = first_error(b"");
        assert_line_error(&error, &path, 1, "header", "");
        assert!(error.to_string().contains("empty file"));
    }

    #[test]
    fn missing_or_wrong_header_is_an_error() {
        let (_dir, path, error) = first_error(b"1,2,3,1\n");
        assert_line_error(&error, &path, 1, "header", "1,2,3,1");
        assert!(error.to_string().contains("missing header"), "{error}");
        let (_dir, path, error) = first_error(b"time,x,y,polarity\n");
        assert_line_error(&error, &path, 1, "header", "time,x,y,polarity");
        let (_dir, path, error) = first_error(b"t,channel,rising\n1,2,1\n");
        assert_line_error(&error, &path, 1, "header", "t,channel,rising");
        assert!(error.to_string().contains("open_triggers"), "{error}");
    }

    #[test]
    fn bad_fields_are_errors_with_line_and_offset() {
        let (_dir, path, error) = first_error(b"t,x,y,p\n1,2,3,1\n2,abc,3,1\n");
        assert_eq!(assert_line_error(&error, &path, 3, "x", "abc"), 16);
        let (_dir, path, error) = first_error(b"t,x,y,p\n1,2,3,2\n");
        assert_line_error(&error, &path, 2, "p", "2");
        let (_dir, path, error) = first_error(b"t,x,y,p\n1,2,3\n");
        assert_line_error(&error, &path, 2, "columns", "3");
        let (_dir, path, error) = first_error(b"t,x,y,p\n1,2,3,1,0\n");
        assert_line_error(&error, &path, 2, "columns", "5");
        let (_dir, path, error) = first_error(b"t,x,y,p\n1,2,65536,1\n");
        assert_line_error(&error, &path, 2, "y", "65536");
        let (_dir, path, error) = first_error(b"t,x,y,p\n1.5,2,3,1\n");
        assert_line_error(&error, &path, 2, "t", "1.5");
        let (_dir, path, error) = first_error(b"t,x,y,p\n99999999999999999999,2,3,1\n");
        assert_line_error(&error, &path, 2, "t", "99999999999999999999");
        let (_dir, path, error) = first_error(b"t,x,y,p\n1,-2,3,1\n");
        assert_line_error(&error, &path, 2, "x", "-2");
        let (_dir, path, error) = first_error(b"t,x,y,p\n,2,3,1\n");
        assert_line_error(&error, &path, 2, "t", "");
    }

    #[test]
    fn good_lines_before_an_error_are_delivered() {
        let (_dir, path) = file_with(b"t,x,y,p\n1,1,1,1\n2,2,2,0\nbad\n3,3,3,1\n");
        for chunk in [1, 7, 1000] {
            let (events, error) = read_events(&path, chunk).unwrap();
            assert_eq!(events.t, vec![1, 2], "chunk {chunk}");
            assert_line_error(&error.unwrap(), &path, 4, "columns", "1");
        }
        let mut r = CsvReader::open(&path).unwrap();
        let (mut e, mut t) = (EventBuffer::new(), Vec::new());
        assert_eq!(r.read_chunk(10, &mut e, &mut t).unwrap(), 2);
        assert!(r.read_chunk(10, &mut e, &mut t).is_err());
        assert!(
            r.read_chunk(10, &mut e, &mut t).is_err(),
            "reading stays stopped"
        );
    }

    #[test]
    fn trigger_files_are_checked() {
        let (_dir, path) = file_with(b"t,channel,rising\n10,6,1\n20,255,0\n30,256,1\n");
        let mut r = CsvReader::open_triggers(&path).unwrap();
        let (mut e, mut t) = (EventBuffer::new(), Vec::new());
        assert_eq!(r.read_chunk(10, &mut e, &mut t).unwrap(), 2);
        assert_eq!(
            t[1],
            TriggerEvent {
                t: 20,
                channel: 255,
                rising: false
            }
        );
        let error = r.read_chunk(10, &mut e, &mut t).unwrap_err();
        assert_line_error(&error, &path, 4, "channel", "256");
        let (_dir, path) = file_with(b"t,channel,rising\n10,6,yes\n");
        let mut r = CsvReader::open_triggers(&path).unwrap();
        let error = r.read_chunk(10, &mut e, &mut t).unwrap_err();
        assert_line_error(&error, &path, 2, "rising", "yes");
        let (_dir, path) = file_with(b"t,x,y,p\n");
        let error = CsvReader::open_triggers(&path).unwrap_err();
        assert_line_error(&error, &path, 1, "header", "t,x,y,p");
    }

    #[test]
    fn endless_line_is_an_error() {
        let mut bytes = b"t,x,y,p\n".to_vec();
        bytes.resize(MAX_LINE_BYTES as usize * 3, b'7');
        let (_dir, path, error) = first_error(&bytes);
        assert_line_error(
            &error,
            &path,
            2,
            "line",
            &format!("more than {MAX_LINE_BYTES} bytes"),
        );
    }

    #[test]
    fn integer_parsing() {
        assert_eq!(parse_i64(b"-9223372036854775808"), Some(i64::MIN));
        assert_eq!(parse_i64(b"9223372036854775807"), Some(i64::MAX));
        assert_eq!(parse_i64(b"9223372036854775808"), None);
        assert_eq!(parse_i64(b"+12"), Some(12));
        assert_eq!(parse_i64(b"-"), None);
        assert_eq!(parse_i64(b"1-2"), None);
        assert_eq!(parse_u64(b" 42\t"), Some(42));
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(crate::test_support::proptest_cases(128)))]

        /// Random bytes, bare or after a valid header, never panic; any problem is a FormatError
        /// that names the file.
        #[test]
        fn random_bytes_never_panic(
            with_header in any::<bool>(),
            body in prop::collection::vec(prop_oneof![any::<u8>(), Just(b','), Just(b'\n'), Just(b'1')], 0..200),
            chunk in 1usize..20,
        ) {
            let mut bytes = if with_header { b"t,x,y,p\n".to_vec() } else { Vec::new() };
            bytes.extend_from_slice(&body);
            let (_dir, path) = file_with(&bytes);
            let error = match read_events(&path, chunk) {
                Ok((_, error)) => error,
                Err(error) => Some(error),
            };
            if let Some(error) = error {
                prop_assert!(error.to_string().contains(&path.display().to_string()));
            }
        }
    }
}
