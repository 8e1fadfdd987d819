//! The global-shutter frame camera: settings, and frames lent from a buffer pool.
use std::time::Duration;

use super::{Acquisition, DeviceError, ImageError, ImageLayout, ImageView, PixelFormat};
use super::{FrameTriggerInput, PooledBuffer, StrobeOutput};

/// Facts about a frame camera, fixed while it is open.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FrameCameraInfo {
    /// A name for messages.
    pub name: String,
    pub model: String,
    pub serial: String,
    /// Full sensor size, pixels.
    pub width: u32,
    pub height: u32,
    pub pixel_formats: Vec<PixelFormat>,
    /// Ticks of the device timestamp per second (GenICam `GevTimestampTickFrequency`; 1e9 for
    /// U3V and most GigE cameras, whose timestamps are ns).
    pub timestamp_hz: u64,
}

/// What a recorder sets on a frame camera. Exposure is fixed (ExposureAuto off): trigger sync
/// relies on a constant exposure length.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameSettings {
    pub exposure_us: f64,
    pub frame_rate_hz: f64,
    pub pixel_format: PixelFormat,
}

/// Metadata of one frame as the camera reported it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FrameInfo {
    /// The camera's frame id (ChunkFrameID / the stream's block id). Gaps mean lost frames;
    /// some cameras wrap it (Aravis's fake camera goes 65535 → 1).
    pub id: u64,
    /// Exposure start on the camera's own clock, ns (ChunkTimestamp / the U3V leader).
    pub device_ns: i64,
    /// Host time at which the frame completed, ns.
    pub host_ns: i64,
    pub layout: ImageLayout,
    /// Frames the device or host knows were lost since the previous delivered frame (missing
    /// frames, no free buffer).
    pub lost_before: u64,
}

/// A frame with pixels lent by the camera's buffer pool: drop it to give the buffer back.
#[derive(Debug)]
pub struct Frame {
    pub info: FrameInfo,
    pub pixels: PooledBuffer,
}

impl Frame {
    /// The pixels, checked against the frame's layout.
    pub fn image(&self) -> Result<ImageView<'_>, ImageError> {
        ImageView::new(self.info.layout, &self.pixels)
    }
}

/// Counters of a frame stream since the camera was opened (they mirror Aravis's stream
/// statistics: completed buffers, missing frames, underruns).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FrameStats {
    pub frames: u64,
    pub bytes: u64,
    /// Frames the camera never delivered (gaps in the frame ids it reported).
    pub frames_lost: u64,
    /// Frames dropped on the host because every pool buffer was lent out.
    pub frames_lost_no_buffer: u64,
    /// `next_frame` calls that timed out.
    pub timeouts: u64,
    pub first_host_ns: Option<i64>,
    pub last_host_ns: Option<i64>,
}

impl FrameStats {
    pub fn count_frame(&mut self, host_ns: i64, bytes: usize) {
        self.frames += 1;
        self.bytes += bytes as u64;
        self.first_host_ns.get_or_insert(host_ns);
        self.last_host_ns = Some(host_ns);
    }

    /// Mean frame rate between the first and last frame, frames per second.
    pub fn frame_rate(&self) -> Option<f64> {
        let span = self.last_host_ns? - self.first_host_ns?;
        (span > 0 && self.frames > 1).then(|| (self.frames - 1) as f64 / (span as f64 * 1e-9))
    }
}

/// A frame camera (Aravis U3V/GigE, V4L2, mocks).
///
/// Frames come from a fixed pool of buffers (Aravis pushes buffers back to its stream; a copy
/// driver uses [`super::BufferPool`]): a consumer that keeps frames starves the camera, which
/// then counts [`FrameStats::frames_lost_no_buffer`].
pub trait FrameCamera: Acquisition + Send {
    fn info(&self) -> &FrameCameraInfo;

    /// Applies `settings`; values out of the camera's range are refused with
    /// [`DeviceError::InvalidSetting`] naming the setting and value.
    fn configure(&mut self, settings: &FrameSettings) -> Result<(), DeviceError>;

    /// The settings in force.
    fn settings(&self) -> FrameSettings;

    /// Size and format of the frames it delivers with the settings in force. The default is the
    /// full sensor; cameras with a region of interest say what it is.
    fn frame_layout(&self) -> ImageLayout {
        let info = self.info();
        ImageLayout::new(info.width, info.height, self.settings().pixel_format)
    }

    /// The next frame, waiting at most `timeout` ([`DeviceError::Timeout`]).
    fn next_frame(&mut self, timeout: Duration) -> Result<Frame, DeviceError>;

    fn stats(&self) -> FrameStats;

    /// The strobe output, if the camera has one.
    fn strobe_output(&mut self) -> Option<&mut dyn StrobeOutput> {
        None
    }

    /// Frame-start triggering, if the camera can be triggered.
    fn frame_trigger_input(&mut self) -> Option<&mut dyn FrameTriggerInput> {
        None
    }
}

impl<T: FrameCamera + ?Sized> FrameCamera for Box<T> {
    fn info(&self) -> &FrameCameraInfo {
        (**self).info()
    }
    fn configure(&mut self, settings: &FrameSettings) -> Result<(), DeviceError> {
        (**self).configure(settings)
    }
    fn settings(&self) -> FrameSettings {
        (**self).settings()
    }
    fn frame_layout(&self) -> ImageLayout {
        (**self).frame_layout()
    }
    fn next_frame(&mut self, timeout: Duration) -> Result<Frame, DeviceError> {
        (**self).next_frame(timeout)
    }
    fn stats(&self) -> FrameStats {
        (**self).stats()
    }
    fn strobe_output(&mut self) -> Option<&mut dyn StrobeOutput> {
        (**self).strobe_output()
    }
    fn frame_trigger_input(&mut self) -> Option<&mut dyn FrameTriggerInput> {
        (**self).frame_trigger_input()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_rate_counts_intervals() {
        let mut s = FrameStats::default();
        for i in 0..5 {
            s.count_frame(i * 10_000_000, 10);
        }
        assert_eq!(s.frame_rate(), Some(100.0));
        assert_eq!(s.bytes, 50);
    }
}
