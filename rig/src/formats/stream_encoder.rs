//! The one place a stream format becomes its encoder (the `.raw` writer, the format tests and
//! the decoding benchmark ask here), as [`stream_decoder`](super::stream_decoder) is for
//! decoders.
use super::evt2::Evt2Encoder;
use super::evt21::Evt21Encoder;
use super::evt3::Evt3Encoder;
use super::{EventFormat, StreamEncoder};

/// A fresh encoder of `format`; `None` for the record formats (DAT, CSV, HDF5), which have
/// writers of their own, not stream encoders.
pub fn stream_encoder(format: EventFormat) -> Option<Box<dyn StreamEncoder>> {
    Some(match format {
        EventFormat::Evt3 => Box::new(Evt3Encoder::new()),
        EventFormat::Evt2 => Box::new(Evt2Encoder::new()),
        EventFormat::Evt21 { legacy } => Box::new(Evt21Encoder::new(legacy)),
        EventFormat::Dat | EventFormat::Csv | EventFormat::Hdf5 => return None,
    })
}
