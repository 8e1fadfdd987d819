//! `evshutter calibrate`: the event sensor ↔ frame camera calibration of a recorded sequence.
//!
//! - [`event_image`]: events accumulated into an image in which a chessboard can be found (a
//!   blinking board — e.g. shown on a monitor — fires only on its bright squares).
//! - [`file`]: `calibration/calibration.toml`, the result stored in the sequence, and the
//!   mapping the correction path uses.
//! - [`pipeline`]: boards in frames and in event images → the event→frame homography; trigger
//!   edges (or, unwired, scene activity) → the clock offset and drift.
//! - [`overlay`]: events drawn over a frame through the homography, for a person to check.
//! - [`camera_file`] and [`photos`]: the frame camera's intrinsics and distortion from a folder
//!   of chessboard photos (`evshutter calibrate-camera`), which `calibrate SEQ --camera` takes.
pub mod camera_file;
pub mod event_image;
pub mod file;
pub mod overlay;
pub mod photos;
pub mod pipeline;

pub use camera_file::{CameraFile, CameraFileError};
pub use file::{
    CalibrationFile, CalibrationFileError, EventToFrameCalibration, TimeCalibration,
    CALIBRATION_FILE,
};
pub use pipeline::{
    calibrate_sequence, CalibrateError, CalibrateOptions, CalibrationReport, ViewResult,
};
