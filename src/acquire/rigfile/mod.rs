//! The rig description (`rig.toml`): which cameras a rig has, how the GS camera's strobe is
//! wired to the event camera's trigger-in, the exposure, frame rate and readout, and where the
//! recording goes. `evshutter capture` turns one into a synchronised sequence; `docs/rig.md`
//! documents every key with a Blackfly S + EVK4 beamsplitter example.
//!
//! Parsing reports every mistake at once, each naming its dotted key and what was expected
//! ([`RigFileError::Invalid`]). Settings that only make sense together (exposure and frame
//! rate, a rolling shutter and its readout, a strobe and a camera that has one) are checked
//! together, so a description that parses is one the devices can be asked for.
mod error;
mod parse;
mod section;

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

use evshutter_rig::device::{FrameTrigger, PixelFormat, StrobeSettings};
use evshutter_rig::pixels::CameraFormat;
use evshutter_rig::sequence::PngCompression;

pub use error::{Problem, RigFileError};

/// Event-camera drivers a description may name (`event_camera.device = "evk4:SERIAL"`).
/// `mock` replays a recorded sequence (`evshutter capture --mock SEQ`).
pub const EVENT_DRIVERS: &[&str] = &["evk4", "mock"];

/// IMX636 (EVK4) bias names, as offsets from the factory values.
pub const IMX636_BIASES: &[&str] = &["diff_on", "diff_off", "fo", "hpf", "refr", "diff"];

/// A whole rig.
#[derive(Clone, Debug, PartialEq)]
pub struct RigDescription {
    /// `[rig] name`: a short name for the manifest.
    pub name: String,
    pub description: String,
    pub event_camera: EventCameraSpec,
    pub frame_camera: FrameCameraSpec,
    /// How the strobe reaches the event camera; `None` for a rig without the wire (sync then
    /// comes from scene activity, `evshutter calibrate`).
    pub trigger: Option<TriggerWiring>,
    pub output: OutputOptions,
    /// The file the description was read from (the `origin` of [`RigDescription::parse`]):
    /// errors about its devices and settings name it.
    pub path: PathBuf,
}

/// Which event camera, and what to set on it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct EventCameraSpec {
    /// One of [`EVENT_DRIVERS`].
    pub driver: String,
    /// A serial number to pick one camera of several (`device = "evk4:00050423"`).
    pub serial: Option<String>,
    /// Bias offsets by name.
    pub biases: BTreeMap<String, i32>,
    /// Event-rate controller limit, events per second.
    pub event_rate_limit: Option<u64>,
    /// Bias offsets checked against the allowed instead of the recommended range (OpenEB's
    /// `biases_range_check_bypass`).
    pub bias_range_check_bypass: bool,
}

/// How the frame camera is reached.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrameBackend {
    /// GenICam camera (USB3 Vision or GigE Vision) through Aravis.
    Aravis,
    /// A V4L2 device (UVC webcams and other rolling-shutter cameras).
    V4l2,
    /// The frames of a recorded sequence (`evshutter capture --mock SEQ`).
    Mock,
}

impl FrameBackend {
    pub const NAMES: [&'static str; 3] = ["aravis", "v4l2", "mock"];

    pub fn name(self) -> &'static str {
        match self {
            Self::Aravis => "aravis",
            Self::V4l2 => "v4l2",
            Self::Mock => "mock",
        }
    }
}

impl fmt::Display for FrameBackend {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The shutter of the frame camera.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Shutter {
    Global,
    /// Rows are exposed one after another; `readout_us` is the time between the mid-exposures
    /// of the first and the last row (the manifest's `readout_us`).
    Rolling {
        readout_us: i64,
    },
}

/// A region of interest on the sensor, pixels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Region {
    pub offset_x: u32,
    pub offset_y: u32,
    /// `None`: the full sensor width (less the offset).
    pub width: Option<u32>,
    pub height: Option<u32>,
}

/// The frame camera and its settings.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameCameraSpec {
    pub backend: FrameBackend,
    /// Aravis: the device id (`FLIR-1E10012345678`) or a GigE address; V4L2: the device path
    /// (`/dev/video0`). `None` for a mock, or to take the only Aravis camera there is.
    pub id: Option<String>,
    /// What the camera sends.
    pub pixel_format: CameraFormat,
    /// What the sequence stores (see [`CameraFormat::storable`]).
    pub store: PixelFormat,
    pub exposure_us: f64,
    pub frame_rate_hz: f64,
    /// Analog gain, dB (`None`: leave as it is; auto gain is always switched off).
    pub gain_db: Option<f64>,
    pub region: Region,
    pub shutter: Shutter,
    /// Buffers between the camera and the recorder.
    pub buffers: usize,
}

impl FrameCameraSpec {
    /// The frame period, µs.
    pub fn period_us(&self) -> f64 {
        1e6 / self.frame_rate_hz
    }
}

/// GenICam `TriggerActivation` values.
pub const TRIGGER_ACTIVATIONS: &[&str] = &[
    "RisingEdge",
    "FallingEdge",
    "AnyEdge",
    "LevelHigh",
    "LevelLow",
];

/// The strobe wire between the frame camera and the event camera's trigger-in.
#[derive(Clone, Debug, PartialEq)]
pub struct TriggerWiring {
    /// The frame camera's output (line, source, inverter).
    pub strobe: StrobeSettings,
    /// The event camera's trigger-in channel the wire ends at.
    pub event_channel: u8,
    /// As the event camera sees it: the exposure starts on a falling edge.
    pub active_low: bool,
    /// Propagation delays of the start and end edges, µs (opto outputs are slow and
    /// asymmetric; the non-isolated GPIO is about 1 µs).
    pub start_delay_us: i64,
    pub end_delay_us: i64,
    pub frame_start: FrameTrigger,
}

/// Where and how the sequence is written.
#[derive(Clone, Debug, PartialEq)]
pub struct OutputOptions {
    /// fdatasync as the recording goes (survives a power cut), or only hand writes to the OS.
    pub fsync: bool,
    /// Store the four SHA3 event digests in the manifest.
    pub digests: bool,
    pub png_compression: PngCompression,
    /// Default recording length when `--duration` is not given, s.
    pub duration_s: Option<f64>,
}

impl Default for OutputOptions {
    fn default() -> Self {
        Self {
            fsync: true,
            digests: false,
            png_compression: PngCompression::Fast,
            duration_s: None,
        }
    }
}

impl RigDescription {
    /// Reads and checks `path`.
    pub fn load(path: &Path) -> Result<Self, RigFileError> {
        let text = std::fs::read_to_string(path).map_err(|error| RigFileError::Io {
            path: path.to_path_buf(),
            error,
        })?;
        Self::parse(&text, path)
    }

    /// Checks a description held in memory; `origin` names it in errors.
    pub fn parse(text: &str, origin: &Path) -> Result<Self, RigFileError> {
        let table: toml::Table =
            text.parse()
                .map_err(|e: toml::de::Error| RigFileError::Syntax {
                    path: origin.to_path_buf(),
                    message: e.to_string().trim_end().to_string(),
                })?;
        parse::rig(&table, origin).map_err(|problems| RigFileError::Invalid {
            path: origin.to_path_buf(),
            problems,
        })
    }
}

#[cfg(test)]
mod tests;
