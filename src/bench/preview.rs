//! `evshutter bench-preview`: the preview pipeline (assembler → queue → workers → JPEG) fed
//! in real time with a synthetic RS stream — the dense scene of `bench-correct` (a textured
//! plane moving over the whole frame, its events thinned to a target count), repeated at the
//! frame rate with its events shifted in time. Measures the output frame rate, skipped frames
//! and the latency from a frame's events being complete to its JPEGs being ready. No HTTP:
//! the server only serves the JPEGs already made.
use std::sync::Arc;
use std::time::{Duration, Instant};

use evshutter_rig::device::{FrameInfo, PixelFormat};
use evshutter_rig::events::EventBuffer;
use serde::Serialize;

use crate::acquire::preview::assemble::{FrameDesc, StreamInfo};
use crate::acquire::preview::hub::{lock, Hub};
use crate::acquire::preview::live_sync::ClockSource;
use crate::acquire::preview::settings::{MethodChoice, Settings, TRef};
use crate::acquire::preview::Percentiles;
use crate::acquire::preview::{start_pipeline, PreviewOptions};
use crate::acquire::recorder::tap;
use crate::bench::correct::dense_scene;
use crate::correct::{Method, Options};
use crate::image::io::to_rig_image;
use crate::image::Transfer;

/// Why the preview benchmark could not run.
#[derive(Debug, thiserror::Error)]
pub enum BenchPreviewError {
    /// The preview pipeline (of the acquire layer, with its own error) did not start.
    #[error("starting the preview pipeline ({method})")]
    Pipeline {
        method: String,
        #[source]
        source: Box<dyn std::error::Error + Send + Sync + 'static>,
    },
}

#[derive(Clone, Debug)]
pub struct BenchConfig {
    pub width: usize,
    pub height: usize,
    /// Events per frame.
    pub events: usize,
    pub fps: f64,
    pub seconds: f64,
    pub workers: usize,
    pub queue: usize,
    pub correct: Options,
}

#[derive(Clone, Debug, Serialize)]
pub struct BenchRow {
    pub method: String,
    pub frames_offered: u64,
    pub offered_fps: f64,
    pub frames_out: u64,
    pub output_fps: f64,
    pub skipped: u64,
    pub latency_p50_ms: Option<f64>,
    pub latency_p95_ms: Option<f64>,
    pub latency_max_ms: Option<f64>,
    pub correct_p50_ms: Option<f64>,
    pub jpeg_p50_ms: Option<f64>,
    /// The same after the first [`STEADY_AFTER_S`] s of frames offered: the start-up (the
    /// process's memory growing to its working set) left out. `None` for a shorter run.
    pub steady: Option<Steady>,
}

/// A run's figures from [`STEADY_AFTER_S`] on.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Steady {
    pub output_fps: f64,
    pub skipped: u64,
    /// Events complete → JPEG ready.
    pub latency: Percentiles,
}

/// Where a run's steady state starts, s after its first frame. On this project's VM the first
/// ~0.7 s of a 970×625 stream with 300 k events per frame spend up to half of the CPU zeroing
/// the fresh pages the growing event window and frame buffers touch for the first time (seen in
/// `perf`: `init_pages_in_batches` under page faults); after that memory is reused.
pub const STEADY_AFTER_S: f64 = 1.0;

/// Counters at the start of the steady state.
struct Mark {
    at: Instant,
    frames_out: u64,
    skipped: u64,
    latencies: u64,
}

/// Runs the pipeline with `method` for `config.seconds` of frames at `config.fps`.
pub fn run(config: &BenchConfig, method: MethodChoice) -> Result<BenchRow, BenchPreviewError> {
    let scene = dense_scene(config.width, config.height, config.events);
    let (w, h) = (config.width, config.height);
    let timing = scene.timing;
    let rs = to_rig_image(
        &scene.rs,
        if scene.rs.channels() == 3 {
            PixelFormat::Rgb8
        } else {
            PixelFormat::Mono8
        },
        Transfer::Srgb,
    );
    let info = StreamInfo {
        event_geometry: scene.alignment.event_geometry(),
        frame: Some(FrameDesc {
            width: w,
            height: h,
            readout_us: Some(timing.readout_us),
            exposure_us: Some(timing.exposure_us),
            transfer: Transfer::Srgb,
            alignment: scene.alignment.clone(),
            contrast: Some((scene.contrast, scene.log_eps)),
        }),
        clock: ClockSource::DeviceIsEvent,
    };
    let settings = Settings {
        method,
        t_ref: TRef::Middle,
    };
    let hub = Arc::new(Hub::new(
        settings,
        h as u32,
        config.workers,
        serde_json::json!({}),
    ));
    let (tx, rx, drops) = tap(1024);
    let options = PreviewOptions {
        settings,
        workers: config.workers,
        queue: config.queue,
        correct: config.correct.clone(),
    };
    let pipeline = start_pipeline(info, rx, drops, Arc::clone(&hub), &options).map_err(|e| {
        BenchPreviewError::Pipeline {
            method: method_name(method),
            source: Box::<dyn std::error::Error + Send + Sync>::from(e),
        }
    })?;
    let period_us = (1e6 / config.fps).round() as i64;
    let n = (config.seconds * config.fps).round().max(1.0) as u64;
    let start_us = timing.span_us().0;
    let started = Instant::now();
    let mut shifted = EventBuffer::with_capacity(scene.events.len());
    let steady_from = (STEADY_AFTER_S * config.fps).round() as u64;
    let mut mark = None;
    for k in 0..n {
        if k == steady_from && k > 0 {
            let s = lock(&hub.stats);
            mark = Some(Mark {
                at: Instant::now(),
                frames_out: s.frames_out.total(),
                skipped: s.skipped_queue + s.skipped_unsynced,
                latencies: s.to_ready.count(),
            });
        }
        let due = started + Duration::from_secs_f64(k as f64 / config.fps);
        if let Some(wait) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
        let dt = k as i64 * period_us;
        shifted.clear();
        shifted.extend_from_slice(scene.events.as_slice());
        for t in &mut shifted.t {
            *t += dt;
        }
        // The frame arrives at its exposure start (a camera delivers it at the end; earlier
        // only makes it wait longer for its events), then its events in 1 ms packets.
        let info = FrameInfo {
            id: k,
            device_ns: (start_us + dt) * 1000,
            host_ns: 0,
            layout: rs.layout(),
            lost_before: 0,
        };
        tx.offer_image(info, rs.clone());
        let mut i = 0;
        while i < shifted.len() {
            let t_end = shifted.t[i] + 1000;
            let j = i + shifted.t[i..].partition_point(|&t| t < t_end);
            let batch = shifted.as_slice().range(i, j).to_buffer();
            tx.offer_events(&batch, &[]);
            i = j;
        }
    }
    // One more packet past the last frame, so it completes; then the end.
    let mut last = EventBuffer::new();
    last.push(
        0,
        0,
        start_us + n as i64 * period_us + timing.readout_us + timing.exposure_us,
        true,
    );
    tx.offer_events(&last, &[]);
    let offered_s = started.elapsed().as_secs_f64();
    tx.end("bench done".into());
    pipeline.join();
    let elapsed = started.elapsed().as_secs_f64();
    let s = lock(&hub.stats);
    let ready = s.to_ready.percentiles();
    let frames_out = s.frames_out.total();
    let skipped = s.skipped_queue + s.skipped_unsynced;
    let steady = mark.map(|m| Steady {
        output_fps: (frames_out - m.frames_out) as f64 / m.at.elapsed().as_secs_f64().max(1e-9),
        skipped: skipped - m.skipped,
        latency: s.to_ready.percentiles_from(m.latencies),
    });
    Ok(BenchRow {
        method: method_name(method),
        frames_offered: n,
        offered_fps: n as f64 / offered_s.max(1e-9),
        frames_out,
        output_fps: frames_out as f64 / elapsed.max(1e-9),
        skipped,
        latency_p50_ms: ready.p50_ms,
        latency_p95_ms: ready.p95_ms,
        latency_max_ms: ready.max_ms,
        correct_p50_ms: s
            .correct_ms
            .values()
            .next()
            .and_then(|l| l.percentiles().p50_ms),
        jpeg_p50_ms: s.to_encoded.percentiles().p50_ms,
        steady,
    })
}

/// `auto` or the fixed method's name.
fn method_name(method: MethodChoice) -> String {
    match method {
        MethodChoice::Auto => "auto".to_string(),
        MethodChoice::Fixed(m) => m.name().to_string(),
    }
}

/// The methods a bench runs by default.
pub const DEFAULT_METHODS: [Method; 2] = [Method::Integrate, Method::Warp];

/// Best times of the two panel stages whose cost grows with the frame and its events, on the
/// benchmark's frame: the corrected image through the 8-bit table, and the event panel.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct PanelTiming {
    pub events: usize,
    pub table_ms: f64,
    pub event_panel_ms: f64,
}

/// Times [`crate::acquire::preview::render`]'s 8-bit table and event panel on the dense scene
/// of `config` (best of `repeats`).
pub fn time_panels(config: &BenchConfig, repeats: usize) -> PanelTiming {
    use crate::acquire::preview::render::{encode_linear, event_image};
    let scene = dense_scene(config.width, config.height, config.events);
    let best = |f: &mut dyn FnMut() -> usize| {
        (0..repeats.max(1))
            .map(|_| {
                let started = Instant::now();
                std::hint::black_box(f());
                started.elapsed().as_secs_f64() * 1e3
            })
            .fold(f64::INFINITY, f64::min)
    };
    let (w, h) = (config.width, config.height);
    PanelTiming {
        events: scene.events.len(),
        table_ms: best(&mut || encode_linear(&scene.rs, Transfer::Srgb).data.len()),
        event_panel_ms: best(&mut || {
            event_image(scene.events.as_slice(), Some(&scene.alignment), w, h)
                .data
                .len()
        }),
    }
}
