//! [`AravisCamera`]: one GenICam camera as a [`FrameCamera`].
use std::time::{Duration, Instant};

use aravis::prelude::*;
use aravis::{AcquisitionMode, Auto, BufferPayloadType, BufferStatus, Camera, UvUsbMode};

use super::chunks::{ChunkValues, Chunks};
use super::features::Features;
use super::frame_ids::{FrameAccounting, GVSP_BLOCK_ID_MAX};
use super::stream::{AravisStream, StreamStats};
use crate::device::{
    host_now_ns, Acquisition, BufferPool, DeviceError, Frame, FrameCamera, FrameCameraInfo,
    FrameInfo, FrameSettings, FrameStats, FrameTrigger, FrameTriggerInput, ImageLayout,
    PixelFormat, StrobeOutput, StrobeSettings,
};
use crate::pixels::{convert, CameraFormat, PackedLayout};

/// Lost frames. A real camera numbers every frame it sends (GigE block ids, USB3 Vision
/// block ids), so id gaps count the frames lost anywhere on the way — in the camera, on the
/// link, or on the host for want of a buffer — and broken buffers add their own id. The fake
/// camera numbers only the frames it fills, so there Aravis's underruns (frames with no free
/// buffer) count what the ids miss. (On GigE streams the underrun counter counts packets, not
/// frames, so it cannot serve there.)
#[derive(Clone, Copy, Debug, Default)]
struct LossCount {
    /// The camera assigns the ids (not the host-side fake).
    ids_from_camera: bool,
    /// Ids skipped (a broken buffer's frame leaves a gap in the good frames' ids).
    id_lost: u64,
    /// Already added to `FrameStats::frames_lost`.
    reported: u64,
    since_delivery: u64,
}

impl LossCount {
    fn update(&mut self, underruns: u64, failed_buffers: u64, stats: &mut FrameStats) {
        let total = if self.ids_from_camera {
            self.id_lost
        } else {
            self.id_lost.max(underruns + failed_buffers)
        };
        let new = total.saturating_sub(self.reported);
        self.reported += new;
        self.since_delivery += new;
        stats.frames_lost += new;
    }
}

/// A region of interest; `None` sizes take the rest of the sensor.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Region {
    pub offset_x: u32,
    pub offset_y: u32,
    pub width: Option<u32>,
    pub height: Option<u32>,
}

/// Why a camera would refuse a [`Region`] or silently round it (the message is the reason of
/// the `region` setting's [`DeviceError::InvalidSetting`]).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub(crate) enum RegionError {
    #[error("the largest region is {width_max}x{height_max} (WidthMax x HeightMax)")]
    OutOfSensor { width_max: u32, height_max: u32 },
    #[error("{field} {value} is not a multiple of the camera's increment {increment} (try {})", value - value % increment)]
    Increment {
        /// `width`, `height`, `offset_x` or `offset_y`.
        field: &'static str,
        value: u32,
        increment: u32,
    },
}

/// What region the camera accepts: `Width`/`Height` bounds (SFNC `WidthMax`/`HeightMax`,
/// which are smaller than `SensorWidth` on cameras with binning or a reserved border) and the
/// increments of sizes and offsets (a Blackfly S takes widths in steps of 4 or 16).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct RegionLimits {
    pub width_max: u32,
    pub height_max: u32,
    pub width_inc: u32,
    pub height_inc: u32,
    pub x_inc: u32,
    pub y_inc: u32,
}

impl RegionLimits {
    fn read(camera: &Camera, name: &str) -> Result<Self, DeviceError> {
        let err = |what: &str, e: aravis::glib::Error| {
            DeviceError::invalid_setting(name, what, "(read)", e.message().to_string())
        };
        let inc = |r: Result<i32, aravis::glib::Error>| r.map_or(1, |v| v.max(1) as u32);
        // The bounds at offset 0: the largest region there is.
        let (_, width_max) = camera.width_bounds().map_err(|e| err("WidthMax", e))?;
        let (_, height_max) = camera.height_bounds().map_err(|e| err("HeightMax", e))?;
        Ok(Self {
            width_max: width_max.max(0) as u32,
            height_max: height_max.max(0) as u32,
            width_inc: inc(camera.width_increment()),
            height_inc: inc(camera.height_increment()),
            x_inc: inc(camera.x_offset_increment()),
            y_inc: inc(camera.y_offset_increment()),
        })
    }

    /// The region's size (`None` sizes: the rest of the largest region, rounded down to the
    /// increment), or why the camera would refuse or silently round it.
    pub fn check(&self, r: &Region) -> Result<(u32, u32), RegionError> {
        let rest = |max: u32, offset: u32, inc: u32| {
            let left = max.saturating_sub(offset);
            left - left % inc
        };
        let w = r
            .width
            .unwrap_or(rest(self.width_max, r.offset_x, self.width_inc));
        let h = r
            .height
            .unwrap_or(rest(self.height_max, r.offset_y, self.height_inc));
        if w == 0 || h == 0 || r.offset_x + w > self.width_max || r.offset_y + h > self.height_max {
            return Err(RegionError::OutOfSensor {
                width_max: self.width_max,
                height_max: self.height_max,
            });
        }
        for (what, v, inc) in [
            ("width", w, self.width_inc),
            ("height", h, self.height_inc),
            ("offset_x", r.offset_x, self.x_inc),
            ("offset_y", r.offset_y, self.y_inc),
        ] {
            if v % inc != 0 {
                return Err(RegionError::Increment {
                    field: what,
                    value: v,
                    increment: inc,
                });
            }
        }
        Ok((w, h))
    }
}

fn describe(r: &Region) -> String {
    let size = |v: Option<u32>| v.map_or("rest".to_string(), |v| v.to_string());
    format!(
        "{}x{} at ({}, {})",
        size(r.width),
        size(r.height),
        r.offset_x,
        r.offset_y
    )
}

/// How to open a GenICam camera.
#[derive(Clone, Debug, PartialEq)]
pub struct AravisConfig {
    /// Device id (`FLIR-1E1001234567`), or a GigE camera's IP address (opened by unicast, no
    /// discovery). `None` opens the first camera found, which on GigE means a discovery
    /// broadcast on every network interface.
    pub id: Option<String>,
    pub format: CameraFormat,
    /// What frames are stored as (one of `format.storable()`).
    pub store: PixelFormat,
    pub region: Region,
    /// Analog gain, dB (`None`: leave as it is; auto gain is switched off either way, since a
    /// Blackfly S starts in continuous auto gain). Checked against the camera's bounds.
    pub gain_db: Option<f64>,
    /// Aravis stream buffers, and as many frames again that the consumer may hold.
    pub buffers: usize,
    /// Turn chunk data on where the camera has it.
    pub chunks: bool,
}

impl Default for AravisConfig {
    fn default() -> Self {
        Self {
            id: None,
            format: CameraFormat::Mono8,
            store: PixelFormat::Mono8,
            region: Region::default(),
            gain_db: None,
            buffers: 16,
            chunks: true,
        }
    }
}

/// An open GenICam camera.
///
/// Field order is drop order: the stream goes before the camera (dropping a GigE camera's
/// simulator or connection first makes the stream's teardown wait for GVCP timeouts).
pub struct AravisCamera {
    stream: Option<AravisStream>,
    chunks: Option<Chunks>,
    camera: Camera,
    info: FrameCameraInfo,
    config: AravisConfig,
    layout: ImageLayout,
    settings: FrameSettings,
    pool: BufferPool,
    ids: FrameAccounting,
    loss: LossCount,
    last_chunks: ChunkValues,
    last_stream_stats: StreamStats,
    strobe: Option<StrobeSettings>,
    trigger: FrameTrigger,
    running: bool,
    stats: FrameStats,
    /// The last raw buffer, so tests can check a conversion against its input.
    #[cfg(test)]
    pub(crate) last_raw: Vec<u8>,
}

impl std::fmt::Debug for AravisCamera {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("AravisCamera")
            .field("info", &self.info)
            .field("layout", &self.layout)
            .field("stats", &self.stats)
            .finish()
    }
}

fn open_error(id: Option<&str>, e: &aravis::glib::Error) -> DeviceError {
    DeviceError::Disconnected {
        device: id.unwrap_or("the first Aravis camera").to_string(),
        reason: format!("cannot open: {}", e.message()),
    }
}

impl AravisCamera {
    /// Opens the camera and applies the format, region, gain and chunk settings of `config`
    /// (exposure and frame rate come with [`FrameCamera::configure`]).
    pub fn open(config: &AravisConfig) -> Result<Self, DeviceError> {
        let camera =
            Camera::new(config.id.as_deref()).map_err(|e| open_error(config.id.as_deref(), &e))?;
        let text = |r: Result<aravis::glib::GString, aravis::glib::Error>| {
            r.map(|s| s.to_string()).unwrap_or_default()
        };
        let vendor = text(camera.vendor_name());
        let model = text(camera.model_name());
        let serial = text(camera.device_serial_number());
        let device_id = text(camera.device_id());
        let name = format!(
            "{vendor} {model} ({})",
            config.id.as_deref().unwrap_or(&device_id)
        );
        if !config.format.storable().contains(&config.store) {
            return Err(DeviceError::invalid_setting(
                &name,
                "store",
                config.store,
                format!(
                    "{} frames cannot be stored as {}",
                    config.format, config.store
                ),
            ));
        }
        if config.format.bytes_per_pixel().is_none() {
            return Err(DeviceError::invalid_setting(
                &name,
                "pixel_format",
                config.format,
                "a GenICam camera sends Mono8, Mono16, RGB8, RGB16 or Bayer*8",
            ));
        }
        if camera.is_uv_device() && super::version::async_usb_is_safe(super::runtime_version()) {
            // Older libraries keep their synchronous default (see `version`).
            camera.uv_set_usb_mode(UvUsbMode::Async);
        }
        let f = Features {
            cam: &camera,
            name: &name,
        };
        let pfnc = config.format.name();
        match f.set_entry("PixelFormat", pfnc) {
            Err(_)
                if pfnc == "RGB8" && f.entries("PixelFormat").iter().any(|e| e == "RGB8Packed") =>
            {
                f.set_string("PixelFormat", "RGB8Packed")?
            }
            r => r?,
        }
        let (sensor_w, sensor_h) = camera.sensor_size().map_err(|e| {
            DeviceError::invalid_setting(&name, "SensorWidth", "(read)", e.message().to_string())
        })?;
        let limits = RegionLimits::read(&camera, &name)?;
        let r = config.region;
        let (w, h) = limits.check(&r).map_err(|reason| {
            DeviceError::invalid_setting(&name, "region", describe(&r), reason.to_string())
        })?;
        camera
            .set_region(r.offset_x as i32, r.offset_y as i32, w as i32, h as i32)
            .map_err(|e| {
                DeviceError::invalid_setting(
                    &name,
                    "region",
                    format!("{w}x{h} at ({}, {})", r.offset_x, r.offset_y),
                    e.message().to_string(),
                )
            })?;
        // Cameras round the region to their increments: the frames have the size read back.
        let (_, _, got_w, got_h) = camera.region().map_err(|e| {
            DeviceError::invalid_setting(&name, "region", "(read)", e.message().to_string())
        })?;
        if f.available("ExposureAuto") {
            camera.set_exposure_time_auto(Auto::Off).map_err(|e| {
                DeviceError::invalid_setting(&name, "ExposureAuto", "Off", e.message().to_string())
            })?;
        }
        if f.available("GainAuto") {
            camera.set_gain_auto(Auto::Off).map_err(|e| {
                DeviceError::invalid_setting(&name, "GainAuto", "Off", e.message().to_string())
            })?;
        }
        if let Some(g) = config.gain_db {
            // Aravis clamps or ignores a gain outside the bounds without an error.
            if let Ok((lo, hi)) = camera.gain_bounds() {
                if !(lo..=hi).contains(&g) {
                    return Err(DeviceError::invalid_setting(
                        &name,
                        "gain_db",
                        g,
                        format!("the camera accepts {lo}..={hi} dB"),
                    ));
                }
            }
            camera.set_gain(g).map_err(|e| {
                DeviceError::invalid_setting(&name, "gain_db", g, e.message().to_string())
            })?;
        }
        let chunks = if config.chunks {
            Chunks::enable(&camera, &f)
        } else {
            None
        };
        let layout = ImageLayout::new(got_w as u32, got_h as u32, config.store);
        let bytes = layout
            .byte_len()
            .map_err(|e| DeviceError::invalid_setting(&name, "region", layout, e.to_string()))?;
        // GigE block ids (and the fake cameras') are 16-bit and wrap; USB3 Vision's do not.
        let wrap = (!camera.is_uv_device()).then_some(GVSP_BLOCK_ID_MAX);
        let exposure_us = camera.exposure_time().unwrap_or(0.0);
        let frame_rate_hz = camera.frame_rate().unwrap_or(0.0);
        Ok(Self {
            info: FrameCameraInfo {
                name,
                model: format!("{vendor} {model}").trim().to_string(),
                serial,
                width: sensor_w as u32,
                height: sensor_h as u32,
                pixel_formats: config.format.storable().to_vec(),
                timestamp_hz: 1_000_000_000,
            },
            settings: FrameSettings {
                exposure_us,
                frame_rate_hz,
                pixel_format: config.store,
            },
            pool: BufferPool::new(config.buffers.max(2), bytes),
            config: config.clone(),
            layout,
            ids: FrameAccounting::new(wrap),
            loss: LossCount {
                ids_from_camera: camera.is_uv_device() || camera.is_gv_device(),
                ..LossCount::default()
            },
            last_chunks: ChunkValues::default(),
            last_stream_stats: StreamStats::default(),
            strobe: None,
            trigger: FrameTrigger::FreeRun,
            running: false,
            stats: FrameStats::default(),
            #[cfg(test)]
            last_raw: Vec::new(),
            stream: None,
            chunks,
            camera,
        })
    }

    /// The underlying Aravis camera, for features this type does not wrap.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    pub(crate) fn features(&self) -> Features<'_> {
        Features {
            cam: &self.camera,
            name: &self.info.name,
        }
    }

    /// The chunks that were switched on (empty: the camera has none).
    pub fn enabled_chunks(&self) -> Vec<&'static str> {
        self.chunks
            .as_ref()
            .map_or(Vec::new(), |c| c.enabled.clone())
    }

    /// The chunk values of the last delivered frame (its exposure, where the camera sends it).
    pub fn last_chunks(&self) -> ChunkValues {
        self.last_chunks
    }

    /// Aravis's stream counters (of the running stream, or the last one).
    pub fn stream_stats(&self) -> StreamStats {
        self.stream
            .as_ref()
            .map_or(self.last_stream_stats, |s| s.stats())
    }

    /// Buffers Aravis completed with an error (counted as lost frames).
    pub fn failed_buffers(&self) -> u64 {
        self.ids.failed_buffers()
    }

    pub(crate) fn set_strobe_state(&mut self, s: Option<StrobeSettings>) {
        self.strobe = s;
    }

    pub(crate) fn strobe_state(&self) -> Option<StrobeSettings> {
        self.strobe.clone()
    }

    pub(crate) fn set_trigger_state(&mut self, t: FrameTrigger) {
        self.trigger = t;
    }

    pub(crate) fn trigger_state(&self) -> FrameTrigger {
        self.trigger.clone()
    }
}

impl Acquisition for AravisCamera {
    fn start(&mut self) -> Result<(), DeviceError> {
        if self.running {
            return Ok(());
        }
        let name = self.info.name.clone();
        let payload = self.camera.payload().map_err(|e| {
            DeviceError::invalid_setting(&name, "PayloadSize", "(read)", e.message().to_string())
        })? as usize;
        let stream = AravisStream::new(&self.camera, &name, self.config.buffers, payload)?;
        let _ = self
            .camera
            .set_acquisition_mode(AcquisitionMode::Continuous);
        self.camera
            .start_acquisition()
            .map_err(|e| DeviceError::Disconnected {
                device: name,
                reason: format!("AcquisitionStart: {}", e.message()),
            })?;
        self.stream = Some(stream);
        self.running = true;
        Ok(())
    }

    fn stop(&mut self) -> Result<(), DeviceError> {
        if !self.running {
            return Ok(());
        }
        self.running = false;
        let r = self.camera.stop_acquisition();
        if let Some(s) = self.stream.take() {
            self.last_stream_stats = s.stats();
        }
        r.map_err(|e| DeviceError::Disconnected {
            device: self.info.name.clone(),
            reason: format!("AcquisitionStop: {}", e.message()),
        })
    }

    fn is_running(&self) -> bool {
        self.running
    }
}

impl FrameCamera for AravisCamera {
    fn info(&self) -> &FrameCameraInfo {
        &self.info
    }

    fn configure(&mut self, settings: &FrameSettings) -> Result<(), DeviceError> {
        let name = self.info.name.clone();
        if self.running {
            return Err(DeviceError::InvalidState {
                device: name,
                action: "configure",
                state: "acquiring",
            });
        }
        if settings.pixel_format != self.layout.format {
            return Err(DeviceError::invalid_setting(
                &name,
                "pixel_format",
                settings.pixel_format,
                format!("the camera was opened to store {}", self.layout.format),
            ));
        }
        let cam = &self.camera;
        let bounded = |field: &str, v: f64, b: Result<(f64, f64), aravis::glib::Error>| match b {
            Ok((lo, hi)) if v < lo || v > hi => Err(DeviceError::invalid_setting(
                &name,
                field,
                v,
                format!("the camera accepts {lo}..={hi}"),
            )),
            _ => Ok(()),
        };
        bounded(
            "exposure_us",
            settings.exposure_us,
            cam.exposure_time_bounds(),
        )?;
        cam.set_exposure_time(settings.exposure_us).map_err(|e| {
            DeviceError::invalid_setting(
                &name,
                "exposure_us",
                settings.exposure_us,
                e.message().to_string(),
            )
        })?;
        bounded(
            "frame_rate_hz",
            settings.frame_rate_hz,
            cam.frame_rate_bounds(),
        )?;
        cam.set_frame_rate(settings.frame_rate_hz).map_err(|e| {
            DeviceError::invalid_setting(
                &name,
                "frame_rate_hz",
                settings.frame_rate_hz,
                e.message().to_string(),
            )
        })?;
        self.settings = FrameSettings {
            exposure_us: cam.exposure_time().unwrap_or(settings.exposure_us),
            frame_rate_hz: cam.frame_rate().unwrap_or(settings.frame_rate_hz),
            pixel_format: settings.pixel_format,
        };
        // `set_frame_rate` switches frame-start triggering off: the camera free-runs now.
        self.trigger = FrameTrigger::FreeRun;
        Ok(())
    }

    fn settings(&self) -> FrameSettings {
        self.settings
    }

    fn frame_layout(&self) -> ImageLayout {
        self.layout
    }

    fn next_frame(&mut self, timeout: Duration) -> Result<Frame, DeviceError> {
        if !self.running || self.stream.is_none() {
            return Err(DeviceError::InvalidState {
                device: self.info.name.clone(),
                action: "read frames",
                state: "stopped",
            });
        }
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let stream = self.stream.as_ref().expect("running with a stream");
            let Some(buffer) = stream.pop(left.as_micros() as u64) else {
                self.stats.timeouts += 1;
                return Err(DeviceError::Timeout {
                    device: self.info.name.clone(),
                    waited: timeout,
                });
            };
            let image = matches!(
                buffer.payload_type(),
                BufferPayloadType::Image | BufferPayloadType::ExtendedChunkData
            );
            let underruns = stream.underruns();
            if buffer.status() != BufferStatus::Success || !image {
                // Its frame id is the previous fill's: not read (see `FrameAccounting`).
                stream.push(buffer);
                self.ids.failed();
                self.loss
                    .update(underruns, self.ids.failed_buffers(), &mut self.stats);
                continue;
            }
            let chunks = self
                .chunks
                .as_ref()
                .map(|c| c.read(&buffer))
                .unwrap_or_default();
            let (id, gap) = self.ids.good(buffer.frame_id(), chunks.frame_id);
            self.loss.id_lost += gap;
            self.loss
                .update(underruns, self.ids.failed_buffers(), &mut self.stats);
            let Some(mut pixels) = self.pool.take() else {
                stream.push(buffer);
                self.stats.frames_lost_no_buffer += 1;
                self.loss.since_delivery += 1;
                continue;
            };
            let (w, h) = (buffer.image_width() as u32, buffer.image_height() as u32);
            let (x_pad, _) = buffer.image_padding();
            let bpp = self.config.format.bytes_per_pixel().unwrap_or(1);
            let packed = PackedLayout {
                width: w,
                height: h,
                stride: w as usize * bpp + x_pad.max(0) as usize,
            };
            let (ptr, len) = buffer.data();
            // SAFETY: Aravis lends `len` bytes at `ptr` until the buffer is pushed back, which
            // happens below after the copy.
            let data = unsafe { std::slice::from_raw_parts(ptr as *const u8, len) };
            let converted = if (w, h) != (self.layout.width, self.layout.height) {
                Err(format!(
                    "the buffer is {w}x{h}, the region {}x{}",
                    self.layout.width, self.layout.height
                ))
            } else {
                convert(
                    data,
                    self.config.format,
                    packed,
                    self.layout.format,
                    pixels.as_mut_vec(),
                )
                .map_err(|e| e.to_string())
            };
            #[cfg(test)]
            {
                self.last_raw = data.to_vec();
            }
            let device_ns = chunks
                .timestamp_ns
                .unwrap_or_else(|| buffer.timestamp() as i64);
            let host_ns = match buffer.system_timestamp() {
                0 => host_now_ns(),
                t => t as i64,
            };
            stream.push(buffer);
            if let Err(reason) = converted {
                return Err(DeviceError::invalid_setting(
                    &self.info.name,
                    "frame",
                    self.layout,
                    reason,
                ));
            }
            self.last_chunks = chunks;
            let info = FrameInfo {
                id,
                device_ns,
                host_ns,
                layout: self.layout,
                lost_before: std::mem::take(&mut self.loss.since_delivery),
            };
            self.stats.count_frame(host_ns, pixels.len());
            return Ok(Frame { info, pixels });
        }
    }

    fn stats(&self) -> FrameStats {
        self.stats
    }

    fn strobe_output(&mut self) -> Option<&mut dyn StrobeOutput> {
        self.features()
            .available("LineSelector")
            .then_some(self as &mut dyn StrobeOutput)
    }

    fn frame_trigger_input(&mut self) -> Option<&mut dyn FrameTriggerInput> {
        self.features()
            .available("TriggerMode")
            .then_some(self as &mut dyn FrameTriggerInput)
    }
}

impl Drop for AravisCamera {
    fn drop(&mut self) {
        let _ = self.stop();
    }
}
