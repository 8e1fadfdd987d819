//! The RS-ERGB simulator from Python: a built-in scene (or a scene spec file) into a
//! sequence folder, with `evshutter simulate`'s defaults.
use std::path::PathBuf;

use evshutter::rig::sequence::WriterOptions;
use evshutter::sim::builtin;
use evshutter::sim::events::{AdaptiveConfig, EventSimConfig};
use evshutter::sim::flow::FlowParams;
use evshutter::sim::from_frames::{simulate_frames as simulate_gs, FramesSimSettings};
use evshutter::sim::interpolate::{FolderOptions, GsSequence, RsFrames, RsSimSettings};
use evshutter::sim::pipeline::{simulate_scene, RefPoint, SceneSimSettings};
use evshutter::sim::spec::BuildOptions;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::correct::image_from_numpy;
use crate::errors;

/// The event simulator's settings as `evshutter simulate --events E [--contrast C]` makes them.
fn event_config(events: &str, contrast: Option<f64>, seed: u64) -> PyResult<EventSimConfig> {
    let mut config = match events {
        "clean" => EventSimConfig::clean(),
        "noisy" => EventSimConfig::noisy(),
        other => {
            return Err(errors::value(
                "events",
                format!("{other:?}: expected 'clean' or 'noisy'"),
            ))
        }
    }
    .with_seed(seed);
    if let Some(c) = contrast {
        config.contrast_pos = c;
        config.contrast_neg = c;
    }
    Ok(config)
}

/// Simulates `frames` RS frames of `scene` into the new or empty folder `out` (open it with
/// `Sequence(out)`); returns a dict frames, events, width, height.
#[pyfunction]
#[pyo3(signature = (out, scene="demo", frames=4, width=None, height=None, seed=1, events="noisy", contrast=None, fps=30.0, readout_us=20_000, exposure_us=8_000, start_us=100_000, t_ref="middle"))]
#[allow(clippy::too_many_arguments)]
pub fn simulate<'py>(
    py: Python<'py>,
    out: PathBuf,
    scene: &str,
    frames: usize,
    width: Option<usize>,
    height: Option<usize>,
    seed: u64,
    events: &str,
    contrast: Option<f64>,
    fps: f64,
    readout_us: i64,
    exposure_us: i64,
    start_us: i64,
    t_ref: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let config = event_config(events, contrast, seed)?;
    let t_ref: RefPoint = t_ref.parse().map_err(|e| errors::value("t_ref", e))?;
    let build = BuildOptions {
        width,
        height,
        seed: Some(seed),
        ..BuildOptions::default()
    };
    let scene_built =
        builtin::scene_or_file(scene, &build).map_err(|e| errors::value("scene", e))?;
    let settings = SceneSimSettings {
        frames,
        frame_rate_hz: fps,
        start_us,
        readout_us,
        blurry_exposure_us: exposure_us,
        t_refs: vec![t_ref],
        events: config,
        adaptive: AdaptiveConfig::default(),
        event_sensor: None,
        scene_name: scene.to_string(),
        strobe: None,
        writer: WriterOptions::default(),
    };
    let report = py
        .detach(|| simulate_scene(&scene_built, &settings, &out, |_, _| {}))
        .map_err(|e| errors::chain("simulate", e))?;
    let d = PyDict::new(py);
    d.set_item("frames", report.frames)?;
    d.set_item("events", report.events)?;
    d.set_item("width", scene_built.width)?;
    d.set_item("height", scene_built.height)?;
    Ok(d)
}

/// Simulates RS frames and events from real GS frames (`evshutter simulate --frames`): the GS
/// frames are interpolated adaptively (≤ 1 px between latent frames), each RS row integrated
/// at its own time, events simulated on the latent frames. Writes the sequence folder `out`
/// (open it with `Sequence(out)`).
///
/// `frames`: a folder of images (PNG/JPEG/EXR in natural name order, with `timestamps.txt` or
/// the file `timestamps`), or a list of float32 numpy images (H, W[, C], linear light) with
/// `timestamps` their times in µs (increasing). `count`: RS frames to keep (default all that
/// fit); `start_us` (with `count`): first RS frame's row-0 time, else the earliest that fits.
/// Returns a dict frames, events, latent_frames, width, height.
#[pyfunction]
#[pyo3(signature = (out, frames, timestamps=None, transfer="srgb", time_unit="auto", fps=30.0, readout_us=20_000, exposure_us=8_000, count=None, start_us=None, t_ref="middle", interpolation="adaptive", events="noisy", contrast=None, seed=1, fast_flow=false))]
#[allow(clippy::too_many_arguments)]
pub fn simulate_frames<'py>(
    py: Python<'py>,
    out: PathBuf,
    frames: &Bound<'py, PyAny>,
    timestamps: Option<&Bound<'py, PyAny>>,
    transfer: &str,
    time_unit: &str,
    fps: f64,
    readout_us: i64,
    exposure_us: i64,
    count: Option<usize>,
    start_us: Option<i64>,
    t_ref: &str,
    interpolation: &str,
    events: &str,
    contrast: Option<f64>,
    seed: u64,
    fast_flow: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let config = event_config(events, contrast, seed)?;
    if !(fps.is_finite() && fps > 0.0) {
        return Err(errors::value("fps", format!("{fps}: must be positive")));
    }
    let t_ref: RefPoint = t_ref.parse().map_err(|e| errors::value("t_ref", e))?;
    let interpolation = interpolation
        .parse()
        .map_err(|e| errors::value("interpolation", e))?;
    let (seq, source, stamps) = if let Ok(dir) = frames.extract::<PathBuf>() {
        let options = FolderOptions {
            timestamps: match timestamps {
                Some(t) => Some(t.extract::<PathBuf>().map_err(|_| {
                    errors::type_error(
                        "timestamps",
                        "with a folder of frames, the path of a timestamps file",
                    )
                })?),
                None => None,
            },
            unit: time_unit
                .parse()
                .map_err(|e| errors::value("time_unit", e))?,
            transfer: transfer.parse().map_err(|e| errors::value("transfer", e))?,
        };
        let stamps = options
            .timestamps
            .clone()
            .unwrap_or_else(|| dir.join("timestamps.txt"));
        let seq = py
            .detach(|| GsSequence::load_folder(&dir, &options))
            .map_err(|e| errors::value("frames", e))?;
        (seq, dir.display().to_string(), stamps.display().to_string())
    } else {
        let list: Vec<Bound<'py, PyAny>> = frames.extract().map_err(|_| {
            errors::type_error(
                "frames",
                format!(
                    "expected a folder or a list of float32 numpy images, got {}",
                    frames.get_type()
                ),
            )
        })?;
        let times: Vec<i64> = timestamps
            .ok_or_else(|| errors::value("timestamps", "a list of frames needs their times in µs"))?
            .extract()
            .map_err(|_| errors::type_error("timestamps", "expected a list of integer µs"))?;
        if times.len() != list.len() {
            return Err(errors::value(
                "timestamps",
                format!("{} times for {} frames", times.len(), list.len()),
            ));
        }
        let mut images = Vec::with_capacity(list.len());
        for (i, (frame, t)) in list.iter().zip(&times).enumerate() {
            images.push((*t, image_from_numpy(frame, &format!("frames[{i}]"))?));
        }
        let seq = GsSequence::from_images(images).map_err(|e| errors::value("frames", e))?;
        (
            seq,
            "numpy arrays (Python)".to_string(),
            "given".to_string(),
        )
    };
    let h = seq.height() as u32;
    let period_us = (1e6 / fps).round() as i64;
    let rs_frames = match start_us {
        None => RsFrames::Every { period_us },
        Some(t0) => {
            let n = count
                .ok_or_else(|| errors::value("start_us", "needs count (how many RS frames)"))?;
            RsFrames::At((0..n as i64).map(|k| t0 + k * period_us).collect())
        }
    };
    let settings = FramesSimSettings {
        rs: RsSimSettings {
            readout_us,
            exposure_us,
            interpolation,
            frames: rs_frames,
            t_refs: vec![t_ref.as_ref_time(h)],
            flow: if fast_flow {
                FlowParams::fast()
            } else {
                FlowParams::default()
            },
        },
        max_frames: count,
        frame_rate_hz: Some(fps),
        events: config,
        event_sensor: None,
        source_folder: source,
        source_timestamps: stamps,
        writer: WriterOptions::default(),
    };
    let report = py
        .detach(|| simulate_gs(&seq, &settings, &out, |_, _| {}))
        .map_err(|e| errors::chain("simulate_frames", e))?;
    let d = PyDict::new(py);
    d.set_item("frames", report.frames)?;
    d.set_item("events", report.events)?;
    d.set_item("latent_frames", report.latent_frames)?;
    d.set_item("width", seq.width())?;
    d.set_item("height", seq.height())?;
    Ok(d)
}
