//! [`V4l2Camera`]: a V4L2 buffer queue seen as a [`FrameCamera`].
use std::path::PathBuf;
use std::time::Duration;

use super::source::{BufferMeta, BufferSource, NegotiatedFormat};
use super::timestamps::{
    frame_times_us, is_monotonic, realtime_minus_monotonic_ns, SequenceTracker, BUF_FLAG_ERROR,
};
use crate::device::{
    Acquisition, BufferPool, DeviceError, Frame, FrameCamera, FrameCameraInfo, FrameInfo,
    FrameSettings, FrameStats, ImageLayout, PixelFormat,
};
use crate::pixels::{convert, CameraFormat, ConvertError, PackedLayout};

/// How to open a V4L2 camera.
#[derive(Clone, Debug, PartialEq)]
pub struct V4l2Config {
    /// The device node (`/dev/video0`).
    pub path: PathBuf,
    /// What to ask the driver for: YUYV, MJPEG or GREY (Mono8).
    pub format: CameraFormat,
    /// What the sequence stores (one of `format.storable()`).
    pub store: PixelFormat,
    pub width: u32,
    pub height: u32,
    /// First-row to last-row mid-exposure, µs (0 for a global shutter). V4L2 does not report
    /// it, so it comes from the rig description.
    pub readout_us: i64,
    /// Driver buffers (MMAP) and, as many again, frames the consumer may hold.
    pub buffers: usize,
}

/// A V4L2 camera over any [`BufferSource`] (the live MMAP queue, or recorded buffers).
pub struct V4l2Camera<S> {
    source: S,
    info: FrameCameraInfo,
    negotiated: NegotiatedFormat,
    layout: ImageLayout,
    readout_us: i64,
    settings: FrameSettings,
    pool: BufferPool,
    sequences: SequenceTracker,
    lost_since_delivery: u64,
    corrupt: u64,
    running: bool,
    stats: FrameStats,
}

impl<S> std::fmt::Debug for V4l2Camera<S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("V4l2Camera")
            .field("info", &self.info)
            .field("negotiated", &self.negotiated)
            .field("stats", &self.stats)
            .finish()
    }
}

impl<S: BufferSource> V4l2Camera<S> {
    /// A camera reading `source`, storing `store` frames; `readout_us` as in [`V4l2Config`].
    pub fn new(
        source: S,
        store: PixelFormat,
        readout_us: i64,
        buffers: usize,
    ) -> Result<Self, DeviceError> {
        let n = source.format();
        let name = source.name().to_string();
        if !n.format.storable().contains(&store) {
            return Err(DeviceError::invalid_setting(
                &name,
                "store",
                store,
                format!("{} frames cannot be stored as {store}", n.format),
            ));
        }
        if readout_us < 0 {
            return Err(DeviceError::invalid_setting(
                &name,
                "readout_us",
                readout_us,
                "must be ≥ 0",
            ));
        }
        let layout = ImageLayout::new(n.width, n.height, store);
        let bytes = layout
            .byte_len()
            .map_err(|e| DeviceError::invalid_setting(&name, "size", layout, e.to_string()))?;
        Ok(Self {
            info: FrameCameraInfo {
                name,
                model: format!("V4L2 camera ({})", n.format),
                serial: String::new(),
                width: n.width,
                height: n.height,
                pixel_formats: n.format.storable().to_vec(),
                timestamp_hz: 1_000_000_000,
            },
            settings: FrameSettings {
                exposure_us: 0.0,
                frame_rate_hz: 0.0,
                pixel_format: store,
            },
            negotiated: n,
            layout,
            readout_us,
            pool: BufferPool::new(buffers.max(2), bytes),
            sequences: SequenceTracker::default(),
            lost_since_delivery: 0,
            corrupt: 0,
            running: false,
            stats: FrameStats::default(),
            source,
        })
    }

    /// Frames the driver flagged as damaged or that did not convert (a truncated MJPEG frame);
    /// they are also counted in [`FrameStats::frames_lost`].
    pub fn corrupt_frames(&self) -> u64 {
        self.corrupt
    }

    pub fn negotiated(&self) -> NegotiatedFormat {
        self.negotiated
    }

    pub fn source(&self) -> &S {
        &self.source
    }

    fn packed_layout(&self) -> PackedLayout {
        let n = self.negotiated;
        PackedLayout {
            width: n.width,
            height: n.height,
            stride: n.stride,
        }
    }
}

#[cfg(all(feature = "v4l", target_os = "linux"))]
impl V4l2Camera<super::V4l2Device> {
    /// Opens the device, negotiates the format and size, and maps its buffers.
    pub fn open(config: &V4l2Config) -> Result<Self, DeviceError> {
        let device = super::V4l2Device::open(
            &config.path,
            config.format,
            config.width,
            config.height,
            config.buffers,
        )?;
        Self::new(device, config.store, config.readout_us, config.buffers)
    }
}

impl<S: BufferSource> Acquisition for V4l2Camera<S> {
    fn start(&mut self) -> Result<(), DeviceError> {
        self.source.start()?;
        self.running = true;
        Ok(())
    }

    fn stop(&mut self) -> Result<(), DeviceError> {
        self.running = false;
        self.source.stop()
    }

    fn is_running(&self) -> bool {
        self.running
    }
}

/// What one dequeued buffer became.
enum Outcome {
    Frame(Frame),
    /// Damaged or unconvertible: counted, skipped.
    Corrupt,
    /// No pool buffer free: counted, skipped.
    NoBuffer,
    Failed(ConvertError),
}

impl<S: BufferSource> FrameCamera for V4l2Camera<S> {
    fn info(&self) -> &FrameCameraInfo {
        &self.info
    }

    fn configure(&mut self, settings: &FrameSettings) -> Result<(), DeviceError> {
        if self.running {
            return Err(DeviceError::InvalidState {
                device: self.info.name.clone(),
                action: "configure",
                state: "streaming",
            });
        }
        if settings.pixel_format != self.layout.format {
            return Err(DeviceError::invalid_setting(
                &self.info.name,
                "pixel_format",
                settings.pixel_format,
                format!("the camera was opened to store {}", self.layout.format),
            ));
        }
        let (exposure_us, frame_rate_hz) = self
            .source
            .configure(settings.exposure_us, settings.frame_rate_hz)?;
        self.settings = FrameSettings {
            exposure_us,
            frame_rate_hz,
            pixel_format: settings.pixel_format,
        };
        Ok(())
    }

    fn settings(&self) -> FrameSettings {
        self.settings
    }

    fn frame_layout(&self) -> ImageLayout {
        self.layout
    }

    fn next_frame(&mut self, timeout: Duration) -> Result<Frame, DeviceError> {
        if !self.running {
            return Err(DeviceError::InvalidState {
                device: self.info.name.clone(),
                action: "read frames",
                state: "stopped",
            });
        }
        let deadline = std::time::Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(std::time::Instant::now());
            let mut outcome = None;
            let packed = self.packed_layout();
            let (format, store) = (self.negotiated.format, self.layout.format);
            let (exposure, readout) = (self.settings.exposure_us, self.readout_us);
            let (pool, layout) = (&self.pool, self.layout);
            let sequences = &mut self.sequences;
            let mut lost_gap = 0;
            let mut foreign_clock = None;
            let result = self
                .source
                .next_buffer(left, &mut |meta: &BufferMeta, bytes| {
                    let (id, lost) = sequences.next(meta.sequence);
                    lost_gap = lost;
                    if meta.flags & BUF_FLAG_ERROR != 0 {
                        outcome = Some(Outcome::Corrupt);
                        return;
                    }
                    if !is_monotonic(meta.flags) {
                        foreign_clock = Some(meta.flags);
                        return;
                    }
                    let Some(mut buf) = pool.take() else {
                        outcome = Some(Outcome::NoBuffer);
                        return;
                    };
                    match convert(bytes, format, packed, store, buf.as_mut_vec()) {
                        Ok(()) => {}
                        // A damaged frame (a truncated MJPEG, a short buffer): skip and count it.
                        Err(
                            ConvertError::Short { .. }
                            | ConvertError::Jpeg(_)
                            | ConvertError::JpegSize { .. },
                        ) => {
                            outcome = Some(Outcome::Corrupt);
                            return;
                        }
                        // The negotiated format itself does not convert: every frame would fail.
                        Err(e) => {
                            outcome = Some(Outcome::Failed(e));
                            return;
                        }
                    }
                    let (start_us, end_us) =
                        frame_times_us(meta.timestamp_us, meta.flags, exposure, readout);
                    let info = FrameInfo {
                        id,
                        device_ns: start_us * 1_000,
                        host_ns: end_us * 1_000 + realtime_minus_monotonic_ns(),
                        layout,
                        lost_before: 0,
                    };
                    outcome = Some(Outcome::Frame(Frame { info, pixels: buf }));
                });
            match result {
                Ok(()) => {}
                Err(DeviceError::Timeout { .. }) => {
                    self.stats.timeouts += 1;
                    return Err(DeviceError::Timeout {
                        device: self.info.name.clone(),
                        waited: timeout,
                    });
                }
                Err(e) => return Err(e),
            }
            if let Some(flags) = foreign_clock {
                return Err(DeviceError::Unsupported {
                    device: self.info.name.clone(),
                    what: format!(
                        "buffer timestamps that are not CLOCK_MONOTONIC (flags {flags:#x})"
                    ),
                });
            }
            self.stats.frames_lost += lost_gap;
            self.lost_since_delivery += lost_gap;
            match outcome {
                Some(Outcome::Frame(mut frame)) => {
                    frame.info.lost_before = std::mem::take(&mut self.lost_since_delivery);
                    self.stats
                        .count_frame(frame.info.host_ns, frame.pixels.len());
                    return Ok(frame);
                }
                Some(Outcome::Corrupt) => {
                    self.corrupt += 1;
                    self.stats.frames_lost += 1;
                    self.lost_since_delivery += 1;
                }
                Some(Outcome::NoBuffer) => {
                    self.stats.frames_lost_no_buffer += 1;
                    self.lost_since_delivery += 1;
                }
                Some(Outcome::Failed(e)) => {
                    return Err(DeviceError::invalid_setting(
                        &self.info.name,
                        "format",
                        format!(
                            "{} {}x{}",
                            self.negotiated.format, self.negotiated.width, self.negotiated.height
                        ),
                        e.to_string(),
                    ))
                }
                None => {}
            }
        }
    }

    fn stats(&self) -> FrameStats {
        self.stats
    }
}
