//! [`simulate_adaptive`]: the simulator picks its own frame times, so that no pixel's log
//! intensity changes by more than a bound between consecutive samples.
//!
//! Exact crossing times are only as good as the linear interpolation between samples: an edge
//! that moves several pixels between two frames makes a pixel's true log intensity jump at one
//! moment, while the interpolation spreads the change over the interval. ESIM solves this by
//! sampling the renderer adaptively; here an interval whose largest per-pixel |Δ log| exceeds
//! the bound is bisected (down to `min_step_us`), keeping the rejected sample for later so no
//! rendered frame is wasted, and the next step is predicted from the last one.
use std::time::{Duration, Instant};

use evshutter_rig::EventBuffer;

use super::error::EventSimError;
use super::simulator::EventSimulator;
use crate::image::FloatImage;

/// How [`simulate_adaptive`] chooses its sample times.
#[derive(Clone, Debug, PartialEq)]
pub struct AdaptiveConfig {
    /// Largest |Δ ln I| of any pixel between consecutive samples. ESIM's default (λ = 0.5 of a
    /// 0.2 threshold) is 0.1; below half a threshold a pixel fires at most once per sample.
    pub max_log_step: f64,
    /// Shortest interval (µs, ≥ 1): below it a sample is accepted even over the bound (counted
    /// in [`AdaptiveStats::steps_over_bound`]), e.g. at a true step change.
    pub min_step_us: i64,
    /// Longest interval (µs): bounds the first step and the growth over static scenes.
    pub max_step_us: i64,
}

impl Default for AdaptiveConfig {
    fn default() -> Self {
        Self {
            max_log_step: 0.1,
            min_step_us: 1,
            max_step_us: 10_000,
        }
    }
}

impl AdaptiveConfig {
    pub fn validate(&self) -> Result<(), EventSimError> {
        let bad = |field, value: String, reason| {
            Err(EventSimError::Adaptive {
                field,
                value,
                reason,
            })
        };
        if !self.max_log_step.is_finite() || self.max_log_step <= 0.0 {
            return bad(
                "max_log_step",
                self.max_log_step.to_string(),
                "must be a positive finite log change",
            );
        }
        if self.min_step_us < 1 {
            return bad(
                "min_step_us",
                self.min_step_us.to_string(),
                "must be at least 1 µs (the timestamp resolution)",
            );
        }
        if self.max_step_us < self.min_step_us {
            return bad(
                "max_step_us",
                self.max_step_us.to_string(),
                "must be at least min_step_us",
            );
        }
        Ok(())
    }
}

/// What one [`simulate_adaptive`] call did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AdaptiveStats {
    /// Frames rendered (each is used exactly once: as the reset frame or as one step).
    pub samples_rendered: u64,
    /// Intervals simulated (calls to the per-step kernel).
    pub steps: u64,
    /// Intervals split in two because their |Δ log| exceeded the bound.
    pub bisections: u64,
    /// Steps accepted at `min_step_us` although their |Δ log| exceeded the bound.
    pub steps_over_bound: u64,
    pub smallest_step_us: i64,
    pub largest_step_us: i64,
    /// Largest per-pixel |Δ log| of any accepted step.
    pub max_log_change: f64,
    /// Events appended to the output.
    pub events: u64,
    /// Time spent in the render callback.
    pub render_time: Duration,
    /// Time spent simulating (log conversion, bound check, events).
    pub sim_time: Duration,
}

/// Simulates `[t0_us, t1_us]`, calling `render(t)` for each sample time it chooses (a frame of
/// the simulator's size; linear light, 1 or 3 channels) and appending the events to `out`.
///
/// If the simulator has not been reset, it is reset with `render(t0_us)`; if it stands at
/// `t0_us` (the end of a previous call), it continues without rendering `t0_us` again, so
/// consecutive intervals (e.g. between the RGB camera's frames) chain seamlessly.
pub fn simulate_adaptive<F, E>(
    sim: &mut EventSimulator,
    render: F,
    t0_us: i64,
    t1_us: i64,
    config: &AdaptiveConfig,
    out: &mut EventBuffer,
) -> Result<AdaptiveStats, EventSimError>
where
    F: FnMut(i64) -> Result<FloatImage, E>,
    E: Into<Box<dyn std::error::Error + Send + Sync + 'static>>,
{
    simulate_adaptive_sensors(
        std::slice::from_mut(sim),
        render,
        t0_us,
        t1_us,
        config,
        std::slice::from_mut(out),
    )
}

/// [`simulate_adaptive`] for several event sensors watching the same scene (`sims[i]` appends
/// to `outs[i]`): each sample is rendered once and fed to every simulator. The sample times
/// depend only on the rendered log intensities, never on a sensor's noise, thresholds or
/// state, so each sensor's events are exactly those of its own [`simulate_adaptive`] run — at
/// the cost of one render instead of one per sensor (the render is most of a simulation's
/// time). The simulators must share the grid, `log_eps` and the time they stand at.
/// [`AdaptiveStats::events`] counts the events of all sensors.
pub fn simulate_adaptive_sensors<F, E>(
    sims: &mut [EventSimulator],
    mut render: F,
    t0_us: i64,
    t1_us: i64,
    config: &AdaptiveConfig,
    outs: &mut [EventBuffer],
) -> Result<AdaptiveStats, EventSimError>
where
    F: FnMut(i64) -> Result<FloatImage, E>,
    E: Into<Box<dyn std::error::Error + Send + Sync + 'static>>,
{
    config.validate()?;
    check_sensors(sims, outs.len())?;
    if t1_us < t0_us {
        return Err(EventSimError::Adaptive {
            field: "t1_us",
            value: t1_us.to_string(),
            reason: "ends before t0_us",
        });
    }
    let (first, others) = sims
        .split_first_mut()
        .expect("checked: at least one sensor");
    let mut stats = AdaptiveStats {
        smallest_step_us: i64::MAX,
        ..AdaptiveStats::default()
    };
    let mut sample =
        |t: i64, stats: &mut AdaptiveStats, sim: &EventSimulator, log: &mut Vec<f32>| {
            let start = Instant::now();
            let frame = render(t).map_err(|e| EventSimError::Render {
                t_us: t,
                cause: e.into(),
            })?;
            stats.render_time += start.elapsed();
            stats.samples_rendered += 1;
            let start = Instant::now();
            let result = sim.log_frame(t, &frame, log);
            stats.sim_time += start.elapsed();
            result
        };
    // The other sensors' copies of each accepted log frame (each simulator keeps its own and
    // hands back its previous one, which the next copy reuses).
    let mut copies: Vec<Vec<f32>> = vec![Vec::new(); others.len()];
    let mut spare: Vec<Vec<f32>> = Vec::new();
    match first.time_us() {
        Some(t) if t == t0_us => {}
        None => {
            let mut log = Vec::new();
            sample(t0_us, &mut stats, first, &mut log)?;
            for (sim, copy) in others.iter_mut().zip(&mut copies) {
                copy.clone_from(&log);
                sim.reset_log(t0_us, copy);
            }
            first.reset_log(t0_us, &mut log);
            spare.push(log);
        }
        Some(t) => {
            return Err(EventSimError::Adaptive {
                field: "t0_us",
                value: format!("{t0_us} (the simulator stands at {t} µs)"),
                reason: "must be the simulator's time: reset it, or continue from where it stands",
            });
        }
    }
    // Samples rendered but not yet used, latest at the bottom: after a bisection the later
    // sample waits here while the first half is simulated.
    let mut pending: Vec<(i64, Vec<f32>)> = Vec::new();
    let mut t = t0_us;
    let mut step = config.max_step_us;
    let events_before: usize = outs.iter().map(|o| o.len()).sum();
    let (first_out, other_outs) = outs.split_first_mut().expect("checked: one per sensor");
    while t < t1_us {
        let (tc, mut log) = match pending.pop() {
            Some(p) => p,
            None => {
                let tc = t.saturating_add(step).min(t1_us);
                let mut log = spare.pop().unwrap_or_default();
                sample(tc, &mut stats, first, &mut log)?;
                (tc, log)
            }
        };
        let start = Instant::now();
        let change = first.max_log_change(&log) as f64;
        let dt = tc - t;
        if change > config.max_log_step && dt > config.min_step_us {
            stats.sim_time += start.elapsed();
            stats.bisections += 1;
            let mid = t + (dt / 2).max(config.min_step_us);
            pending.push((tc, log));
            let mut mid_log = spare.pop().unwrap_or_default();
            sample(mid, &mut stats, first, &mut mid_log)?;
            pending.push((mid, mid_log));
            continue;
        }
        for ((sim, copy), out) in others
            .iter_mut()
            .zip(&mut copies)
            .zip(other_outs.iter_mut())
        {
            copy.clone_from(&log);
            sim.advance_log(tc, copy, out)?;
        }
        first.advance_log(tc, &mut log, first_out)?;
        stats.sim_time += start.elapsed();
        spare.push(log);
        stats.steps += 1;
        stats.steps_over_bound += (change > config.max_log_step) as u64;
        stats.smallest_step_us = stats.smallest_step_us.min(dt);
        stats.largest_step_us = stats.largest_step_us.max(dt);
        stats.max_log_change = stats.max_log_change.max(change);
        t = tc;
        // Log change grows about linearly with the interval: aim at 80 % of the bound, at most
        // doubling per step so one quiet interval cannot jump over a fast event.
        let factor = if change > 0.0 {
            (0.8 * config.max_log_step / change).min(2.0)
        } else {
            2.0
        };
        step = ((dt as f64 * factor) as i64).clamp(config.min_step_us, config.max_step_us);
    }
    if stats.steps == 0 {
        stats.smallest_step_us = 0;
    }
    let events_after: usize = outs.iter().map(|o| o.len()).sum();
    stats.events = (events_after - events_before) as u64;
    Ok(stats)
}

/// What [`simulate_adaptive_sensors`] needs of its simulators: at least one, one output each,
/// and the same grid, log ε and time (so one rendered log frame serves them all).
fn check_sensors(sims: &[EventSimulator], outputs: usize) -> Result<(), EventSimError> {
    let bad = |field, value: String, reason| {
        Err(EventSimError::Adaptive {
            field,
            value,
            reason,
        })
    };
    let Some(first) = sims.first() else {
        return bad(
            "sensors",
            "0".into(),
            "at least one event simulator is needed",
        );
    };
    if outputs != sims.len() {
        return bad(
            "outputs",
            format!("{outputs} for {} sensors", sims.len()),
            "one event buffer per sensor",
        );
    }
    for sim in &sims[1..] {
        let (size, first_size) = ((sim.width(), sim.height()), (first.width(), first.height()));
        if size != first_size {
            return bad(
                "sensors",
                format!("{first_size:?} and {size:?}"),
                "sensors simulated in one pass must share the pixel grid",
            );
        }
        if sim.config().log_eps != first.config().log_eps {
            return bad(
                "log_eps",
                format!("{} and {}", first.config().log_eps, sim.config().log_eps),
                "sensors simulated in one pass must share log_eps (their sample times depend on it)",
            );
        }
        if sim.time_us() != first.time_us() {
            return bad(
                "t0_us",
                format!("{:?} and {:?}", first.time_us(), sim.time_us()),
                "sensors simulated in one pass must stand at the same time",
            );
        }
    }
    Ok(())
}
