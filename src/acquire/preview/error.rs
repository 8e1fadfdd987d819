//! Why the preview could not start: what the stream's manifest and calibration imply, the
//! pipeline's threads, or the page's server. (A frame that fails while the preview runs is
//! counted and shown on the page, not an error; a bad request is a [`super::ParamError`].)
use std::net::SocketAddr;

use crate::acquire::calibrate::CalibrationFileError;
use crate::acquire::sequence_setup::SetupError;
use crate::correct::CorrectError;

/// An error of [`super::stream_info`], [`super::load_calibration`], [`super::start_pipeline`]
/// and [`super::start_server`].
#[derive(Debug, thiserror::Error)]
pub enum PreviewError {
    #[error(
        "frame_sensor.readout_us is missing: a rolling shutter's readout is needed to correct it"
    )]
    NoReadout,
    /// The sensors cannot be aligned.
    #[error(
        "the event → frame alignment (give --calibration FILE for sensors of different sizes)"
    )]
    Alignment(#[source] SetupError),
    /// The event model of a rolling shutter's correction is unknown.
    #[error(transparent)]
    Setup(#[from] SetupError),
    /// The calibration file cannot be used (the error names it).
    #[error(transparent)]
    Calibration(#[from] CalibrationFileError),
    /// The correction options are invalid (the error names the option).
    #[error(transparent)]
    Correct(#[from] CorrectError),
    #[error("starting the {what}")]
    Start {
        what: &'static str,
        #[source]
        source: std::io::Error,
    },
    #[error("--listen {listen}: cannot bind")]
    Bind {
        listen: SocketAddr,
        #[source]
        source: std::io::Error,
    },
}
