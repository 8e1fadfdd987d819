//! Plain-text CSV event files, for spreadsheets, scripts and eyeballing.
//!
//! A recording is one or two files:
//! - `<name>.csv`: the header line `t,x,y,p`, then one CD event per line (`t` in integer µs,
//!   `p` 1 = ON, 0 = OFF);
//! - `<name>_triggers.csv` ([`trigger_csv_path_for`]), only when there are triggers: the header
//!   `t,channel,rising`, then one edge per line (`rising` 1/0).
//!
//! Lines end with `\n` or `\r\n`; the last one may have no line end. [`CsvReader`] reads either
//! file ([`CsvReader::open`] for events, [`CsvReader::open_triggers`] for triggers) and
//! [`CsvWriter`] writes both.
use std::ffi::{OsStr, OsString};
use std::path::{Path, PathBuf};

mod reader;
mod writer;

pub use reader::CsvReader;
pub use writer::CsvWriter;

/// Which of the two files of a recording a CSV file is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum CsvKind {
    /// CD events: `t,x,y,p`.
    Events,
    /// Trigger edges: `t,channel,rising`.
    Triggers,
}

impl CsvKind {
    /// The column names, in order.
    pub fn columns(self) -> &'static [&'static str] {
        match self {
            Self::Events => &["t", "x", "y", "p"],
            Self::Triggers => &["t", "channel", "rising"],
        }
    }

    /// The header line, without its line end.
    pub fn header(self) -> &'static str {
        match self {
            Self::Events => "t,x,y,p",
            Self::Triggers => "t,channel,rising",
        }
    }

    fn other(self) -> Self {
        match self {
            Self::Events => Self::Triggers,
            Self::Triggers => Self::Events,
        }
    }
}

/// The trigger file that goes with the event file `path`: `foo.csv` → `foo_triggers.csv` (the
/// extension is kept, `csv` when there is none).
pub fn trigger_csv_path_for(path: &Path) -> PathBuf {
    let mut name = OsString::from(path.file_stem().unwrap_or_default());
    name.push("_triggers.");
    name.push(path.extension().unwrap_or(OsStr::new("csv")));
    path.with_file_name(name)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::events::{EventBuffer, TriggerEvent};
    use proptest::prelude::*;

    #[test]
    fn trigger_paths() {
        let p = |s: &str| trigger_csv_path_for(Path::new(s));
        assert_eq!(p("/data/foo.csv"), PathBuf::from("/data/foo_triggers.csv"));
        assert_eq!(p("bar"), PathBuf::from("bar_triggers.csv"));
        assert_eq!(p("a.b.CSV"), PathBuf::from("a.b_triggers.CSV"));
    }

    fn read_all(reader: &mut CsvReader, chunk: usize) -> (EventBuffer, Vec<TriggerEvent>) {
        let (mut events, mut triggers) = (EventBuffer::new(), Vec::new());
        loop {
            let n = reader
                .read_chunk(chunk, &mut events, &mut triggers)
                .unwrap();
            assert!(n <= chunk);
            if n == 0 {
                return (events, triggers);
            }
        }
    }

    fn event() -> impl Strategy<Value = (i64, u16, u16, bool)> {
        let t = prop_oneof![
            any::<i64>(),
            0i64..1_000_000,
            (1i64 << 40) - 10..(1i64 << 40) + 10
        ];
        (t, any::<u16>(), any::<u16>(), any::<bool>())
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(crate::test_support::proptest_cases(64)))]

        #[test]
        fn round_trip(
            records in prop::collection::vec(event(), 0..300),
            triggers in prop::collection::vec(
                (any::<i64>(), any::<u8>(), any::<bool>())
                    .prop_map(|(t, channel, rising)| TriggerEvent { t, channel, rising }),
                0..50,
            ),
            chunk in prop_oneof![Just(1usize), Just(7), Just(1000)],
        ) {
            let dir = tempfile::tempdir().unwrap();
            let path = dir.path().join("rec.csv");
            let mut events = EventBuffer::new();
            for &(t, x, y, on) in &records {
                events.push(x, y, t, on);
            }
            let mut w = CsvWriter::create(&path).unwrap();
            let half = events.len() / 2;
            w.write_events(events.as_slice().range(0, half)).unwrap();
            w.write_triggers(&triggers).unwrap();
            w.write_events(events.as_slice().range(half, events.len())).unwrap();
            w.finish().unwrap();

            let (got, none) = read_all(&mut CsvReader::open(&path).unwrap(), chunk);
            prop_assert_eq!(got, events);
            prop_assert!(none.is_empty());
            let trigger_path = trigger_csv_path_for(&path);
            prop_assert_eq!(trigger_path.exists(), !triggers.is_empty());
            if !triggers.is_empty() {
                let mut r = CsvReader::open_triggers(&trigger_path).unwrap();
                prop_assert_eq!(r.kind(), CsvKind::Triggers);
                let (none, got) = read_all(&mut r, chunk);
                prop_assert!(none.is_empty());
                prop_assert_eq!(got, triggers);
            }
        }
    }
}
