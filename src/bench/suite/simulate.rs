//! One benchmark case simulated into a sequence folder: the same pipeline as
//! `evshutter simulate` (exact scene renderer, ESIM-style events, sequence files), so scores
//! come from what a user's simulated sequence would give, not from hand-made events.
use std::path::Path;

use evshutter_rig::sequence::{Durability, WriterOptions};

use super::SuiteError;
use crate::sim::events::{AdaptiveConfig, EventSimConfig};
use crate::sim::output::SimSequence;
use crate::sim::pipeline::{simulate_scene_sensors, RefPoint, SceneSimSettings};
use crate::sim::Scene;

/// How one scene is recorded: RS timing, blurry exposure, event sensor.
#[derive(Clone, Debug, PartialEq)]
pub struct Recording {
    pub frames: usize,
    pub frame_rate_hz: f64,
    /// Row 0's mid-exposure of the first frame, µs (scenes with accelerating profiles start at
    /// rest at t = 0, so this also sets how fast they move).
    pub start_us: i64,
    pub readout_us: i64,
    pub blurry_exposure_us: i64,
    pub events: EventSimConfig,
    /// Largest |Δ ln I| between event-simulator samples (see [`AdaptiveConfig`]).
    pub max_log_step: f64,
}

impl Recording {
    /// Clean events (no mismatch, refractory period or noise) at threshold `contrast`.
    pub fn clean(contrast: f64) -> Self {
        Self::with_events(EventSimConfig {
            contrast_pos: contrast,
            contrast_neg: contrast,
            ..EventSimConfig::clean()
        })
    }

    /// The noisy sensor: the `noisy` preset (σ = 0.03 mismatch, 5 Hz shot noise,
    /// 0.1 Hz leak, 100 µs refractory) at threshold `contrast`.
    pub fn noisy(contrast: f64, seed: u64) -> Self {
        Self::with_events(EventSimConfig {
            contrast_pos: contrast,
            contrast_neg: contrast,
            ..EventSimConfig::noisy().with_seed(seed)
        })
    }

    fn with_events(events: EventSimConfig) -> Self {
        let c = events.contrast_pos.min(events.contrast_neg);
        Self {
            frames: 1,
            frame_rate_hz: 30.0,
            start_us: 500_000,
            readout_us: 30_000,
            blurry_exposure_us: 8_000,
            events,
            // Below a quarter threshold per sample, so a pixel's crossings are timed from
            // interpolation over short, nearly linear stretches of its log intensity.
            max_log_step: 0.25 * c,
        }
    }
}

/// Simulates `scene` as `rec` says into the new folder `dir` (GS ground truth at the central
/// row's mid-exposure) and opens it.
pub fn simulate(
    scene: &Scene,
    name: &str,
    rec: &Recording,
    dir: &Path,
) -> Result<SimSequence, SuiteError> {
    let mut seqs = simulate_sensors(scene, name, std::slice::from_ref(rec), &[dir])?;
    Ok(seqs.remove(0))
}

/// [`simulate`] for several recordings of one scene (`recs[i]` into the new folder `dirs[i]`):
/// recordings that differ only in their event sensor share one render of the scene
/// ([`simulate_scene_sensors`]), the others are simulated one by one. Each sequence is the same
/// as [`simulate`] gives.
pub fn simulate_sensors(
    scene: &Scene,
    name: &str,
    recs: &[Recording],
    dirs: &[&Path],
) -> Result<Vec<SimSequence>, SuiteError> {
    if recs.len() != dirs.len() {
        return Err(SuiteError::FoldersPerRecording {
            name: name.to_string(),
            recordings: recs.len(),
            folders: dirs.len(),
        });
    }
    let sensorless = |r: &Recording| Recording {
        events: EventSimConfig::clean(),
        ..r.clone()
    };
    let shared = recs.iter().all(|r| {
        sensorless(r) == sensorless(&recs[0]) && r.events.log_eps == recs[0].events.log_eps
    });
    let groups: Vec<Vec<usize>> = if shared {
        vec![(0..recs.len()).collect()]
    } else {
        (0..recs.len()).map(|i| vec![i]).collect()
    };
    for group in groups {
        let rec = &recs[group[0]];
        let sensors: Vec<(EventSimConfig, &Path)> = group
            .iter()
            .map(|&i| (recs[i].events.clone(), dirs[i]))
            .collect();
        simulate_scene_sensors(scene, &settings(name, rec), &sensors, |_, _| {}).map_err(
            |source| SuiteError::Simulate {
                name: name.to_string(),
                source,
            },
        )?;
    }
    dirs.iter().map(|dir| Ok(SimSequence::open(dir)?)).collect()
}

/// The scene simulation a recording asks for (its own event sensor in `events`).
fn settings(name: &str, rec: &Recording) -> SceneSimSettings {
    SceneSimSettings {
        frames: rec.frames,
        frame_rate_hz: rec.frame_rate_hz,
        start_us: rec.start_us,
        readout_us: rec.readout_us,
        blurry_exposure_us: rec.blurry_exposure_us,
        t_refs: vec![RefPoint::Middle],
        events: rec.events.clone(),
        adaptive: AdaptiveConfig {
            max_log_step: rec.max_log_step,
            ..AdaptiveConfig::default()
        },
        event_sensor: None,
        scene_name: name.to_string(),
        strobe: None,
        writer: WriterOptions {
            durability: Durability::Flush,
            ..WriterOptions::default()
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_folder_count_that_does_not_match_the_recordings_is_an_error() {
        let options = crate::sim::spec::BuildOptions {
            width: Some(32),
            ..Default::default()
        };
        let scene = crate::sim::builtin::scene("translate", &options).unwrap();
        let recs = [Recording::clean(0.2), Recording::noisy(0.2, 1)];
        let dir = tempfile::tempdir().unwrap();
        let err = simulate_sensors(&scene, "translate", &recs, &[dir.path()])
            .err()
            .expect("a mismatch is refused");
        assert_eq!(
            err.to_string(),
            "scene translate: 2 recordings but 1 sequence folders (one each)"
        );
    }
}
