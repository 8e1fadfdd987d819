//! Why a recording, a replay or a sequence's description could not be made. Failures while
//! recording are not errors: they end the recording early and are its report's `error` (the
//! sequence stays readable); these are the failures before anything could start, or after.
use std::path::PathBuf;

use evshutter_rig::device::DeviceError;
use evshutter_rig::formats::{EventFormat, FormatError};

/// An error of the recorder's functions ([`super::record`], [`super::stream_live`],
/// [`super::replay_sequence`], [`super::sequence_info`]).
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The camera delivers packets the recorder has no decoder for.
    #[error("{device}: cannot record a {format} stream")]
    NoDecoder { device: String, format: EventFormat },
    /// The new sequence's folder could not be created (exists, not empty, not writable).
    #[error("creating the sequence {}", out.display())]
    Create {
        out: PathBuf,
        #[source]
        source: Box<FormatError>,
    },
    /// A sequence to describe could not be opened.
    #[error("opening {}", dir.display())]
    Open {
        dir: PathBuf,
        #[source]
        source: Box<FormatError>,
    },
    /// A sequence to replay could not be opened by the mock devices.
    #[error(transparent)]
    Replay(#[from] crate::acquire::devices::ReplayOpenError),
    /// A device refused to start (the error names it).
    #[error(transparent)]
    Device(#[from] DeviceError),
    /// Finishing the sequence failed (the error names the file).
    #[error(transparent)]
    Format(#[from] FormatError),
    /// One of the pipeline's threads panicked (a bug: the message is in the log).
    #[error("the {thread} thread panicked")]
    Panicked { thread: &'static str },
}
