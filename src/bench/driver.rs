//! `evshutter bench-driver`: throughput of the EVK4 driver path with no disk and no USB: an
//! emulated camera → the driver's transfer ring → the EVT 3.0 decoder.
//!
//! Two kinds of run. The first lets the emulated camera stream as fast as it can: the consumer
//! (decoder) is the bottleneck, the ring drops what it cannot take, and the delivered rate is
//! what the driver path sustains. The second paces the camera at a fixed rate and must lose
//! nothing: the claim "the driver is never the bottleneck" at a rate well above USB 3
//! ([`DriverReport::check_lossless`]). Each kind runs a few times and the best run is kept,
//! since other load on the machine only ever slows a run down.
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use evshutter_mock::prophesee::{EmulatedCamera, EmulatedConfig, EmulatedPacing};
use evshutter_mock::ChunkedStream;
use evshutter_rig::device::{
    Acquisition, DeviceError, EventCamera, EventSettings, EventStream, TransferSettings,
};
use evshutter_rig::formats::evt3::Evt3Encoder;
use evshutter_rig::formats::raw_header::RawHeader;
use evshutter_rig::formats::{EncodeError, StreamEncoder, TimePolicy};
use evshutter_rig::prophesee::{CameraOptions, PropheseeCamera};
use evshutter_rig::{EventBuffer, Geometry};
use serde::Serialize;

use crate::cpu_time;

/// The shared EVK4 recording streamed when no file is given and it is present.
pub const DEFAULT_FILE: &str = "../shared/data/events/evt3_evk4_imx636_hd_10p8s.raw";

/// Events of the dense synthetic stream streamed when there is no recording.
pub const SYNTHETIC_EVENTS: usize = 4_000_000;

/// Why the driver benchmark stopped or failed its lossless check.
#[derive(Debug, thiserror::Error)]
pub enum BenchDriverError {
    #[error("reading {}", path.display())]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: no event data after the header", path.display())]
    NoEventData { path: PathBuf },
    #[error("encoding the synthetic EVT 3.0 stream")]
    Encode(#[source] EncodeError),
    /// Opening, starting or reading the (emulated) camera; the error names the device.
    #[error(transparent)]
    Device(#[from] DeviceError),
    /// The paced run lost data: the driver path was the bottleneck at that rate.
    #[error("the driver path lost {lost_bytes} bytes at {offered_mb_s:.0} MB/s offered")]
    Lost { lost_bytes: u64, offered_mb_s: f64 },
}

/// The EVT 3.0 bytes the emulated camera streams, and what they are.
#[derive(Clone, Debug)]
pub struct DriverStream {
    pub name: String,
    pub bytes: Vec<u8>,
}

impl DriverStream {
    /// `file` (its `.raw` header skipped), else [`DEFAULT_FILE`] where it exists, else the
    /// dense synthetic stream of [`SYNTHETIC_EVENTS`] events.
    pub fn choose(file: Option<&Path>) -> Result<Self, BenchDriverError> {
        let default = Path::new(DEFAULT_FILE);
        match file {
            Some(f) => Self::load(f),
            None if default.exists() => Self::load(default),
            None => Self::synthetic(SYNTHETIC_EVENTS),
        }
    }

    /// The EVT 3.0 stream of a recording, its header skipped.
    pub fn load(path: &Path) -> Result<Self, BenchDriverError> {
        let mut bytes = std::fs::read(path).map_err(|source| BenchDriverError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        let header = RawHeader::parse(&bytes);
        bytes.drain(..header.len);
        if bytes.is_empty() {
            return Err(BenchDriverError::NoEventData {
                path: path.to_path_buf(),
            });
        }
        Ok(Self {
            name: path.display().to_string(),
            bytes,
        })
    }

    /// A dense synthetic stream of `events` events on an EVK4's 1280×720 sensor.
    pub fn synthetic(events: usize) -> Result<Self, BenchDriverError> {
        let g = Geometry::new(1280, 720);
        let ev: EventBuffer = crate::synthetic::dense_stream(g, events, 0.5, 7);
        let mut bytes = Vec::new();
        Evt3Encoder::new()
            .encode(ev.as_slice(), &[], &mut bytes)
            .map_err(BenchDriverError::Encode)?;
        Ok(Self {
            name: format!("synthetic dense {}x{}", g.width, g.height),
            bytes,
        })
    }
}

/// What to measure.
#[derive(Clone, Debug)]
pub struct DriverBenchConfig {
    /// Bytes to stream per run, MB (the recording repeats to reach it).
    pub megabytes: u64,
    pub transfer_kib: usize,
    /// Transfers in flight.
    pub in_flight: usize,
    /// Ring buffers between the transfers and the consumer.
    pub ring: usize,
    /// Rate of the lossless check run, MB/s (0: no check run).
    pub check_rate_mb_s: f64,
    /// Runs of each kind; the best is reported.
    pub repeats: usize,
    /// Decode the packets (`false`: a consumer that only takes them, the ring alone).
    pub decode: bool,
}

impl Default for DriverBenchConfig {
    fn default() -> Self {
        Self {
            megabytes: 2048,
            transfer_kib: 128,
            in_flight: 32,
            ring: 1024,
            check_rate_mb_s: 1000.0,
            repeats: 3,
            decode: true,
        }
    }
}

/// One run.
#[derive(Clone, Debug, Serialize)]
pub struct DriverRun {
    pub name: String,
    pub offered_mb_s: Option<f64>,
    pub seconds: f64,
    pub delivered_bytes: u64,
    pub delivered_mb_s: f64,
    pub events: u64,
    pub mev_s: f64,
    pub packets: u64,
    pub overflows: u64,
    pub lost_bytes: u64,
    /// CPU time of the consuming thread (packet hand-over + decoder), s.
    pub consumer_cpu_s: Option<f64>,
    /// CPU time of the rest of the process (ring thread, emulated camera's copies), s.
    pub other_cpu_s: Option<f64>,
    /// Delivered bytes per CPU-second of the consumer: the rate one free core sustains.
    pub consumer_mb_per_cpu_s: Option<f64>,
}

/// The best unlimited run, then the best paced run (when there is a check rate).
#[derive(Clone, Debug, Serialize)]
pub struct DriverReport {
    pub stream: String,
    pub runs: Vec<DriverRun>,
}

impl DriverReport {
    /// The paced run must have lost nothing.
    pub fn check_lossless(&self) -> Result<(), BenchDriverError> {
        match self.runs.get(1).filter(|r| r.lost_bytes > 0) {
            Some(r) => Err(BenchDriverError::Lost {
                lost_bytes: r.lost_bytes,
                offered_mb_s: r.offered_mb_s.unwrap_or(0.0),
            }),
            None => Ok(()),
        }
    }
}

/// Runs each kind `config.repeats` times and keeps the best of each.
pub fn run(
    stream: &DriverStream,
    config: &DriverBenchConfig,
) -> Result<DriverReport, BenchDriverError> {
    let mut pacings = vec![EmulatedPacing::Unlimited];
    if config.check_rate_mb_s > 0.0 {
        pacings.push(EmulatedPacing::BytesPerSecond(config.check_rate_mb_s * 1e6));
    }
    let mut runs = Vec::new();
    for pacing in pacings {
        let mut best: Option<DriverRun> = None;
        for _ in 0..config.repeats.max(1) {
            let r = run_once(stream, config, pacing)?;
            if best.as_ref().is_none_or(|b| better(pacing, &r, b)) {
                best = Some(r);
            }
        }
        runs.extend(best);
    }
    Ok(DriverReport {
        stream: stream.name.clone(),
        runs,
    })
}

/// Whether run `r` beats `best`: unlimited, the faster delivery; paced, the one that lost
/// less, then the faster.
pub fn better(pacing: EmulatedPacing, r: &DriverRun, best: &DriverRun) -> bool {
    match pacing {
        EmulatedPacing::Unlimited => r.delivered_mb_s > best.delivered_mb_s,
        _ => (r.lost_bytes, best.delivered_mb_s) < (best.lost_bytes, r.delivered_mb_s),
    }
}

/// Streams `stream` through an emulated EVK4 at `pacing` into the driver and its consumer.
pub fn run_once(
    stream: &DriverStream,
    config: &DriverBenchConfig,
    pacing: EmulatedPacing,
) -> Result<DriverRun, BenchDriverError> {
    let transfer = config.transfer_kib.max(1) << 10;
    let repeat = (config.megabytes * 1_000_000)
        .div_ceil(stream.bytes.len() as u64)
        .max(1) as u32;
    let source =
        ChunkedStream::fixed_size(Path::new(&stream.name), stream.bytes.clone(), transfer, 0);
    let emulated = EmulatedCamera::new(
        source,
        EmulatedConfig {
            pacing,
            repeat,
            ..EmulatedConfig::default()
        },
    );
    let options = CameraOptions {
        settings: EventSettings {
            transfer: TransferSettings {
                in_flight: config.in_flight,
                ring_buffers: config.ring,
                buffer_bytes: transfer,
            },
            ..EventSettings::default()
        },
        ..CameraOptions::default()
    };
    let mut cam = PropheseeCamera::open(emulated.transport(), "emulated camera", options)?;
    cam.start()?;
    let started = Instant::now();
    let (cpu0, proc0) = (cpu_time::thread(), cpu_time::process());
    let wait = Duration::from_secs(2);
    let mut n_events = 0u64;
    let stats = if config.decode {
        let (mut events, mut triggers) = (EventBuffer::new(), Vec::new());
        let mut decoded = EventStream::new(cam, TimePolicy::Monotonic)?;
        loop {
            match decoded.next_events(wait, &mut events, &mut triggers) {
                Ok(p) => n_events += p.events as u64,
                Err(DeviceError::Overflow { .. }) => {}
                Err(DeviceError::EndOfStream { .. }) => break,
                Err(e) => return Err(e.into()),
            }
            events.clear();
            triggers.clear();
        }
        decoded.camera().stats()
    } else {
        loop {
            match cam.next_packet(wait) {
                Ok(_packet) => {}
                Err(DeviceError::Overflow { .. }) => {}
                Err(DeviceError::EndOfStream { .. }) => break,
                Err(e) => return Err(e.into()),
            }
        }
        cam.stats()
    };
    let seconds = started.elapsed().as_secs_f64();
    let consumer_cpu_s = cpu0
        .zip(cpu_time::thread())
        .map(|(a, b)| b.saturating_sub(a).as_secs_f64());
    let other_cpu_s = proc0
        .zip(cpu_time::process())
        .zip(consumer_cpu_s)
        .map(|((a, b), c)| (b.saturating_sub(a).as_secs_f64() - c).max(0.0));
    Ok(DriverRun {
        name: match pacing {
            EmulatedPacing::Unlimited => "unlimited camera (delivered = sustained)".into(),
            _ => "paced camera (must lose nothing)".into(),
        },
        offered_mb_s: match pacing {
            EmulatedPacing::BytesPerSecond(r) => Some(r / 1e6),
            _ => None,
        },
        seconds,
        delivered_bytes: stats.bytes,
        delivered_mb_s: stats.bytes as f64 / seconds / 1e6,
        events: n_events,
        mev_s: n_events as f64 / seconds / 1e6,
        packets: stats.packets,
        overflows: stats.overflows,
        lost_bytes: stats.bytes_lost,
        consumer_cpu_s,
        other_cpu_s,
        consumer_mb_per_cpu_s: consumer_cpu_s
            .filter(|&c| c > 0.0)
            .map(|c| stats.bytes as f64 / c / 1e6),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run_with(delivered_mb_s: f64, lost_bytes: u64) -> DriverRun {
        DriverRun {
            name: String::new(),
            offered_mb_s: Some(100.0),
            seconds: 1.0,
            delivered_bytes: 0,
            delivered_mb_s,
            events: 0,
            mev_s: 0.0,
            packets: 0,
            overflows: 0,
            lost_bytes,
            consumer_cpu_s: None,
            other_cpu_s: None,
            consumer_mb_per_cpu_s: None,
        }
    }

    #[test]
    fn the_best_run_is_the_fastest_or_the_least_lossy() {
        let (slow, fast) = (run_with(100.0, 0), run_with(200.0, 0));
        assert!(better(EmulatedPacing::Unlimited, &fast, &slow));
        assert!(!better(EmulatedPacing::Unlimited, &slow, &fast));
        let paced = EmulatedPacing::BytesPerSecond(1e8);
        assert!(better(paced, &fast, &slow));
        // Paced: losing less beats being faster.
        assert!(better(paced, &slow, &run_with(300.0, 10)));
        assert!(!better(paced, &run_with(300.0, 10), &slow));
    }

    #[test]
    fn a_lossy_paced_run_fails_the_check() {
        let mut report = DriverReport {
            stream: "s".into(),
            runs: vec![run_with(500.0, 99), run_with(100.0, 0)],
        };
        // A loss in the unlimited run is expected (the consumer is the bottleneck there).
        report.check_lossless().unwrap();
        report.runs[1].lost_bytes = 4096;
        let e = report.check_lossless().unwrap_err().to_string();
        assert_eq!(e, "the driver path lost 4096 bytes at 100 MB/s offered");
    }

    /// A small synthetic stream through the real driver: the paced run (its ring holds the
    /// whole stream) delivers every byte and every event of every repetition.
    #[test]
    fn the_driver_path_delivers_a_paced_stream_whole() {
        let stream = DriverStream::synthetic(20_000).unwrap();
        let config = DriverBenchConfig {
            megabytes: 1,
            transfer_kib: 16,
            in_flight: 4,
            ring: 256,
            check_rate_mb_s: 200.0,
            repeats: 1,
            decode: true,
        };
        let report = run(&stream, &config).unwrap();
        assert_eq!(report.runs.len(), 2);
        report.check_lossless().unwrap();
        let paced = &report.runs[1];
        let repeat = 1_000_000u64.div_ceil(stream.bytes.len() as u64);
        assert_eq!(paced.delivered_bytes, repeat * stream.bytes.len() as u64);
        // The events of the stream itself (the generator makes about as many as asked for).
        let per_pass =
            crate::synthetic::dense_stream(Geometry::new(1280, 720), 20_000, 0.5, 7).len();
        assert_eq!(paced.events, repeat * per_pass as u64);
        assert_eq!(paced.offered_mb_s, Some(200.0));
        let bare = run(
            &stream,
            &DriverBenchConfig {
                check_rate_mb_s: 0.0,
                decode: false,
                ..config
            },
        )
        .unwrap();
        assert_eq!(bare.runs.len(), 1);
        assert_eq!(bare.runs[0].events, 0);
    }

    #[test]
    fn a_file_without_event_data_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("empty.raw");
        std::fs::write(&path, "% evt 3.0\n% end\n").unwrap();
        let e = DriverStream::load(&path).unwrap_err().to_string();
        assert!(
            e.ends_with("empty.raw: no event data after the header"),
            "{e}"
        );
        let e = DriverStream::load(&dir.path().join("missing.raw")).unwrap_err();
        assert!(matches!(e, BenchDriverError::Read { .. }), "{e}");
    }
}
