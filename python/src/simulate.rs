//! The RS-ERGB simulator from Python: a built-in scene (or a scene spec file) into a
//! sequence folder, with `evshutter simulate`'s defaults.
use std::path::PathBuf;

use evshutter::rig::sequence::WriterOptions;
use evshutter::sim::builtin;
use evshutter::sim::events::{AdaptiveConfig, EventSimConfig};
use evshutter::sim::pipeline::{simulate_scene, RefPoint, SceneSimSettings};
use evshutter::sim::spec::BuildOptions;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors;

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
