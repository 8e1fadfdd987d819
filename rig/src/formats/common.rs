//! What all Prophesee stream decoders share: the decoder interface, the time policy and the
//! counters of everything a decoder skipped or repaired.
use std::fmt;
use std::str::FromStr;

use crate::events::{EventBuffer, EventSlice, TriggerEvent};

/// The event stream encodings this crate reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum EventFormat {
    Evt2,
    Evt21 {
        legacy: bool,
    },
    Evt3,
    Dat,
    Csv,
    /// DSEC-style HDF5 (`events/{x,y,t,p}`, `ms_to_idx`, `t_offset`); reading and writing need
    /// the `hdf5` feature.
    Hdf5,
}

impl EventFormat {
    pub fn name(&self) -> &'static str {
        match self {
            Self::Evt2 => "evt2",
            Self::Evt21 { legacy: true } => "evt21-legacy",
            Self::Evt21 { legacy: false } => "evt21",
            Self::Evt3 => "evt3",
            Self::Dat => "dat",
            Self::Csv => "csv",
            Self::Hdf5 => "hdf5",
        }
    }
}

impl fmt::Display for EventFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// An unknown format name given by a user.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[error("unknown event format {0:?} (known: evt2, evt21, evt21-legacy, evt3, dat, csv, hdf5)")]
pub struct UnknownFormat(pub String);

impl FromStr for EventFormat {
    type Err = UnknownFormat;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "evt2" | "evt2.0" | "evt20" => Ok(Self::Evt2),
            "evt21" | "evt2.1" | "evt21-little" => Ok(Self::Evt21 { legacy: false }),
            "evt21-legacy" | "evt2.1-legacy" => Ok(Self::Evt21 { legacy: true }),
            "evt3" | "evt3.0" | "evt30" => Ok(Self::Evt3),
            "dat" => Ok(Self::Dat),
            "csv" => Ok(Self::Csv),
            "hdf5" | "h5" => Ok(Self::Hdf5),
            _ => Err(UnknownFormat(s.to_string())),
        }
    }
}

/// What a decoder does when the sensor time steps backwards by a few microseconds.
///
/// Real EVK3/EVK4 streams contain TIME_LOW words that go back by up to ~11 µs right after a
/// repeated TIME_HIGH. Such a step is not a 4096 µs wrap. Under [`TimePolicy::Monotonic`] (the
/// default) the decoder holds the time at its running maximum until the sensor time catches up,
/// so every decoded stream is sorted and time-range slicing by binary search is valid; each held
/// word is counted in [`DecodeStats::time_regressions`] with the largest step in
/// [`DecodeStats::max_time_regression_us`]. [`TimePolicy::Raw`] reports the sensor's times as they
/// are (the output may then be unsorted); the counters are kept the same way.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum TimePolicy {
    #[default]
    Monotonic,
    Raw,
}

/// Counters of everything a decoder skipped, dropped or repaired. Nothing is dropped silently:
/// every lost or changed event is counted here, and [`DecodeStats::anomalies`] lists the non-zero
/// counters for a user.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct DecodeStats {
    /// Complete words (16-bit EVT3, 32-bit EVT2, 64-bit EVT2.1) read.
    pub words: u64,
    pub cd_events: u64,
    pub trigger_events: u64,
    pub time_high_words: u64,
    /// Sensor-clock wraps unrolled (EVT3: 2²⁴ µs, EVT2/2.1: 2³⁴ µs).
    pub time_wraps: u64,
    /// OTHERS / monitoring words skipped (ERC counters, end-of-frame markers, …).
    pub others_words: u64,
    /// CONTINUED words skipped (payloads of OTHERS and IMU).
    pub continued_words: u64,
    /// Words of types the format leaves unused (e.g. EVT3 type 0x1, 0xB, 0xC; IMU).
    pub unused_type_words: u64,
    /// Words before the first TIME_HIGH: their time is unknown, so like OpenEB we drop them.
    pub words_before_time: u64,
    /// CD events dropped because they came before the first TIME_HIGH.
    pub events_before_time: u64,
    /// EVT3 CD events dropped because no EVT_ADDR_Y had set the row yet.
    pub events_missing_y: u64,
    /// EVT3 CD events of vector words dropped because no VECT_BASE_X preceded them.
    pub events_missing_base: u64,
    /// CD events dropped because they lie outside the sensor geometry.
    pub out_of_bounds_events: u64,
    /// Time words that stepped backwards (see [`TimePolicy`]).
    pub time_regressions: u64,
    pub max_time_regression_us: i64,
    /// Bytes left over at the end of the stream that do not form a whole word (a truncated file).
    pub trailing_bytes: u64,
}

impl DecodeStats {
    /// Human-readable list of everything unusual (empty for a clean stream).
    pub fn anomalies(&self) -> Vec<String> {
        let mut out = Vec::new();
        let mut add = |n: u64, what: &str| {
            if n > 0 {
                out.push(format!("{n} {what}"));
            }
        };
        add(
            self.words_before_time,
            "words before the first TIME_HIGH skipped",
        );
        add(
            self.events_before_time,
            "CD events before the first TIME_HIGH dropped (time unknown)",
        );
        add(
            self.events_missing_y,
            "CD events without a preceding EVT_ADDR_Y dropped",
        );
        add(
            self.events_missing_base,
            "CD events in vector words without VECT_BASE_X dropped",
        );
        add(
            self.out_of_bounds_events,
            "CD events outside the geometry dropped",
        );
        add(self.unused_type_words, "words of unused types skipped");
        add(
            self.trailing_bytes,
            "trailing bytes that form no whole word (truncated?)",
        );
        if self.time_regressions > 0 {
            out.push(format!(
                "{} time words stepped backwards (largest step {} µs)",
                self.time_regressions, self.max_time_regression_us
            ));
        }
        out
    }

    /// Whether any event was dropped or bytes ignored (time regressions alone do not count).
    pub fn lost_data(&self) -> bool {
        self.events_before_time
            + self.events_missing_y
            + self.events_missing_base
            + self.out_of_bounds_events
            + self.trailing_bytes
            > 0
    }
}

/// A streaming decoder: fed bytes split anywhere, it appends decoded events and triggers.
///
/// Decoding never fails: malformed input is skipped and counted in [`DecodeStats`], so a live
/// stream keeps flowing and a file reader can decide, with file context, what is an error.
pub trait StreamDecoder: Send {
    /// Decodes `bytes`, which continue the bytes of the previous call.
    fn decode(&mut self, bytes: &[u8], events: &mut EventBuffer, triggers: &mut Vec<TriggerEvent>);

    /// Marks the end of the stream: bytes of an unfinished word are counted as trailing.
    fn finish(&mut self);

    fn stats(&self) -> &DecodeStats;

    /// Forgets the y, vector-base and time state, e.g. after a USB overflow marker.
    fn reset_state(&mut self);

    /// Where the decoder stands now, for writers that store the decoded bytes as they came
    /// (EVT 3.0 only; `None` for other formats and before the first time word).
    fn resync_point(&self) -> Option<ResyncPoint> {
        None
    }
}

/// A streaming encoder, the counterpart of [`StreamDecoder`]: fed time-sorted events and
/// triggers batch after batch, it appends the format's words ([`super::stream_encoder`] gives
/// the one of a format).
pub trait StreamEncoder: Send {
    /// Encodes `events` and `triggers` (each sorted by time, and after everything encoded
    /// before), merged by time, appending the words to `out`.
    fn encode(
        &mut self,
        events: EventSlice<'_>,
        triggers: &[TriggerEvent],
        out: &mut Vec<u8>,
    ) -> Result<(), EncodeError>;

    /// The absolute time of the stream's time 0, µs (`None` before the first time encoded): a
    /// reader adds it to every time (header key
    /// [`TIME_BASE_KEY`](crate::formats::raw_header::TIME_BASE_KEY)).
    fn time_base_us(&self) -> Option<i64>;
}

/// The state of an EVT 3.0 decoder between two calls, so a recorder can store a camera's bytes
/// untouched and still place seek-index points: at a point, it appends `words`, which restate
/// the state (legal EVT 3.0 that changes nothing for a reader of the whole stream), so a decoder
/// resumed there decodes exactly what the live decoder did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ResyncPoint {
    /// The time the next events get (after the time policy; the index entry's `t_us`), µs.
    pub t_us: i64,
    /// The words restating the state; `None` while half a word is pending (no word boundary
    /// here).
    pub words: Option<Restatement>,
}

/// TIME_HIGH and TIME_LOW, then EVT_ADDR_Y and VECT_BASE_X only where the decoder has a row and
/// a vector base: only values the camera itself sent, so every EVT 3.0 reader accepts them
/// (faery 0.7.1 refuses a VECT_BASE_X or EVT_ADDR_Y off the sensor). A decoder resumed after
/// them lacks exactly what the live decoder lacked, so it drops the same events.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Restatement {
    words: [u16; 4],
    len: u8,
}

impl Restatement {
    /// The restatement of time `high`/`low` (12-bit fields), row `y` and vector base word
    /// payload `base` (x in bits 10..0, polarity in bit 11), each where known.
    pub(crate) fn new(high: u16, low: u16, y: Option<u16>, base: Option<u16>) -> Self {
        use crate::formats::evt3::word;
        let mut words = [
            word::TIME_HIGH << 12 | (high & 0xFFF),
            word::TIME_LOW << 12 | (low & 0xFFF),
            0,
            0,
        ];
        let mut len = 2;
        for w in [
            y.map(|y| word::ADDR_Y << 12 | (y & 0x7FF)),
            base.map(|b| word::VECT_BASE_X << 12 | (b & 0xFFF)),
        ]
        .into_iter()
        .flatten()
        {
            words[len] = w;
            len += 1;
        }
        Self {
            words,
            len: len as u8,
        }
    }

    /// The words, in stream order (2 to 4).
    pub fn as_slice(&self) -> &[u16] {
        &self.words[..self.len as usize]
    }

    /// Whether the live decoder had a row (EVT_ADDR_Y restated).
    pub fn has_row(&self) -> bool {
        self.as_slice().iter().any(|w| w >> 12 == 0x0)
    }

    /// Whether the live decoder had a vector base (VECT_BASE_X restated).
    pub fn has_vector_base(&self) -> bool {
        self.as_slice().iter().any(|w| w >> 12 == 0x3)
    }
}

/// Why events cannot be encoded.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum EncodeError {
    #[error("event {index}: time {t} µs is before the previous time {previous} µs (encoders need time-sorted input)")]
    Unsorted { index: u64, t: i64, previous: i64 },
    #[error("event {index}: negative time {t} µs cannot be encoded")]
    NegativeTime { index: u64, t: i64 },
    /// Gaps are bridged with time words, a few per clock period, so a gap's cost grows with its
    /// length; beyond `max_gap` (a few hundred KiB of bridge) it is refused instead.
    #[error("event {index}: time {t} µs is {gap} µs after the previous time {previous} µs; {format} bridges gaps with time words, so gaps over {max_gap} µs are refused (split the stream there)", gap = *t as i128 - *previous as i128)]
    GapTooLong {
        index: u64,
        t: i64,
        previous: i64,
        max_gap: i64,
        format: &'static str,
    },
    #[error("event {index}: {field} = {value} does not fit the {format} format (max {max})")]
    FieldTooLarge {
        index: u64,
        field: &'static str,
        value: u64,
        max: u64,
        format: &'static str,
    },
}

/// Checks that `field` = `value` of record `index` fits `format`, whose largest is `max`:
/// [`EncodeError::FieldTooLarge`] otherwise.
#[inline(always)]
pub(crate) fn check_fits(
    index: u64,
    field: &'static str,
    value: u64,
    max: u64,
    format: &'static str,
) -> Result<(), EncodeError> {
    if value > max {
        return Err(EncodeError::FieldTooLarge {
            index,
            field,
            value,
            max,
            format,
        });
    }
    Ok(())
}
