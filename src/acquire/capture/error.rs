//! Why a capture could not run: its devices, the rig description's settings on them, the
//! recording, or the check of what was recorded. Setting errors name the description's file
//! and key; the device's refusal is the `source()`.
use std::path::PathBuf;

use evshutter_rig::device::DeviceError;
use evshutter_rig::formats::FormatError;

use crate::acquire::devices::DevicesError;
use crate::acquire::recorder::RecordError;

/// An error of [`super::capture`] and its steps.
#[derive(Debug, thiserror::Error)]
pub enum CaptureError {
    /// Live cameras never end on their own.
    #[error("a capture from live devices needs --duration S (or `output.duration_s`)")]
    NeedsDuration,
    /// A duration that is not a positive number of seconds.
    #[error("duration {seconds} s: must be a positive number of seconds")]
    Duration { seconds: f64 },
    /// The devices did not open.
    #[error(transparent)]
    Devices(#[from] DevicesError),
    /// A device refused a section of the description (`[event_camera]`, `[frame_camera]`).
    #[error("{}: applying {section}", rig.display())]
    Apply {
        rig: PathBuf,
        section: &'static str,
        #[source]
        source: Box<DeviceError>,
    },
    /// The description wires a trigger or strobe the device does not have.
    #[error("{}: {key}: {device} has no {what}", rig.display())]
    Missing {
        rig: PathBuf,
        key: &'static str,
        device: String,
        what: &'static str,
    },
    /// A device refused a `[trigger]` setting.
    #[error("{}: {key} = {value}", rig.display())]
    Trigger {
        rig: PathBuf,
        key: &'static str,
        value: String,
        #[source]
        source: Box<DeviceError>,
    },
    /// The recording could not start or finish.
    #[error("capturing into {}", out.display())]
    Record {
        out: PathBuf,
        #[source]
        source: Box<RecordError>,
    },
    /// The recorded sequence could not be read back for the sync check.
    #[error("reading back {}", out.display())]
    ReadBack {
        out: PathBuf,
        #[source]
        source: Box<FormatError>,
    },
}
