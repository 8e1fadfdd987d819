//! Why devices could not be named or opened. The driver's own error (a [`DeviceError`] or the
//! [`FormatError`] of a replayed file) is kept as the `source()`, so the printed chain says
//! what the driver said; beside other fields it is boxed, which keeps every `Result` small.
use std::path::{Path, PathBuf};

use evshutter_rig::device::DeviceError;
use evshutter_rig::formats::FormatError;

use crate::acquire::errors::Origin;

/// A recorded sequence the mock devices cannot replay (missing, not a sequence, broken).
#[derive(Debug, thiserror::Error)]
#[error("replaying {}", dir.display())]
pub struct ReplayOpenError {
    pub dir: PathBuf,
    #[source]
    pub source: Box<DeviceError>,
}

/// A device that could not be named or opened; errors about a rig description's cameras name
/// its file and key.
#[derive(Debug, thiserror::Error)]
pub enum DevicesError {
    /// A recorded sequence cannot be replayed (missing, not a sequence, broken).
    #[error(transparent)]
    Replay(#[from] ReplayOpenError),
    /// A raw stream or its packet list cannot be read (the error names the file).
    #[error(transparent)]
    Stream(#[from] FormatError),
    /// The file an emulated camera streams cannot be read.
    #[error("loading the emulated camera's {}", file.display())]
    Emulated {
        file: PathBuf,
        #[source]
        source: Box<FormatError>,
    },
    /// A driver failed to open its camera, or a mock its source (the error names the device).
    #[error(transparent)]
    Device(#[from] DeviceError),
    /// A replay speed that is neither 0 nor a positive factor.
    #[error("--speed {speed}: must be 0 (as fast as possible) or a positive factor")]
    Speed { speed: f64 },
    /// An `--event-camera` that names no known camera.
    #[error("--event-camera {name}: expected usb, usb:SERIAL or emulated:FILE")]
    EventCameraName { name: String },
    /// [`super::DeviceSpec::Rig`] opened without the description that names the cameras.
    #[error(
        "the rig's cameras are named by a rig description: open them for one (--rig RIG.toml)"
    )]
    NoRig,
    /// Devices without a frame camera standing in for a rig that has one.
    #[error("{devices} has no frames, but the rig description {} has a [frame_camera]", rig.display())]
    NoFrames { devices: String, rig: PathBuf },
    /// The event camera `event_camera.device` names did not open.
    #[error("{at}event_camera.device = \"{device}\" ({backend} USB backend)")]
    EventCamera {
        at: Origin,
        device: String,
        backend: String,
        #[source]
        source: Box<DeviceError>,
    },
    /// `event_camera.device` or `frame_camera.backend` is `mock`, but no sequence was given.
    #[error("{at}{key} = \"mock\": give the sequence to replay with --mock SEQ")]
    MockInRig { at: Origin, key: &'static str },
    /// An event-camera driver this build does not know.
    #[error("{at}event_camera.device = {driver:?}: unknown driver (known: {known})")]
    UnknownDriver {
        at: Origin,
        driver: String,
        known: String,
    },
    /// The frame camera `frame_camera` describes did not open.
    #[error("{at}frame_camera ({backend})")]
    FrameCamera {
        at: Origin,
        backend: &'static str,
        #[source]
        source: Box<DeviceError>,
    },
    /// A frame-camera backend left out of this build.
    #[error(
        "{at}frame_camera.backend = \"{backend}\": this evshutter was built without {name} ({how})"
    )]
    NotBuilt {
        at: Origin,
        backend: &'static str,
        name: &'static str,
        how: &'static str,
    },
}

impl DevicesError {
    /// This error, naming the rig description `path` where it is about one of its keys.
    pub fn in_file(mut self, path: &Path) -> Self {
        match &mut self {
            Self::EventCamera { at, .. }
            | Self::MockInRig { at, .. }
            | Self::UnknownDriver { at, .. }
            | Self::FrameCamera { at, .. }
            | Self::NotBuilt { at, .. } => *at = Origin::file(path),
            _ => {}
        }
        self
    }
}
