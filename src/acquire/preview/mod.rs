//! `evshutter preview`: a live page of what a rig (or a replay) records — the RS frame, its
//! correction to t_ref and the event image side by side, or for a GS camera the frame with its
//! events overlaid through the calibration — with live counters (`docs/preview.md`).
//!
//! ```text
//! devices → recorder readers → decoder → synchroniser ─→ writers (with --record)
//!                                              │ tap (never blocks; drops counted)
//!                                              ▼
//!                 assembler (live sync, events complete?) → drop-oldest queue
//!                                              → workers (Corrector, panels, JPEG) → hub
//!                                              → server (page, SSE, JPEG/PNG endpoints)
//! ```
//!
//! - `assemble`: events and frames → jobs whose events are complete; `live_sync`: exposure
//!   windows from the strobe as the stream runs;
//! - `queue`: the bounded hand-off that drops the oldest frame; `worker`: correction and
//!   panels; `auto`: `--method auto`; `render`, `jpeg`: the panels as images;
//! - `hub`: what the pipeline and the server share; `server`: the HTTP routes; `settings`:
//!   the page's settings and their checks ([`ParamError`]); `stats`: the counters;
//! - `error`: why the preview could not start ([`PreviewError`]).
//! - `bench`: `evshutter bench-preview`.
pub(crate) mod assemble;
mod auto;
mod error;
pub(crate) mod hub;
mod jpeg;
pub(crate) mod live_sync;
mod queue;
pub(crate) mod render;
mod server;
pub(crate) mod settings;
mod stats;
mod window;
mod worker;

use std::path::Path;
use std::sync::{mpsc, Arc, Mutex};
use std::thread::JoinHandle;

use crossbeam_channel::Receiver;
use evshutter_rig::sequence::Manifest;

pub use assemble::{FrameDesc, StreamInfo};
pub use auto::ORDER as AUTO_ORDER;
pub use error::PreviewError;
pub use hub::Hub;
pub use live_sync::ClockSource;
pub use server::{start as start_server, Server};
pub use settings::{MethodChoice, ParamError, Settings, TRef};
pub use stats::Percentiles;

use crate::acquire::calibrate::CalibrationFile;
use crate::acquire::recorder::{strobe_sync_config, TapDrops, TapMsg};
use crate::acquire::sequence_setup;
use crate::correct::{frame_transfer, Options};
use crate::image::Transfer;

/// How the preview processes frames.
#[derive(Clone, Debug)]
pub struct PreviewOptions {
    pub settings: Settings,
    /// Correction threads.
    pub workers: usize,
    /// Frames waiting for a worker; beyond it the oldest is skipped.
    pub queue: usize,
    pub correct: Options,
}

/// What a stream is, from the manifest the recorder would write: sizes, shutter, transfer,
/// the event→frame alignment (`calibration`, else `[simulation] event_to_frame`, else the
/// identity), contrast (`contrast`, else `[simulation]`), and the clock (the strobe channel,
/// else the calibration's `[time]`, else the device clock as the event clock).
pub fn stream_info(
    m: &Manifest,
    calibration: Option<&CalibrationFile>,
    contrast: Option<f32>,
) -> Result<StreamInfo, PreviewError> {
    let frame = match &m.frame_sensor {
        None => None,
        Some(fs) => {
            let (w, h) = (fs.width as usize, fs.height as usize);
            let rolling = fs.shutter.as_deref() == Some("rolling");
            let readout_us = if rolling {
                Some(fs.readout_us.ok_or(PreviewError::NoReadout)?)
            } else {
                None
            };
            let transfer = match frame_transfer(m) {
                Ok(t) => t,
                Err(e) => {
                    tracing::warn!("{e}: showing the frames as sRGB");
                    Transfer::Srgb
                }
            };
            let alignment =
                sequence_setup::alignment(calibration, m, w, h).map_err(PreviewError::Alignment)?;
            let model = sequence_setup::event_model(contrast, None, Some(m));
            let model = match model {
                Err(e) if rolling => return Err(e.into()),
                model => model,
            };
            Some(FrameDesc {
                width: w,
                height: h,
                readout_us,
                exposure_us: fs.exposure_us.map(|e| e.round() as i64),
                transfer,
                alignment,
                contrast: model.ok(),
            })
        }
    };
    let clock = match (
        m.rig.strobe_channel,
        calibration.and_then(|c| c.time.clone()),
    ) {
        (Some(channel), _) => ClockSource::Strobe {
            channel,
            config: strobe_sync_config(m),
        },
        (None, Some(t)) => ClockSource::Calibration(t),
        (None, None) => ClockSource::DeviceIsEvent,
    };
    Ok(StreamInfo {
        event_geometry: m.event_sensor.geometry(),
        frame,
        clock,
    })
}

/// The calibration file at `path`, or a sequence's `calibration/calibration.toml` if it has one.
pub fn load_calibration(
    path: Option<&Path>,
    sequence: Option<&Path>,
) -> Result<Option<CalibrationFile>, PreviewError> {
    if let Some(p) = path {
        return Ok(Some(CalibrationFile::load(p)?));
    }
    if let Some(dir) = sequence {
        let p = dir.join(crate::acquire::calibrate::CALIBRATION_FILE);
        if p.exists() {
            return Ok(Some(CalibrationFile::load(&p)?));
        }
    }
    Ok(None)
}

/// The running assembler and workers.
pub struct Pipeline {
    threads: Vec<JoinHandle<()>>,
}

/// Starts the assembler on the tap's receiver and `options.workers` correction workers.
pub fn start_pipeline(
    info: StreamInfo,
    rx: Receiver<TapMsg>,
    drops: Arc<TapDrops>,
    hub: Arc<Hub>,
    options: &PreviewOptions,
) -> Result<Pipeline, PreviewError> {
    let thread = |source| PreviewError::Start {
        what: "preview threads",
        source,
    };
    options.correct.check()?;
    let info = Arc::new(info);
    let queue = Arc::new(queue::DropOldest::new(options.queue));
    let auto = Arc::new(Mutex::new(auto::Auto::default()));
    // The workers warm up (`worker::warm_up`) before the stream's first frame can reach them.
    let workers = options.workers.max(1);
    let (ready, warmed_up) = mpsc::channel();
    let mut threads = Vec::new();
    {
        let (info, queue, hub) = (Arc::clone(&info), Arc::clone(&queue), Arc::clone(&hub));
        threads.push(
            std::thread::Builder::new()
                .name("preview-assembler".into())
                .spawn(move || assemble::assemble(&info, rx, &drops, &queue, &hub))
                .map_err(thread)?,
        );
    }
    for k in 0..workers {
        let (info, queue, hub, auto, ready) = (
            Arc::clone(&info),
            Arc::clone(&queue),
            Arc::clone(&hub),
            Arc::clone(&auto),
            ready.clone(),
        );
        let correct = options.correct.clone();
        threads.push(
            std::thread::Builder::new()
                .name(format!("preview-worker-{k}"))
                .spawn(move || worker::work(&info, &correct, &queue, &hub, &auto, ready))
                .map_err(thread)?,
        );
    }
    drop(ready);
    // Every worker says once that it is ready (or gave up: its error is in the counters).
    for _ in 0..workers {
        if warmed_up.recv().is_err() {
            break;
        }
    }
    Ok(Pipeline { threads })
}

impl Pipeline {
    /// Waits until the stream has ended and every queued frame is published.
    pub fn join(self) {
        for t in self.threads {
            let _ = t.join();
        }
    }

    pub fn is_finished(&self) -> bool {
        self.threads.iter().all(|t| t.is_finished())
    }
}
