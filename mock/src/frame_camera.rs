//! The mock frame camera: the frames of a sequence replayed through
//! [`FrameCamera`](evshutter_rig::device::FrameCamera), with dropped frames and clock drift.
use std::sync::Arc;
use std::time::Duration;

use evshutter_rig::device::{
    BufferPool, DeviceError, Frame, FrameCamera, FrameCameraInfo, FrameInfo, FrameSettings,
    FrameStats, Image, ImageLayout, StrobeOutput, StrobeSettings, StrobeSource,
};
use evshutter_rig::formats::FormatError;
use evshutter_rig::rng::SplitMix64;
use evshutter_rig::sequence::{FrameRecord, SequenceReader};

use crate::faults::{FaultLog, FrameFaults};
use crate::pacing::ReplayClock;
use crate::replay_state::{replay_acquisition, ReplayState};
use crate::rng::fault_stream;

/// A replayed GS camera. Each frame is due at its recorded exposure end (event clock; from the
/// device clock where the exposure is unknown); frames are lent from a pool of buffers.
pub struct MockFrameCamera {
    info: FrameCameraInfo,
    settings: FrameSettings,
    layout: ImageLayout,
    reader: Arc<SequenceReader>,
    state: ReplayState,
    pool: BufferPool,
    faults: FrameFaults,
    drop: SplitMix64,
    next: usize,
    due_ns: Vec<u64>,
    host_origin_ns: i64,
    first_device_ns: i64,
    lost_since_delivery: u64,
    /// The next frame, prepared while its due time has not come.
    ahead: Option<Ahead>,
    strobe: Option<StrobeSettings>,
    stats: FrameStats,
    log: FaultLog,
}

/// A frame prepared before it is due, so that reading and decoding its file (10–24 ms for a
/// 970×625 16-bit PNG) overlap the wait instead of delaying the delivery: replays deliver each
/// frame at its due time, as a camera would.
struct Ahead {
    index: usize,
    frame: Prepared,
}

enum Prepared {
    /// The drop fault takes it (drawn in frame order, once per frame): it is never decoded.
    Dropped,
    /// Its image, or the error to report when it is due.
    Decoded(Result<Image, FormatError>),
}

impl std::fmt::Debug for MockFrameCamera {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MockFrameCamera")
            .field("info", &self.info)
            .field("stats", &self.stats)
            .field("log", &self.log)
            .finish()
    }
}

impl MockFrameCamera {
    /// `origin_us`: event time of the replay's start (shared with the event camera);
    /// `buffers`: frames the consumer may hold at once.
    pub(crate) fn new(
        reader: Arc<SequenceReader>,
        clock: Arc<ReplayClock>,
        origin_us: i64,
        host_origin_ns: i64,
        buffers: usize,
        faults: FrameFaults,
    ) -> Result<Self, DeviceError> {
        let m = reader.manifest();
        let name = format!("mock frame camera ({})", reader.dir().display());
        let Some(sensor) = m.frame_sensor.clone() else {
            return Err(DeviceError::Unsupported {
                device: name,
                what: "frames: the sequence has no [frame_sensor]".into(),
            });
        };
        if let Err((field, value)) = faults.check() {
            return Err(DeviceError::invalid_setting(
                &name,
                field,
                value,
                "drop_frame is in 0..=1, |drift_ppm| < 1e5",
            ));
        }
        let layout = ImageLayout::new(sensor.width, sensor.height, sensor.pixel_format);
        let frames = reader.frames();
        let due_ns = due_times(frames, origin_us);
        let exposure_us = sensor.exposure_us.unwrap_or_else(|| {
            median(
                frames
                    .iter()
                    .filter_map(|f| f.exposure.map(|w| w.len_us() as f64)),
            )
            .unwrap_or(1000.0)
        });
        let frame_rate_hz = sensor.frame_rate_hz.unwrap_or_else(|| {
            median(
                frames
                    .windows(2)
                    .map(|p| (p[1].device_ns - p[0].device_ns) as f64),
            )
            .filter(|&ns| ns > 0.0)
            .map_or(30.0, |ns| 1e9 / ns)
        });
        let info = FrameCameraInfo {
            name,
            model: format!(
                "replay of {}",
                if sensor.model.is_empty() {
                    "a GS camera"
                } else {
                    &sensor.model
                }
            ),
            serial: sensor.serial.clone(),
            width: sensor.width,
            height: sensor.height,
            pixel_formats: vec![sensor.pixel_format],
            timestamp_hz: 1_000_000_000,
        };
        Ok(Self {
            info,
            settings: FrameSettings {
                exposure_us,
                frame_rate_hz,
                pixel_format: sensor.pixel_format,
            },
            layout,
            first_device_ns: frames.first().map_or(0, |f| f.device_ns),
            reader,
            state: ReplayState::new(clock, "the camera"),
            pool: BufferPool::new(buffers, layout.byte_len().unwrap_or(0)),
            drop: fault_stream(faults.seed, 21),
            faults,
            next: 0,
            due_ns,
            host_origin_ns,
            lost_since_delivery: 0,
            ahead: None,
            strobe: Some(StrobeSettings {
                line: "Line2".into(),
                source: StrobeSource::ExposureActive,
                inverted: false,
            }),
            stats: FrameStats::default(),
            log: FaultLog::default(),
        })
    }

    pub fn fault_log(&self) -> FaultLog {
        self.log
    }

    pub fn pool(&self) -> &BufferPool {
        &self.pool
    }

    /// The recorded device time with the injected offset and drift.
    fn device_ns(&self, recorded: i64) -> i64 {
        let rel = recorded.saturating_sub(self.first_device_ns) as f64;
        let drifted = rel / (1.0 + self.faults.drift_ppm * 1e-6);
        self.first_device_ns
            .saturating_add(drifted.round() as i64)
            .saturating_add(self.faults.offset_ns)
    }
}

/// Due time of each frame, ns after the origin: its exposure end, or (unknown exposure) the
/// previous due time plus the device-clock gap.
fn due_times(frames: &[FrameRecord], origin_us: i64) -> Vec<u64> {
    let mut out = Vec::with_capacity(frames.len());
    let mut prev: Option<(u64, i64)> = None;
    for f in frames {
        let due = match (f.exposure, prev) {
            (Some(w), _) => (w.end.saturating_sub(origin_us).max(0) as u64).saturating_mul(1000),
            (None, Some((d, dev))) => {
                d.saturating_add(f.device_ns.saturating_sub(dev).max(0) as u64)
            }
            (None, None) => 0,
        };
        out.push(due);
        prev = Some((due, f.device_ns));
    }
    out
}

fn median(values: impl Iterator<Item = f64>) -> Option<f64> {
    let mut v: Vec<f64> = values.filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    Some(v[v.len() / 2])
}

replay_acquisition!(MockFrameCamera);

impl FrameCamera for MockFrameCamera {
    fn info(&self) -> &FrameCameraInfo {
        &self.info
    }

    fn configure(&mut self, settings: &FrameSettings) -> Result<(), DeviceError> {
        let name = &self.info.name;
        for (field, v) in [
            ("exposure_us", settings.exposure_us),
            ("frame_rate_hz", settings.frame_rate_hz),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(DeviceError::invalid_setting(
                    name,
                    field,
                    v,
                    "must be a positive number",
                ));
            }
        }
        if settings.pixel_format != self.layout.format {
            return Err(DeviceError::invalid_setting(
                name,
                "pixel_format",
                settings.pixel_format,
                format!("the recording holds {} frames", self.layout.format),
            ));
        }
        // Exposure and rate are kept for `settings()`; they cannot change a recording.
        self.settings = *settings;
        Ok(())
    }

    fn settings(&self) -> FrameSettings {
        self.settings
    }

    fn next_frame(&mut self, timeout: Duration) -> Result<Frame, DeviceError> {
        self.state.check_streaming(&self.info.name, "read frames")?;
        loop {
            let i = self.next;
            let frames = self.reader.frames();
            let Some(record) = frames.get(i).cloned() else {
                return Err(DeviceError::EndOfStream {
                    device: self.info.name.clone(),
                });
            };
            if self.faults.disconnect_at_frame == Some(i as u64) {
                return Err(self.state.disconnect(&self.info.name, &mut self.log));
            }
            let ahead = match self.ahead.take() {
                Some(ahead) if ahead.index == i => ahead,
                _ => Ahead {
                    index: i,
                    frame: if self.drop.chance(self.faults.drop_frame) {
                        Prepared::Dropped
                    } else {
                        Prepared::Decoded(self.reader.read_frame(i))
                    },
                },
            };
            if let Err(e) = self.state.wait_until(
                &self.info.name,
                self.due_ns[i],
                timeout,
                &mut self.stats.timeouts,
            ) {
                // Not due yet: the next call delivers what is prepared.
                self.ahead = Some(ahead);
                return Err(e);
            }
            self.next += 1;
            let decoded = match ahead.frame {
                Prepared::Dropped => {
                    self.log.frames_dropped += 1;
                    self.stats.frames_lost += 1;
                    self.lost_since_delivery += 1;
                    continue;
                }
                Prepared::Decoded(decoded) => decoded,
            };
            let Some(mut buf) = self.pool.take() else {
                self.log.pool_exhausted += 1;
                self.stats.frames_lost_no_buffer += 1;
                self.lost_since_delivery += 1;
                continue;
            };
            let image = decoded.map_err(|e| DeviceError::data(&self.info.name, e))?;
            if image.layout() != self.layout {
                return Err(DeviceError::data(
                    &self.info.name,
                    FormatError::invalid(
                        &self.reader.dir().join(&record.file),
                        0,
                        "image",
                        image.layout(),
                        format!("the manifest's [frame_sensor] says {}", self.layout),
                    ),
                ));
            }
            buf.as_mut_vec().extend_from_slice(image.bytes());
            let host_ns = record
                .host_ns
                .unwrap_or_else(|| self.host_origin_ns.saturating_add(self.due_ns[i] as i64));
            let info = FrameInfo {
                id: record.frame_id,
                device_ns: self.device_ns(record.device_ns),
                host_ns,
                layout: self.layout,
                lost_before: std::mem::take(&mut self.lost_since_delivery),
            };
            self.stats.count_frame(host_ns, buf.len());
            return Ok(Frame { info, pixels: buf });
        }
    }

    fn stats(&self) -> FrameStats {
        self.stats
    }

    fn strobe_output(&mut self) -> Option<&mut dyn StrobeOutput> {
        Some(self)
    }
}

impl StrobeOutput for MockFrameCamera {
    fn lines(&self) -> Vec<String> {
        vec!["Line1".into(), "Line2".into()]
    }

    /// Kept for [`StrobeOutput::strobe`]; the recorded trigger edges stay as recorded.
    fn set_strobe(&mut self, settings: Option<&StrobeSettings>) -> Result<(), DeviceError> {
        if let Some(s) = settings {
            if !self.lines().contains(&s.line) {
                return Err(DeviceError::invalid_setting(
                    &self.info.name,
                    "strobe line",
                    &s.line,
                    "expected Line1 or Line2",
                ));
            }
        }
        self.strobe = settings.cloned();
        Ok(())
    }

    fn strobe(&self) -> Option<StrobeSettings> {
        self.strobe.clone()
    }
}
