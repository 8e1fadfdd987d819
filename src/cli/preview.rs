//! `evshutter preview`: a live page of a replay or a rig (`src/acquire/preview/`, docs/preview.md),
//! optionally recording at the same time exactly as `record` / `capture` would.
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering::Relaxed};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{bail, Context as _, Result};
use clap::Args;
use evshutter::acquire::capture::{apply_settings, capture_manifest};
use evshutter::acquire::devices::{pacing_for_speed, DeviceSpec};
use evshutter::acquire::errors::chain;
use evshutter::acquire::preview::{
    load_calibration, start_pipeline, start_server, stream_info, Hub, MethodChoice, PreviewOptions,
    Settings, TRef,
};
use evshutter::acquire::recorder::{record, stream_live, tap, RecordConfig};
use evshutter::acquire::rigfile::RigDescription;
use evshutter::correct::{Denoise, EventModel, Options};
use evshutter::mock::prophesee::EmulatedPacing;
use evshutter::mock::ReplayOptions;
use evshutter::rig::device::{EventCamera, FrameCamera};
use evshutter::rig::prophesee::CameraOptions;
use evshutter::rig::sequence::{Durability, Manifest, WriterOptions};

#[derive(Args)]
#[command(group(clap::ArgGroup::new("source").required(true).args(["mock", "rig", "event_camera"])))]
pub struct PreviewArgs {
    /// Replay this sequence through the mock devices (in real time; see --speed).
    #[arg(long, value_name = "SEQ")]
    mock: Option<PathBuf>,
    /// The devices a rig description names (docs/rig.md).
    #[arg(long, value_name = "RIG.toml")]
    rig: Option<PathBuf>,
    /// An event camera alone: `usb`, `usb:SERIAL` or `emulated:FILE` (as `record`).
    #[arg(long, value_name = "usb[:SERIAL]|emulated:FILE")]
    event_camera: Option<String>,
    /// auto (the most accurate method that keeps up; docs/preview.md), none, integrate, edi,
    /// warp, linear or net. The page can change it.
    #[arg(long, default_value = "auto")]
    method: String,
    /// t_ref: first, middle, last or a row number (the page's slider changes it).
    #[arg(long, default_value = "middle")]
    t_ref: String,
    /// Address of the page. Anything but loopback is reachable by others: say so explicitly.
    #[arg(long, default_value = "127.0.0.1:8765")]
    listen: SocketAddr,
    /// Record the sequence into this folder at the same time, exactly as `record` would.
    #[arg(long, value_name = "OUT")]
    record: Option<PathBuf>,
    /// Replay speed of --mock: 1 = real time, 2 = twice as fast.
    #[arg(long, value_name = "X", default_value_t = 1.0)]
    speed: f64,
    /// Exit this many seconds after the replay ended (default: keep serving until Ctrl-C).
    #[arg(long, value_name = "S")]
    exit_after_end: Option<f64>,
    /// Calibration file (event → frame homography, clock) [default: the sequence's
    /// calibration/calibration.toml with --mock].
    #[arg(long, value_name = "FILE")]
    calibration: Option<PathBuf>,
    /// Contrast threshold C [default: the sequence's `[simulation]`].
    #[arg(long)]
    contrast: Option<f32>,
    /// Event denoising, as `correct --denoise` (auto: ±500 µs for integrate and edi).
    #[arg(long, default_value = "auto")]
    denoise: Denoise,
    /// Tile size, px.
    #[arg(long, default_value_t = 32)]
    tile: usize,
    /// Search every frame's motion from scratch: by default `warp`/`linear` start each tile
    /// from the worker's previous frame, searching tiles at rest cold once every 4 frames.
    #[arg(long)]
    cold: bool,
    /// Correction threads.
    #[arg(long, default_value_t = 2)]
    workers: usize,
    /// Frames waiting for a worker; when full the oldest is skipped (and counted).
    #[arg(long, default_value_t = 2)]
    queue: usize,
    /// With --record: hand writes to the OS without fdatasync.
    #[arg(long, requires = "record")]
    no_fsync: bool,
    /// With --record: store the four SHA3 event digests in the manifest.
    #[arg(long, requires = "record")]
    digests: bool,
}

/// The opened devices, the manifest they record, the replayed sequence, the rig description.
type Opened = (
    Box<dyn EventCamera>,
    Option<Box<dyn FrameCamera>>,
    Manifest,
    Option<PathBuf>,
    Option<RigDescription>,
);

pub fn run(a: PreviewArgs) -> Result<()> {
    let method: MethodChoice = a
        .method
        .parse()
        .map_err(|e| anyhow::anyhow!("--method: {e}"))?;
    if !a.listen.ip().is_loopback() {
        tracing::warn!(
            "--listen {}: the preview is reachable from other machines (no authentication); \
             prefer the default 127.0.0.1 and an ssh tunnel",
            a.listen
        );
    }
    if let Some(s) = a.exit_after_end {
        if !(s.is_finite() && s >= 0.0) {
            bail!("--exit-after-end {s}: must be a number of seconds ≥ 0");
        }
    }
    let pacing = pacing_for_speed(a.speed)?;
    if a.speed == 0.0 {
        bail!("--speed 0: the preview replays in real time (a positive factor)");
    }
    // Open the devices and say what they will record.
    let (events, frames, manifest, source_dir, rig): Opened =
        match (&a.mock, &a.rig, &a.event_camera) {
            (Some(seq), None, _) => {
                let d = DeviceSpec::MockSequence {
                    dir: seq.clone(),
                    replay: ReplayOptions {
                        pacing,
                        ..ReplayOptions::default()
                    },
                }
                .open()?;
                let m = d.manifest();
                (d.events, d.frames, m, Some(seq.clone()), None)
            }
            (mock, Some(path), _) => {
                let rig = RigDescription::load(path)?;
                let devices = match mock {
                    Some(seq) => DeviceSpec::MockSequence {
                        dir: seq.clone(),
                        replay: ReplayOptions {
                            pacing,
                            ..ReplayOptions::default()
                        },
                    },
                    None => DeviceSpec::Rig,
                };
                let mut d = devices.open_for(&rig)?;
                let applied =
                    apply_settings(&rig, &mut d.events, d.frames.as_mut(), d.recorded.is_some())?;
                for n in &applied.notes {
                    tracing::info!("setup: {n}");
                }
                let m = capture_manifest(
                    &rig,
                    &d.events,
                    d.frames.as_ref(),
                    d.recorded.as_ref(),
                    &d.source,
                );
                (d.events, d.frames, m, mock.clone(), Some(rig))
            }
            (None, None, Some(spec)) => {
                let d = DeviceSpec::event_camera(
                    spec,
                    CameraOptions::default(),
                    EmulatedPacing::Recorded { speed: a.speed },
                )?
                .open()?;
                let m = d.manifest();
                (d.events, d.frames, m, None, None)
            }
            _ => bail!("choose the source: --mock SEQ, --rig RIG.toml or --event-camera"),
        };
    let calibration = load_calibration(a.calibration.as_deref(), source_dir.as_deref())?;
    let info = stream_info(&manifest, calibration.as_ref(), a.contrast)?;
    let height = info.frame.as_ref().map_or(0, |f| f.height as u32);
    let t_ref =
        TRef::parse(&a.t_ref, height.max(1)).map_err(|e| anyhow::anyhow!("--t-ref: {e}"))?;
    let settings = Settings { method, t_ref };
    let noise_free = EventModel::from_simulation(&manifest.simulation).is_ok_and(|m| m.noise_free);
    let options = PreviewOptions {
        settings,
        workers: a.workers.max(1),
        queue: a.queue.max(1),
        correct: Options {
            tile: a.tile,
            denoise: a.denoise.for_stream(noise_free),
            warm_start: !a.cold,
            ..Options::default()
        },
    };
    let mode = match &info.frame {
        None => "events only".to_string(),
        Some(f) if f.readout_us.is_some() => {
            format!("rolling shutter {}×{}, corrected", f.width, f.height)
        }
        Some(f) => format!("global shutter {}×{}, events overlaid", f.width, f.height),
    };
    let source = manifest.provenance.source.clone();
    let about = serde_json::json!({
        "source": source,
        "mode": mode,
        "recording": a.record.as_ref().map(|p| p.display().to_string()),
    });
    let hub = Arc::new(Hub::new(settings, height, options.workers, about));
    let server = start_server(a.listen, Arc::clone(&hub))?;
    tracing::info!("preview: open http://{}/ ({mode})", server.addr);
    eprintln!("preview: http://{}/", server.addr);

    let (tap_tx, tap_rx, drops) = tap(1024);
    let pipeline = start_pipeline(info, tap_rx, drops, Arc::clone(&hub), &options)?;

    let interrupt = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&interrupt);
    ctrlc::set_handler(move || flag.store(true, Relaxed))
        .context("installing the Ctrl-C handler")?;
    let writer = WriterOptions {
        durability: match (&rig, a.no_fsync) {
            (_, true) => Durability::Flush,
            (Some(r), false) if !r.output.fsync => Durability::Flush,
            _ => Durability::Fsync,
        },
        digests: a.digests || rig.as_ref().is_some_and(|r| r.output.digests),
        ..WriterOptions::default()
    };
    let config = RecordConfig {
        interrupt: Some(Arc::clone(&interrupt)),
        writer,
        tap: Some(tap_tx.clone()),
        ..RecordConfig::default()
    };
    let out = a.record.clone();
    let source_thread = std::thread::Builder::new()
        .name("preview-source".into())
        .spawn(move || -> Result<String> {
            let summary = match &out {
                Some(out) => {
                    let rec = record(events, frames, &manifest, out, &config);
                    let summary = match &rec {
                        Ok(r) => r.report.to_text(),
                        Err(e) => format!("recording failed: {}", chain(e)),
                    };
                    tap_tx.end(match &rec {
                        Ok(r) => match &r.report.error {
                            Some(e) => format!("recording stopped: {e}"),
                            None => "the devices ended; the recording is complete".into(),
                        },
                        Err(e) => format!("recording failed: {}", chain(e)),
                    });
                    rec?;
                    summary
                }
                None => {
                    let r = stream_live(events, frames, &tap_tx, &config)?;
                    format!("stream ended: events {}", r.events_end)
                }
            };
            Ok(summary)
        })?;

    // Wait for the stream to end (or Ctrl-C).
    while !pipeline.is_finished() {
        std::thread::sleep(Duration::from_millis(50));
    }
    pipeline.join();
    let summary = source_thread
        .join()
        .map_err(|_| anyhow::anyhow!("the source thread panicked"))?;
    let why = if interrupt.load(Relaxed) {
        "stopped (Ctrl-C)".to_string()
    } else if a.mock.is_some() {
        "the replay ended".to_string()
    } else {
        "the devices ended".to_string()
    };
    hub.end(why.clone());
    tracing::info!("preview: {why}");
    let summary = summary?;
    if a.record.is_some() {
        out!("{summary}");
    }
    let stats = hub.stats_json();
    outln!("preview: {}", serde_json::to_string(&stats)?);
    if !interrupt.load(Relaxed) {
        match a.exit_after_end {
            Some(s) => std::thread::sleep(Duration::from_secs_f64(s)),
            None => {
                eprintln!(
                    "preview: {why}; still serving the last frames at http://{}/ — Ctrl-C ends",
                    server.addr
                );
                let since = Instant::now();
                while !interrupt.load(Relaxed) {
                    std::thread::sleep(Duration::from_millis(100));
                }
                tracing::debug!(
                    "served {:.0} s after the end",
                    since.elapsed().as_secs_f64()
                );
            }
        }
    }
    server.shutdown();
    Ok(())
}
