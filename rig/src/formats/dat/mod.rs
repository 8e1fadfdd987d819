//! Prophesee `.dat` files (legacy): a `% key value` text header, one event-type byte, one
//! event-size byte, then fixed-size 8-byte little-endian records
//! (`../shared/reference/event-formats.md` §5).
//!
//! CD events and external triggers live in separate files, usually paired as `<name>_td.dat` and
//! `<name>_trigger.dat` ([`trigger_path_for`]).
//!
//! Record times are u32 µs and wrap every 2³² µs (about 71.6 min). [`DatReader`] unrolls the wraps
//! with `DatClock`; [`DatWriter`] runs the same clock on what it writes and refuses any time the
//! reader would not get back, so a write→read round trip of sorted data is lossless. Files whose
//! first time is at or after 2³² µs carry the multiple of 2³² µs below it in a
//! `% evshutter_time_base_us N` header line (other readers skip it and see the wrapped times, as
//! they would for any long recording).
use std::ffi::{OsStr, OsString};
use std::path::{Path, PathBuf};

mod reader;
mod writer;

pub use reader::DatReader;
pub use writer::DatWriter;

/// Size in bytes of every record type this module reads and writes.
pub(crate) const RECORD_SIZE: usize = 8;
/// Period of the u32 record clock.
pub(crate) const TIME_PERIOD_US: i64 = 1 << 32;
/// A backward step of more than this is a wrap of the u32 clock; a forward step of more than this
/// cannot be written (a reader could not tell it from a small step back across a wrap).
pub(crate) const MAX_TIME_STEP_US: i64 = 1 << 31;
/// Largest x or y of a CD record (14-bit fields).
pub(crate) const MAX_COORDINATE: u16 = (1 << 14) - 1;
/// Largest trigger id of an EventExtTrigger record (6-bit field).
pub(crate) const MAX_TRIGGER_CHANNEL: u8 = (1 << 6) - 1;
/// Header key (this crate's extension) holding the absolute time of raw time 0, in µs.
pub(crate) const TIME_BASE_KEY: &str = crate::formats::raw_header::TIME_BASE_KEY;

/// Event type bytes.
pub(crate) mod event_type {
    pub const EVENT_2D: u8 = 0;
    pub const EVENT_CD: u8 = 12;
    pub const EXT_TRIGGER: u8 = 14;
}

/// What the records of a `.dat` file hold.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum DatKind {
    /// Contrast-detection events (event type 0 "Event2D" or 12 "EventCD").
    Cd,
    /// External trigger edges (event type 14 "EventExtTrigger").
    Trigger,
}

impl DatKind {
    /// The kind of an event type byte, if this module can read it.
    pub fn from_event_type(byte: u8) -> Option<Self> {
        match byte {
            event_type::EVENT_2D | event_type::EVENT_CD => Some(Self::Cd),
            event_type::EXT_TRIGGER => Some(Self::Trigger),
            _ => None,
        }
    }

    /// The event type byte written for this kind.
    pub fn event_type(self) -> u8 {
        match self {
            Self::Cd => event_type::EVENT_CD,
            Self::Trigger => event_type::EXT_TRIGGER,
        }
    }

    /// The record name used in the `% Data file containing … events.` header line.
    pub(crate) fn record_name(self) -> &'static str {
        match self {
            Self::Cd => "CD",
            Self::Trigger => "EventExtTrigger",
        }
    }
}

/// The trigger file that goes with the CD file `cd_path`: `foo_td.dat` → `foo_trigger.dat`,
/// `bar.dat` → `bar_trigger.dat` (the extension is kept, `dat` when there is none).
pub fn trigger_path_for(cd_path: &Path) -> PathBuf {
    let stem = cd_path.file_stem().unwrap_or_default();
    let base = stem
        .to_str()
        .and_then(|s| s.strip_suffix("_td"))
        .map_or(stem, OsStr::new);
    let mut name = OsString::from(base);
    name.push("_trigger.");
    name.push(cd_path.extension().unwrap_or(OsStr::new("dat")));
    cd_path.with_file_name(name)
}

/// How one record time relates to the previous one.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum TimeStep {
    /// Same or later time, no wrap.
    Forward,
    /// The u32 clock wrapped (the raw time stepped back by more than 2³¹ µs).
    Wrapped,
    /// The time stepped back by this many µs (≤ 2³¹): kept as it is.
    Regressed(i64),
}

/// Unrolls u32 record times into absolute µs.
///
/// Shared by the reader (to decode) and the writer (to check that the reader will decode exactly
/// the time that was written), so the two cannot disagree.
#[derive(Clone, Copy, Debug)]
pub(crate) struct DatClock {
    /// Absolute time of raw time 0 in the current wrap period.
    epoch: i64,
    previous: Option<i64>,
}

impl DatClock {
    /// A clock whose first period starts at `base` µs (0, or the header's time base).
    pub fn new(base: i64) -> Self {
        Self {
            epoch: base,
            previous: None,
        }
    }

    /// The absolute time of the next record, whose raw time is `raw`.
    #[inline]
    pub fn unroll(&mut self, raw: u32) -> (i64, TimeStep) {
        let mut t = self.epoch + raw as i64;
        let mut step = TimeStep::Forward;
        if let Some(previous) = self.previous {
            if t < previous {
                let back = previous - t;
                if back > MAX_TIME_STEP_US {
                    self.epoch += TIME_PERIOD_US;
                    t += TIME_PERIOD_US;
                    step = TimeStep::Wrapped;
                } else {
                    step = TimeStep::Regressed(back);
                }
            }
        }
        self.previous = Some(t);
        (t, step)
    }

    /// The time of the previous record, if any.
    pub fn previous(&self) -> Option<i64> {
        self.previous
    }
}

/// The raw u32 time written for absolute time `t` (≥ 0).
#[inline]
pub(crate) fn raw_time(t: i64) -> u32 {
    t.rem_euclid(TIME_PERIOD_US) as u32
}

/// The time base a writer puts in the header for a file whose first time is `t` (≥ 0).
pub(crate) fn time_base_for(t: i64) -> i64 {
    t - t.rem_euclid(TIME_PERIOD_US)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::events::{EventBuffer, Geometry, TriggerEvent};
    use proptest::prelude::*;

    #[test]
    fn trigger_paths() {
        let p = |s: &str| trigger_path_for(Path::new(s));
        assert_eq!(p("/rec/foo_td.dat"), PathBuf::from("/rec/foo_trigger.dat"));
        assert_eq!(p("bar.dat"), PathBuf::from("bar_trigger.dat"));
        assert_eq!(p("dir/baz"), PathBuf::from("dir/baz_trigger.dat"));
        assert_eq!(p("x_td.DAT"), PathBuf::from("x_trigger.DAT"));
    }

    #[test]
    fn clock_unrolls_wraps_and_counts_regressions() {
        let mut clock = DatClock::new(0);
        assert_eq!(clock.unroll(100), (100, TimeStep::Forward));
        assert_eq!(clock.unroll(90), (90, TimeStep::Regressed(10)));
        assert_eq!(
            clock.unroll(u32::MAX - 5),
            (u32::MAX as i64 - 5, TimeStep::Forward)
        );
        assert_eq!(clock.unroll(3), (TIME_PERIOD_US + 3, TimeStep::Wrapped));
        assert_eq!(clock.previous(), Some(TIME_PERIOD_US + 3));
        let mut based = DatClock::new(5 * TIME_PERIOD_US);
        assert_eq!(based.unroll(7).0, 5 * TIME_PERIOD_US + 7);
    }

    #[test]
    fn raw_time_and_base_split_a_time() {
        let t = (1i64 << 40) + 12_345;
        assert_eq!(raw_time(t), 12_345);
        assert_eq!(time_base_for(t), 1 << 40);
        assert_eq!(time_base_for(17), 0);
    }

    fn write_cd(path: &Path, events: &EventBuffer, geometry: Option<Geometry>) {
        let mut w = DatWriter::create(path, DatKind::Cd, geometry).unwrap();
        // Two calls: the writer must carry its clock across them.
        let half = events.len() / 2;
        w.write_events(events.as_slice().range(0, half)).unwrap();
        w.write_events(events.as_slice().range(half, events.len()))
            .unwrap();
        w.finish().unwrap();
    }

    fn read_cd(path: &Path, chunk: usize) -> EventBuffer {
        let mut r = DatReader::open(path).unwrap();
        assert_eq!(r.kind(), DatKind::Cd);
        let (mut events, mut triggers) = (EventBuffer::new(), Vec::new());
        loop {
            let n = r.read_chunk(chunk, &mut events, &mut triggers).unwrap();
            assert!(n <= chunk);
            if n == 0 {
                break;
            }
        }
        assert!(triggers.is_empty());
        assert_eq!(r.time_regressions(), 0);
        events
    }

    fn read_triggers(path: &Path, chunk: usize) -> Vec<TriggerEvent> {
        let mut r = DatReader::open(path).unwrap();
        assert_eq!(r.kind(), DatKind::Trigger);
        let (mut events, mut triggers) = (EventBuffer::new(), Vec::new());
        while r.read_chunk(chunk, &mut events, &mut triggers).unwrap() > 0 {}
        assert!(events.is_empty());
        triggers
    }

    /// Sorted times from a start and non-negative steps (steps up to 2³¹ µs cross wraps often).
    fn times(start: i64, steps: &[i64]) -> Vec<i64> {
        steps
            .iter()
            .scan(start, |t, &dt| {
                *t += dt;
                Some(*t)
            })
            .collect()
    }

    fn step() -> impl Strategy<Value = i64> {
        prop_oneof![0i64..3, 0i64..100_000, 0..=MAX_TIME_STEP_US]
    }

    fn start() -> impl Strategy<Value = i64> {
        prop_oneof![0i64..1000, (1i64 << 40) - 5_000..(1i64 << 40) + 5_000]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(crate::test_support::proptest_cases(64)))]

        #[test]
        fn cd_round_trip(
            start in start(),
            records in prop::collection::vec((step(), 0..=MAX_COORDINATE, 0..=MAX_COORDINATE, any::<bool>()), 0..300),
            chunk in prop_oneof![Just(1usize), Just(7), Just(1000)],
        ) {
            let dir = tempfile::tempdir().unwrap();
            let path = dir.path().join("rec_td.dat");
            let steps: Vec<i64> = records.iter().map(|r| r.0).collect();
            let mut events = EventBuffer::new();
            for (t, &(_, x, y, on)) in times(start, &steps).into_iter().zip(&records) {
                events.push(x, y, t, on);
            }
            write_cd(&path, &events, None);
            prop_assert_eq!(read_cd(&path, chunk), events);
        }

        #[test]
        fn cd_round_trip_with_geometry(
            records in prop::collection::vec((0i64..50, 0u16..640, 0u16..480, any::<bool>()), 1..200),
        ) {
            let dir = tempfile::tempdir().unwrap();
            let path = dir.path().join("geo_td.dat");
            let steps: Vec<i64> = records.iter().map(|r| r.0).collect();
            let mut events = EventBuffer::new();
            for (t, &(_, x, y, on)) in times(1 << 33, &steps).into_iter().zip(&records) {
                events.push(x, y, t, on);
            }
            let geometry = Geometry::new(640, 480);
            write_cd(&path, &events, Some(geometry));
            let reader = DatReader::open(&path).unwrap();
            prop_assert_eq!(reader.geometry(), Some(geometry));
            prop_assert_eq!(read_cd(&path, 7), events);
        }

        #[test]
        fn trigger_round_trip(
            start in start(),
            records in prop::collection::vec((step(), 0..=MAX_TRIGGER_CHANNEL, any::<bool>()), 0..200),
            chunk in prop_oneof![Just(1usize), Just(7), Just(1000)],
        ) {
            let dir = tempfile::tempdir().unwrap();
            let path = trigger_path_for(&dir.path().join("rec_td.dat"));
            let steps: Vec<i64> = records.iter().map(|r| r.0).collect();
            let triggers: Vec<TriggerEvent> = times(start, &steps)
                .into_iter()
                .zip(&records)
                .map(|(t, &(_, channel, rising))| TriggerEvent { t, channel, rising })
                .collect();
            let mut w = DatWriter::create(&path, DatKind::Trigger, None).unwrap();
            w.write_triggers(&triggers).unwrap();
            w.finish().unwrap();
            prop_assert_eq!(read_triggers(&path, chunk), triggers);
        }
    }

    #[test]
    fn small_steps_back_round_trip_and_are_counted() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("back.dat");
        let mut events = EventBuffer::new();
        for t in [
            (1i64 << 40) + 100,
            (1 << 40) + 90,
            (1 << 40) + 95,
            (1 << 40) + 80,
        ] {
            events.push(1, 2, t, true);
        }
        write_cd(&path, &events, None);
        let mut r = DatReader::open(&path).unwrap();
        let (mut got, mut triggers) = (EventBuffer::new(), Vec::new());
        while r.read_chunk(2, &mut got, &mut triggers).unwrap() > 0 {}
        assert_eq!(got, events);
        assert_eq!(r.time_regressions(), 2);
        assert_eq!(r.stats().max_time_regression_us, 15);
    }
}
