//! The one place a stream format becomes its encoder (the `.raw` writer, the format tests and
//! the decoding benchmark all ask here), as [`stream_decoder`](super::stream_decoder) is for
//! decoders.
use super::evt2::Evt2Encoder;
use super::evt21::Evt21Encoder;
use super::evt3::Evt3Encoder;
use super::{EncodeError, EventFormat};
use crate::events::{EventSlice, TriggerEvent};

/// The encoder of one stream format. An enum rather than a trait object: the writer keeps one
/// per file, and EVT 3.0's own controls (`force_resync`, `continue_at`) stay reachable.
#[derive(Debug)]
pub enum StreamEncoder {
    Evt3(Evt3Encoder),
    Evt2(Evt2Encoder),
    Evt21(Evt21Encoder),
}

impl StreamEncoder {
    /// A fresh encoder of `format`; `None` for the record formats (DAT, CSV, HDF5), which
    /// have writers of their own, not stream encoders.
    pub fn for_format(format: EventFormat) -> Option<Self> {
        Some(match format {
            EventFormat::Evt3 => Self::Evt3(Evt3Encoder::new()),
            EventFormat::Evt2 => Self::Evt2(Evt2Encoder::new()),
            EventFormat::Evt21 { legacy } => Self::Evt21(Evt21Encoder::new(legacy)),
            EventFormat::Dat | EventFormat::Csv | EventFormat::Hdf5 => return None,
        })
    }

    /// Encodes `events` and `triggers` (each sorted by time, and after everything encoded
    /// before), appending the words to `out`.
    pub fn encode(
        &mut self,
        events: EventSlice<'_>,
        triggers: &[TriggerEvent],
        out: &mut Vec<u8>,
    ) -> Result<(), EncodeError> {
        match self {
            Self::Evt3(e) => e.encode(events, triggers, out),
            Self::Evt2(e) => e.encode(events, triggers, out),
            Self::Evt21(e) => e.encode(events, triggers, out),
        }
    }

    /// The absolute time of the stream's time 0 (`None` before the first time encoded); a
    /// reader adds it to every time.
    pub fn time_base_us(&self) -> Option<i64> {
        match self {
            Self::Evt3(e) => e.time_base_us(),
            Self::Evt2(e) => e.time_base_us(),
            Self::Evt21(e) => e.time_base_us(),
        }
    }
}
