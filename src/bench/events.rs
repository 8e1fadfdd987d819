//! Throughput of the event simulator on a procedural moving texture (`evshutter bench-events`).
//!
//! The texture is periodic value noise in log intensity (octaves of 64, 16 and 4 pixels), so
//! every part of the frame carries edges at several scales, as a textured scene under camera
//! motion does; it translates diagonally at constant speed. Only simulation is timed, not
//! rendering the frames.
use std::time::{Duration, Instant};

use evshutter_rig::EventBuffer;
use rayon::prelude::*;
use serde::Serialize;

use crate::image::FloatImage;
use crate::sim::events::adaptive::{simulate_adaptive, AdaptiveConfig};
use crate::sim::events::config::EventSimConfig;
use crate::sim::events::simulator::EventSimulator;
use crate::sim::events::EventSimError;
use crate::synthetic::SplitMix64;

/// Side of the periodic texture tile (pixels); a multiple of every octave's cell size.
const TILE: usize = 512;

/// A periodic texture translating at constant velocity.
pub struct MovingTexture {
    width: usize,
    height: usize,
    /// Linear intensity of one tile, `TILE × TILE`.
    tile: Vec<f32>,
    /// Velocity in pixels per second (x, y).
    velocity: (f64, f64),
}

impl MovingTexture {
    /// Frames of `width × height` of a texture moving at `speed_px_per_s` along a direction of
    /// about 30° (so both axes see motion); intensities span about e^±1.75 around 0.25.
    pub fn new(width: usize, height: usize, speed_px_per_s: f64, seed: u64) -> Self {
        let mut rng = SplitMix64::new(seed);
        let mut log = vec![0.0f32; TILE * TILE];
        for (cell, amplitude) in [(64usize, 1.0f32), (16, 0.5), (4, 0.25)] {
            let n = TILE / cell;
            let grid: Vec<f32> = (0..n * n).map(|_| rng.next_f32() * 2.0 - 1.0).collect();
            let at = |i: usize, j: usize| grid[(j % n) * n + (i % n)];
            for y in 0..TILE {
                let (j, fy) = (y / cell, smooth((y % cell) as f32 / cell as f32));
                for x in 0..TILE {
                    let (i, fx) = (x / cell, smooth((x % cell) as f32 / cell as f32));
                    let top = at(i, j) + (at(i + 1, j) - at(i, j)) * fx;
                    let bottom = at(i, j + 1) + (at(i + 1, j + 1) - at(i, j + 1)) * fx;
                    log[y * TILE + x] += amplitude * (top + (bottom - top) * fy);
                }
            }
        }
        let tile = log.iter().map(|&l| 0.25 * l.exp()).collect();
        let angle = 30f64.to_radians();
        Self {
            width,
            height,
            tile,
            velocity: (speed_px_per_s * angle.cos(), speed_px_per_s * angle.sin()),
        }
    }

    /// The frame at `t_us` (one channel, linear light), bilinear in the wrapped tile.
    pub fn frame(&self, t_us: i64) -> FloatImage {
        let t = t_us as f64 * 1e-6;
        // Offsets reduced modulo the tile in f64 first, so long times keep sub-pixel precision.
        let ox = (self.velocity.0 * t).rem_euclid(TILE as f64);
        let oy = (self.velocity.1 * t).rem_euclid(TILE as f64);
        let mut data = vec![0.0f32; self.width * self.height];
        data.par_chunks_mut(self.width)
            .enumerate()
            .for_each(|(y, row)| {
                let v = y as f64 + oy;
                let (j, fy) = (v.floor() as usize, (v - v.floor()) as f32);
                let (r0, r1) = ((j % TILE) * TILE, ((j + 1) % TILE) * TILE);
                for (x, out) in row.iter_mut().enumerate() {
                    let u = x as f64 + ox;
                    let (i, fx) = (u.floor() as usize, (u - u.floor()) as f32);
                    let (c0, c1) = (i % TILE, (i + 1) % TILE);
                    let top = self.tile[r0 + c0] + (self.tile[r0 + c1] - self.tile[r0 + c0]) * fx;
                    let bottom =
                        self.tile[r1 + c0] + (self.tile[r1 + c1] - self.tile[r1 + c0]) * fx;
                    *out = top + (bottom - top) * fy;
                }
            });
        FloatImage::from_vec(self.width, self.height, 1, data).expect("non-empty frame")
    }
}

fn smooth(f: f32) -> f32 {
    f * f * (3.0 - 2.0 * f)
}

/// One benchmark case.
#[derive(Clone, Debug)]
pub struct EventBenchCase {
    pub name: String,
    pub width: usize,
    pub height: usize,
    pub config: EventSimConfig,
    /// Simulated duration (µs).
    pub duration_us: i64,
    /// Frame interval for fixed steps; `None` lets [`simulate_adaptive`] choose.
    pub step_us: Option<i64>,
    pub adaptive: AdaptiveConfig,
    pub speed_px_per_s: f64,
    pub threads: usize,
    /// Runs of the case; the best and the median are reported (other load on the machine only
    /// ever slows a run down).
    pub repeats: usize,
}

/// What one case measured.
#[derive(Clone, Debug, Serialize)]
pub struct EventBenchResult {
    pub name: String,
    pub width: usize,
    pub height: usize,
    pub threads: usize,
    /// Intervals simulated.
    pub steps: u64,
    pub events: u64,
    /// Seconds spent simulating in the best run (rendering excluded).
    pub sim_s: f64,
    /// Million events per second of simulation time, best run.
    pub mev_per_s: f64,
    /// The same, median run.
    pub mev_per_s_median: f64,
    /// Million pixel-steps per second (the cost that does not depend on activity), best run.
    pub mpix_steps_per_s: f64,
    /// Mean events per pixel per step: how busy the scene is.
    pub events_per_pixel_step: f64,
    /// Million events per second of the simulating thread's CPU time (single-thread cases,
    /// best run): what the simulation costs when other processes share the cores, which
    /// wall-clock figures hide.
    pub cpu_mev_per_s: Option<f64>,
}

/// What `evshutter bench-events` measures: every case at every thread count.
#[derive(Clone, Debug)]
pub struct EventBenchConfig {
    pub width: usize,
    pub height: usize,
    pub duration_us: i64,
    /// Frame interval of the fixed-step cases, µs.
    pub step_us: i64,
    pub speed_px_per_s: f64,
    /// Thread counts, in order (a repeated count is measured once).
    pub threads: Vec<usize>,
    pub repeats: usize,
}

/// The cases of `config`: per thread count, clean and noisy events at fixed steps, and clean
/// events at adaptive steps.
pub fn cases(config: &EventBenchConfig) -> Vec<EventBenchCase> {
    let mut threads = config.threads.clone();
    threads.dedup();
    let mut out = Vec::new();
    for n in threads {
        for (name, events, step_us) in [
            (
                "clean, fixed steps",
                EventSimConfig::clean(),
                Some(config.step_us),
            ),
            (
                "noisy, fixed steps",
                EventSimConfig::noisy(),
                Some(config.step_us),
            ),
            (
                "clean, adaptive (|Δlog| ≤ 0.1)",
                EventSimConfig::clean(),
                None,
            ),
        ] {
            out.push(EventBenchCase {
                name: name.to_string(),
                width: config.width,
                height: config.height,
                config: events,
                duration_us: config.duration_us,
                step_us,
                adaptive: AdaptiveConfig::default(),
                speed_px_per_s: config.speed_px_per_s,
                threads: n,
                repeats: config.repeats,
            });
        }
    }
    out
}

/// Runs every case of `config`, in [`cases`] order.
pub fn run(config: &EventBenchConfig) -> Result<Vec<EventBenchResult>, EventSimError> {
    cases(config).iter().map(run_case).collect()
}

/// Runs one case on a pool of `case.threads` threads.
pub fn run_case(case: &EventBenchCase) -> Result<EventBenchResult, EventSimError> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(case.threads)
        .build()
        .map_err(|_| EventSimError::Config {
            field: "threads",
            value: case.threads.to_string(),
            reason: "cannot start a thread pool of that size",
        })?;
    let mut runs = Vec::new();
    for _ in 0..case.repeats.max(1) {
        runs.push(pool.install(|| run_once(case))?);
    }
    // Same input every run, so the counts agree and only the time differs.
    let (steps, events) = (runs[0].steps, runs[0].events);
    let mut times: Vec<f64> = runs
        .iter()
        .map(|r| r.wall.as_secs_f64().max(1e-9))
        .collect();
    times.sort_by(f64::total_cmp);
    let (best, median) = (times[0], times[times.len() / 2]);
    // With one thread all simulation runs on the pool's only worker, whose CPU clock then
    // measures exactly the simulation.
    let cpu_mev_per_s = (case.threads == 1)
        .then(|| runs.iter().filter_map(|r| r.cpu).min())
        .flatten()
        .map(|d| events as f64 / d.as_secs_f64().max(1e-9) / 1e6);
    let pixel_steps = (case.width * case.height) as f64 * steps as f64;
    Ok(EventBenchResult {
        name: case.name.clone(),
        width: case.width,
        height: case.height,
        threads: case.threads,
        steps,
        events,
        sim_s: best,
        mev_per_s: events as f64 / best / 1e6,
        mev_per_s_median: events as f64 / median / 1e6,
        mpix_steps_per_s: pixel_steps / best / 1e6,
        events_per_pixel_step: events as f64 / pixel_steps.max(1.0),
        cpu_mev_per_s,
    })
}

/// What one run measured.
struct Run {
    steps: u64,
    events: u64,
    /// Wall-clock simulation time.
    wall: Duration,
    /// CPU time of this thread spent simulating (`None` where the clock is unavailable).
    cpu: Option<Duration>,
}

/// Adds the thread CPU time since `since` to `total` (when both clocks read).
fn add_cpu_since(total: &mut Option<Duration>, since: Option<Duration>) {
    if let (Some(t), Some(a), Some(b)) = (total.as_mut(), since, crate::cpu_time::thread()) {
        *t += b.saturating_sub(a);
    }
}

/// One run of a case.
fn run_once(case: &EventBenchCase) -> Result<Run, EventSimError> {
    let texture = MovingTexture::new(case.width, case.height, case.speed_px_per_s, 42);
    let mut sim = EventSimulator::new(case.width, case.height, case.config.clone())?;
    // Consumers drain the buffer between frames; so does the benchmark.
    let mut out = EventBuffer::new();
    let mut run = Run {
        steps: 0,
        events: 0,
        wall: Duration::ZERO,
        cpu: crate::cpu_time::thread().map(|_| Duration::ZERO),
    };
    match case.step_us {
        Some(step) => {
            sim.reset(0, &texture.frame(0))?;
            let mut t = 0;
            while t < case.duration_us {
                t = (t + step.max(1)).min(case.duration_us);
                let frame = texture.frame(t);
                out.clear();
                let (start, cpu) = (Instant::now(), crate::cpu_time::thread());
                run.events += sim.advance(t, &frame, &mut out)? as u64;
                run.wall += start.elapsed();
                add_cpu_since(&mut run.cpu, cpu);
                run.steps += 1;
            }
        }
        None => {
            // The driver renders as it goes: its CPU time minus the renders' is the simulation's.
            let mut render_cpu = crate::cpu_time::thread().map(|_| Duration::ZERO);
            let cpu = crate::cpu_time::thread();
            let stats = simulate_adaptive(
                &mut sim,
                |t| {
                    let since = crate::cpu_time::thread();
                    let frame = texture.frame(t);
                    add_cpu_since(&mut render_cpu, since);
                    Ok::<_, std::convert::Infallible>(frame)
                },
                0,
                case.duration_us,
                &case.adaptive,
                &mut out,
            )?;
            add_cpu_since(&mut run.cpu, cpu);
            if let (Some(total), Some(render)) = (run.cpu.as_mut(), render_cpu) {
                *total = total.saturating_sub(render);
            }
            run.events = stats.events;
            run.steps = stats.steps;
            run.wall = stats.sim_time;
        }
    }
    Ok(run)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn three_cases_per_thread_count_each_measured_once() {
        let config = EventBenchConfig {
            width: 32,
            height: 16,
            duration_us: 2_000,
            step_us: 1_000,
            speed_px_per_s: 1_000.0,
            threads: vec![1, 1, 2],
            repeats: 1,
        };
        let all = cases(&config);
        let shape: Vec<(usize, Option<i64>)> = all.iter().map(|c| (c.threads, c.step_us)).collect();
        assert_eq!(
            shape,
            [
                (1, Some(1_000)),
                (1, Some(1_000)),
                (1, None),
                (2, Some(1_000)),
                (2, Some(1_000)),
                (2, None),
            ]
        );
        assert!(all[1].name.starts_with("noisy"));
        let results = run(&EventBenchConfig {
            threads: vec![1],
            ..config
        })
        .unwrap();
        let names: Vec<&str> = results.iter().map(|r| r.name.as_str()).collect();
        let want: Vec<&str> = all[..3].iter().map(|c| c.name.as_str()).collect();
        assert_eq!(names, want);
    }

    #[test]
    fn texture_moves_at_the_configured_speed() {
        // 1000 px/s straight down: after 3 ms, row y shows what row y + 3 showed at 0.
        let vertical = MovingTexture {
            velocity: (0.0, 1000.0),
            ..MovingTexture::new(64, 48, 0.0, 1)
        };
        let f0 = vertical.frame(0);
        let f3 = vertical.frame(3000);
        for y in 0..40 {
            assert_eq!(f3.row(y), f0.row(y + 3));
        }
        let tex = MovingTexture::new(256, 192, 2000.0, 1);
        assert!((tex.velocity.0.hypot(tex.velocity.1) - 2000.0).abs() < 1e-9);
        // Positive everywhere, with real contrast (log range of more than 2).
        let data = tex.frame(12_345).into_vec();
        let (lo, hi) = data
            .iter()
            .fold((f32::MAX, f32::MIN), |(lo, hi), &v| (lo.min(v), hi.max(v)));
        assert!(lo > 0.0 && (hi / lo).ln() > 2.0, "range {lo} .. {hi}");
    }
}
