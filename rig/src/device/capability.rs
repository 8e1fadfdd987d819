//! Capabilities a device has or lacks, each a small trait (OpenEB's "facilities"): a device
//! hands one out from an accessor that returns `None` when it lacks it, instead of one large
//! interface whose methods fail at run time.
use super::DeviceError;

/// Starting and stopping the data stream, shared by both camera kinds.
pub trait Acquisition {
    /// Starts streaming. Data that arrives later is delivered by the camera's `next_*` call.
    fn start(&mut self) -> Result<(), DeviceError>;
    /// Stops streaming; data already delivered by the transport may still be read.
    fn stop(&mut self) -> Result<(), DeviceError>;
    fn is_running(&self) -> bool;
}

/// One external trigger input of an event camera.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TriggerChannel {
    /// The id the stream carries (EVT 3.0: 4 bits). IMX636 / Gen4.1: Main = 0; Gen3.1: Main = 0,
    /// Loopback = 6.
    pub id: u8,
    /// What the board calls it ("main", "loopback").
    pub name: String,
}

/// Trigger-in: edges on an input line become trigger events on the event clock. Real cameras
/// start with it disabled (a classic cause of "no trigger events"), so a recorder enables the
/// strobe channel explicitly.
pub trait TriggerInput {
    fn channels(&self) -> &[TriggerChannel];
    /// Fails with [`DeviceError::InvalidSetting`] for a channel the device does not have.
    fn set_enabled(&mut self, channel: u8, enabled: bool) -> Result<(), DeviceError>;
    fn is_enabled(&self, channel: u8) -> bool;
}

/// What drives a frame camera's strobe line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum StrobeSource {
    /// High for the whole exposure (GenICam `LineSource = ExposureActive`): the event camera
    /// then sees exposure start and end as two edges.
    ExposureActive,
    /// A fixed-width pulse at exposure start (a counter/timer output).
    ExposureStartPulse { width_us: u32 },
}

/// The strobe output of a frame camera.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct StrobeSettings {
    /// The output line (GenICam `LineSelector`, e.g. "Line2").
    pub line: String,
    pub source: StrobeSource,
    /// The line is inverted (GenICam `LineInverter`).
    pub inverted: bool,
}

/// Strobe output of a frame camera: how the exposure reaches the event camera's trigger-in.
pub trait StrobeOutput {
    /// Output lines that can carry the strobe.
    fn lines(&self) -> Vec<String>;
    fn set_strobe(&mut self, settings: Option<&StrobeSettings>) -> Result<(), DeviceError>;
    fn strobe(&self) -> Option<StrobeSettings>;
}

/// What starts a frame camera's exposures.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum FrameTrigger {
    /// The camera's own frame rate (the usual master mode: the GS camera clocks the rig).
    FreeRun,
    /// One frame per [`FrameTriggerInput::software_trigger`] call.
    Software,
    /// An input line (GenICam `TriggerSource`, e.g. `Line3`) with its `TriggerActivation`
    /// (`RisingEdge`, `FallingEdge`, `AnyEdge`, `LevelHigh`, `LevelLow`).
    Line { line: String, activation: String },
}

/// Frame-start triggering of a frame camera (GenICam `TriggerSelector = FrameStart`).
pub trait FrameTriggerInput {
    /// Fails with [`DeviceError::InvalidSetting`] for a line or activation the camera lacks.
    fn set_frame_trigger(&mut self, trigger: &FrameTrigger) -> Result<(), DeviceError>;
    fn frame_trigger(&self) -> FrameTrigger;
    /// Starts one exposure (in [`FrameTrigger::Software`] mode).
    fn software_trigger(&mut self) -> Result<(), DeviceError>;
}
