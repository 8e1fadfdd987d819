//! The transport seam: where V4L2 buffers come from.
use std::time::Duration;

use crate::device::DeviceError;
use crate::pixels::CameraFormat;

/// The format the driver agreed to (it may round the size or pad rows).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NegotiatedFormat {
    pub format: CameraFormat,
    pub width: u32,
    pub height: u32,
    /// Bytes per row (`bytesperline`); 0 for compressed formats.
    pub stride: usize,
}

/// What the driver says about one dequeued buffer (`struct v4l2_buffer`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BufferMeta {
    /// The driver's frame counter; it skips the frames the driver dropped.
    pub sequence: u32,
    /// Buffer timestamp, µs; its clock and meaning are in `flags`.
    pub timestamp_us: i64,
    /// `V4L2_BUF_FLAG_*` (timestamp clock and source, error).
    pub flags: u32,
}

/// A queue of captured buffers.
pub trait BufferSource: Send {
    /// A name for messages (the device path, or the recording).
    fn name(&self) -> &str;
    fn format(&self) -> NegotiatedFormat;
    /// Asks for an exposure (µs) and a frame rate; returns what the device set.
    fn configure(
        &mut self,
        exposure_us: f64,
        frame_rate_hz: f64,
    ) -> Result<(f64, f64), DeviceError>;
    fn start(&mut self) -> Result<(), DeviceError>;
    fn stop(&mut self) -> Result<(), DeviceError>;
    /// Waits at most `timeout` for the next buffer and lends its bytes (`bytesused` of them)
    /// to `consume`, for the call only; the buffer goes back to the driver after it (the live
    /// device hands it back at its next call).
    fn next_buffer(
        &mut self,
        timeout: Duration,
        consume: &mut dyn FnMut(&BufferMeta, &[u8]),
    ) -> Result<(), DeviceError>;
}
