use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

use super::{trigger_csv_path_for, CsvKind};
use crate::events::{EventSlice, TriggerEvent};
use crate::formats::record_file::{check_columns, create_buffered, finish_file};
use crate::formats::FormatError;

/// Formatted text handed to the file at a time.
const TEXT_BATCH_BYTES: usize = 1 << 16;

/// Streaming writer of a CSV recording: events to `<name>.csv`, triggers to
/// `<name>_triggers.csv` ([`trigger_csv_path_for`]), which is created with the first trigger.
///
/// Every value of the data model is representable, so nothing is refused (times need not be
/// sorted, negative times are written with a sign). Numbers are formatted with `itoa` into a
/// batch buffer: CSV exports of large recordings are dominated by this formatting.
#[derive(Debug)]
pub struct CsvWriter {
    path: PathBuf,
    out: BufWriter<File>,
    trigger_path: PathBuf,
    /// Created with the first trigger.
    triggers: Option<BufWriter<File>>,
    /// Lines formatted but not yet written (kept to reuse the allocation).
    text: Vec<u8>,
}

impl CsvWriter {
    /// Creates (or truncates) `path` and writes its header.
    ///
    /// A triggers file left next to it by an earlier recording of the same name is removed:
    /// readers pair the two files by name, so a stale one would attach someone else's triggers to
    /// this recording.
    pub fn create(path: &Path) -> Result<Self, FormatError> {
        let trigger_path = trigger_csv_path_for(path);
        remove_stale(&trigger_path)?;
        let out = create_with_header(path, CsvKind::Events)?;
        Ok(Self {
            path: path.to_path_buf(),
            out,
            trigger_path,
            triggers: None,
            text: Vec::new(),
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Where triggers go (the file exists only once a trigger was written).
    pub fn trigger_path(&self) -> &Path {
        &self.trigger_path
    }

    /// Appends one `t,x,y,p` line per event.
    pub fn write_events(&mut self, events: EventSlice<'_>) -> Result<(), FormatError> {
        check_columns(&self.path, events)?;
        let lines = (0..events.len()).map(|i| {
            let (x, y, on) = (events.x[i].into(), events.y[i].into(), events.on[i].into());
            [events.t[i], x, y, on]
        });
        write_lines(&mut self.out, &mut self.text, lines)
            .map_err(|e| FormatError::io(&self.path, e))
    }

    /// Appends one `t,channel,rising` line per edge to the triggers file (created on first use;
    /// an empty slice creates nothing).
    pub fn write_triggers(&mut self, triggers: &[TriggerEvent]) -> Result<(), FormatError> {
        if triggers.is_empty() {
            return Ok(());
        }
        let path = &self.trigger_path;
        let out = match &mut self.triggers {
            Some(out) => out,
            None => self
                .triggers
                .insert(create_with_header(path, CsvKind::Triggers)?),
        };
        let lines = triggers
            .iter()
            .map(|e| [e.t, e.channel.into(), e.rising.into()]);
        write_lines(out, &mut self.text, lines).map_err(|e| FormatError::io(path, e))
    }

    /// Flushes and syncs both files to disk.
    pub fn finish(self) -> Result<(), FormatError> {
        finish_file(&self.path, self.out)?;
        match self.triggers {
            Some(out) => finish_file(&self.trigger_path, out),
            None => Ok(()),
        }
    }
}

/// Formats `lines` (one array of values per line) into `text` and writes it out whenever it
/// holds [`TEXT_BATCH_BYTES`]: one `write_all` per batch instead of one per number.
fn write_lines<const N: usize>(
    out: &mut impl Write,
    text: &mut Vec<u8>,
    lines: impl Iterator<Item = [i64; N]>,
) -> io::Result<()> {
    let mut numbers = itoa::Buffer::new();
    text.clear();
    for values in lines {
        for (k, value) in values.into_iter().enumerate() {
            if k > 0 {
                text.push(b',');
            }
            text.extend_from_slice(numbers.format(value).as_bytes());
        }
        text.push(b'\n');
        if text.len() >= TEXT_BATCH_BYTES {
            out.write_all(text)?;
            text.clear();
        }
    }
    out.write_all(text)
}

fn create_with_header(path: &Path, kind: CsvKind) -> Result<BufWriter<File>, FormatError> {
    let mut out = create_buffered(path)?;
    writeln!(out, "{}", kind.header()).map_err(|e| FormatError::io(path, e))?;
    Ok(out)
}

fn remove_stale(path: &Path) -> Result<(), FormatError> {
    match std::fs::remove_file(path) {
        Err(e) if e.kind() != io::ErrorKind::NotFound => Err(FormatError::io(path, e)),
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::events::EventBuffer;

    #[test]
    fn writes_the_documented_text() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("rec.csv");
        let mut events = EventBuffer::new();
        events.push(3, 4, -5, true);
        events.push(65535, 0, 1 << 40, false);
        let mut w = CsvWriter::create(&path).unwrap();
        w.write_events(events.as_slice()).unwrap();
        w.write_triggers(&[]).unwrap();
        assert!(!w.trigger_path().exists(), "no triggers, no file");
        w.write_triggers(&[TriggerEvent {
            t: 7,
            channel: 6,
            rising: false,
        }])
        .unwrap();
        w.finish().unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text, "t,x,y,p\n-5,3,4,1\n1099511627776,65535,0,0\n");
        let triggers = std::fs::read_to_string(trigger_csv_path_for(&path)).unwrap();
        assert_eq!(triggers, "t,channel,rising\n7,6,0\n");
    }

    #[test]
    fn create_removes_a_stale_triggers_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("rec.csv");
        let stale = trigger_csv_path_for(&path);
        std::fs::write(&stale, "t,channel,rising\n1,0,1\n").unwrap();
        CsvWriter::create(&path).unwrap().finish().unwrap();
        assert!(!stale.exists());
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "t,x,y,p\n");
    }

    #[test]
    fn refuses_ragged_columns() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("rec.csv");
        let mut w = CsvWriter::create(&path).unwrap();
        let ragged = EventSlice {
            x: &[1, 2],
            y: &[1, 2],
            t: &[1],
            on: &[true, true],
        };
        let error = w.write_events(ragged).unwrap_err();
        let message = error.to_string();
        assert!(
            message.contains("differ in length") && message.contains(&path.display().to_string()),
            "{message}"
        );
    }
}
