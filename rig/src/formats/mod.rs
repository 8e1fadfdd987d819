//! Event file formats and streaming codecs. Each format is a folder with the same shape
//! (`decoder.rs`/`encoder.rs` for streams, `reader.rs`/`writer.rs` for record files), so learning
//! one teaches all.
mod carry;
pub mod common;
pub mod csv;
pub mod dat;
pub mod date;
pub mod error;
pub mod evt2;
pub mod evt21;
pub mod evt3;
pub mod file;
#[cfg(feature = "hdf5")]
pub mod hdf5;
pub mod raw_header;
mod read_state;
mod record_file;
mod stream_decoder;
mod stream_encoder;
mod vector;

pub use common::{
    DecodeStats, EncodeError, EventFormat, Restatement, ResyncPoint, StreamDecoder, StreamEncoder,
    TimePolicy, UnknownFormat,
};
pub use error::FormatError;
pub use stream_decoder::stream_decoder;
pub use stream_encoder::stream_encoder;
