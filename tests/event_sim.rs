//! Event simulator (issue 4, item 3) on hand-made frame sequences: events reproduce the log
//! change, counts and times match analytic ramps and edges, output is deterministic and
//! refractory-clean, and nothing breaks at 2^40 µs, at black or saturated pixels, at extreme
//! contrast or over hours.
use evshutter::bench::events::MovingTexture;
use evshutter::image::FloatImage;
use evshutter::rig::formats::file::{EventReader, OpenOptions};
use evshutter::rig::{EventBuffer, Geometry, TriggerEvent};
use evshutter::sim::events::{
    centred_homography, log_intensity, resample_to_event_sensor, simulate_adaptive, write_evt3,
    AdaptiveConfig, EventSimConfig, EventSimulator,
};

/// Resets on the first frame and advances through the rest.
fn run(sim: &mut EventSimulator, frames: &[(i64, FloatImage)]) -> EventBuffer {
    let mut out = EventBuffer::new();
    sim.reset(frames[0].0, &frames[0].1).unwrap();
    for (t, f) in &frames[1..] {
        sim.advance(*t, f, &mut out).unwrap();
    }
    out
}

/// The stream is time-sorted, inside the sensor and inside `[t0, t1]`.
fn assert_valid(events: &EventBuffer, g: Geometry, t0: i64, t1: i64) {
    events.check_consistent().unwrap();
    assert_eq!(
        events.as_slice().first_unsorted(),
        None,
        "backward timestamp"
    );
    for i in 0..events.len() {
        assert!(g.contains(events.x[i], events.y[i]));
        assert!(
            (t0..=t1).contains(&events.t[i]),
            "t {} outside",
            events.t[i]
        );
    }
}

/// Events of each pixel, in stream order, as (t, on).
fn per_pixel(events: &EventBuffer, width: usize, height: usize) -> Vec<Vec<(i64, bool)>> {
    let mut px = vec![Vec::new(); width * height];
    for i in 0..events.len() {
        px[events.y[i] as usize * width + events.x[i] as usize].push((events.t[i], events.on[i]));
    }
    px
}

fn texture_frames(
    w: usize,
    h: usize,
    speed: f64,
    n: usize,
    step: i64,
    t0: i64,
) -> Vec<(i64, FloatImage)> {
    let tex = MovingTexture::new(w, h, speed, 9);
    (0..=n as i64)
        .map(|k| (t0 + k * step, tex.frame(k * step)))
        .collect()
}

#[test]
fn summed_events_reproduce_the_log_change_within_one_threshold() {
    let (w, h) = (48, 32);
    let config = EventSimConfig {
        contrast_pos: 0.2,
        contrast_neg: 0.3,
        threshold_sigma: 0.05,
        ..EventSimConfig::clean().with_seed(5)
    };
    let mut frames = texture_frames(w, h, 3000.0, 40, 1000, 0);
    // Column 0 black throughout, column 1 switching between black and very bright.
    for (k, (_, f)) in frames.iter_mut().enumerate() {
        for y in 0..h {
            f.pixel_mut(0, y)[0] = 0.0;
            f.pixel_mut(1, y)[0] = if k % 3 == 1 { 1e4 } else { 0.0 };
        }
    }
    let mut sim = EventSimulator::new(w, h, config.clone()).unwrap();
    let events = run(&mut sim, &frames);
    assert_valid(&events, sim.geometry(), 0, 40_000);
    assert!(events.len() > 20 * w * h, "only {} events", events.len());
    let eps = config.log_eps as f32;
    let px = per_pixel(&events, w, h);
    for y in 0..h {
        for x in 0..w {
            let (c_pos, c_neg) = sim.thresholds(x, y);
            let list = &px[y * w + x];
            let on = list.iter().filter(|e| e.1).count() as f64;
            let off = list.len() as f64 - on;
            let l0 = log_intensity(frames[0].1.pixel(x, y)[0], eps) as f64;
            let l1 = log_intensity(frames[40].1.pixel(x, y)[0], eps) as f64;
            let residual = (l1 - l0) - (on * c_pos - off * c_neg);
            assert!(
                residual > -c_neg - 1e-5 && residual < c_pos + 1e-5,
                "pixel ({x}, {y}): change {} vs events {on} ON, {off} OFF → residual {residual}",
                l1 - l0
            );
        }
    }
    // The black column never fires. The switching one fires ⌊Δ/C⌋ ON events per switch up,
    // or one fewer where the OFF events before left its reference up to a threshold higher.
    assert!(px[0].is_empty() && px[w * 5].is_empty());
    let jump = (log_intensity(1e4, eps) - log_intensity(0.0, eps)) as f64;
    let (c_pos, _) = sim.thresholds(1, 0);
    let ups = (0..=40).filter(|k| k % 3 == 1).count() as f64;
    let per_up = (jump / c_pos).floor();
    let on = px[1].iter().filter(|e| e.1).count() as f64;
    assert!(
        on <= ups * per_up && on >= ups * (per_up - 1.0),
        "{on} ON events"
    );
}

#[test]
fn linear_ramps_give_the_analytic_counts_and_times() {
    // Pixel p's log intensity moves linearly by (n_p + ½) thresholds over T; frames at irregular
    // times sample it exactly, so it must fire exactly n_p times, the k-th at k·T/(n_p + ½).
    let (w, h) = (16, 8);
    let (c_pos, c_neg) = (0.25, 0.2);
    let config = EventSimConfig {
        contrast_pos: c_pos,
        contrast_neg: c_neg,
        ..EventSimConfig::clean()
    };
    let eps = config.log_eps;
    let total = 10_000i64;
    let times = [0i64, 137, 1000, 2345, 2346, 5000, 7777, 9001, 10_000];
    let plan = |p: usize| -> (usize, bool) { (p % 13 + 1, p.is_multiple_of(2)) };
    let log_at = |p: usize, t: i64| -> f64 {
        let (n, up) = plan(p);
        let c = if up { c_pos } else { c_neg };
        let change = (n as f64 + 0.5) * c * t as f64 / total as f64;
        if up {
            (0.01f64).ln() + change
        } else {
            -change
        }
    };
    for offset in [0i64, 1 << 40, -(1 << 40), 3 << 40] {
        let frames: Vec<(i64, FloatImage)> = times
            .iter()
            .map(|&t| {
                let img = FloatImage::from_fn(w, h, 1, |x, y, v| {
                    v[0] = (log_at(y * w + x, t).exp() - eps) as f32;
                })
                .unwrap();
                (offset + t, img)
            })
            .collect();
        let mut sim = EventSimulator::new(w, h, config.clone()).unwrap();
        let events = run(&mut sim, &frames);
        assert_valid(&events, sim.geometry(), offset, offset + total);
        let px = per_pixel(&events, w, h);
        for (p, list) in px.iter().enumerate() {
            let (n, up) = plan(p);
            assert_eq!(list.len(), n, "pixel {p} at offset {offset}");
            for (k, &(t, on)) in list.iter().enumerate() {
                assert_eq!(on, up);
                let exact = (k + 1) as f64 * total as f64 / (n as f64 + 0.5);
                let got = (t - offset) as f64;
                assert!(
                    (got - exact).abs() <= 1.0,
                    "pixel {p} event {k}: {got} vs {exact}"
                );
            }
        }
    }
}

fn on_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}

#[test]
fn output_is_deterministic_per_seed_and_independent_of_threads() {
    let (w, h) = (64, 48);
    let frames = texture_frames(w, h, 2000.0, 30, 1000, 5_000);
    let simulate = |seed: u64, threads: usize| {
        on_pool(threads, || {
            let mut sim =
                EventSimulator::new(w, h, EventSimConfig::noisy().with_seed(seed)).unwrap();
            run(&mut sim, &frames)
        })
    };
    let a = simulate(11, 1);
    assert!(a.len() > 10_000);
    assert_eq!(a, simulate(11, 1));
    assert_eq!(a, simulate(11, 2));
    assert_eq!(a, simulate(11, 3));
    let b = simulate(12, 2);
    assert_ne!(a, b);
    // Same scene, other mismatch and noise: similar activity.
    let ratio = a.len() as f64 / b.len() as f64;
    assert!((0.9..1.1).contains(&ratio), "ratio {ratio}");
}

#[test]
fn no_pixel_fires_twice_within_the_refractory_period() {
    let (w, h) = (48, 32);
    let frames = texture_frames(w, h, 8000.0, 40, 500, 0);
    let count = |config: EventSimConfig| {
        let mut sim = EventSimulator::new(w, h, config).unwrap();
        let events = run(&mut sim, &frames);
        let mut closest = i64::MAX;
        for list in per_pixel(&events, w, h) {
            for pair in list.windows(2) {
                closest = closest.min(pair[1].0 - pair[0].0);
            }
        }
        (events.len(), closest)
    };
    let (free, closest_free) = count(EventSimConfig::clean());
    // Without a refractory period some pixels fire well within 300 µs.
    assert!(closest_free < 200, "closest {closest_free}");
    let refractory = |config: EventSimConfig| EventSimConfig {
        refractory_us: 300,
        ..config
    };
    let (n, closest) = count(refractory(EventSimConfig::clean()));
    assert!(closest >= 300, "events {closest} µs apart");
    // About 7 % of this scene's events come less than 300 µs after the previous one.
    assert!(
        n < free * 97 / 100,
        "refractory dropped too little: {n} vs {free}"
    );
    let noisy = EventSimConfig {
        shot_noise_hz: 50.0,
        ..EventSimConfig::noisy()
    };
    let (_, closest) = count(refractory(noisy));
    assert!(closest >= 300, "noisy: events {closest} µs apart");
}

#[test]
fn three_channel_frames_are_simulated_by_their_luminance() {
    let (w, h) = (32, 24);
    let grey = texture_frames(w, h, 3000.0, 10, 1000, 0);
    let rgb: Vec<(i64, FloatImage)> = grey
        .iter()
        .map(|(t, f)| {
            let img = FloatImage::from_fn(w, h, 3, |x, y, p| {
                let v = f.pixel(x, y)[0];
                p.copy_from_slice(&[v * 1.3, v * 0.9, v * 0.7]);
            })
            .unwrap();
            (*t, img)
        })
        .collect();
    let lum: Vec<(i64, FloatImage)> = rgb.iter().map(|(t, f)| (*t, f.luminance())).collect();
    let config = EventSimConfig::noisy();
    let a = run(
        &mut EventSimulator::new(w, h, config.clone()).unwrap(),
        &rgb,
    );
    let b = run(&mut EventSimulator::new(w, h, config).unwrap(), &lum);
    assert!(!a.is_empty());
    assert_eq!(a, b);
}

#[test]
fn extreme_values_and_contrast_stay_finite_and_ordered() {
    // Each pixel cycles through black, negative, denormal, f32::MAX and ordinary values, with
    // steps of 1 µs and of hours.
    let (w, h) = (8, 4);
    let values = [
        0.0f32,
        -5.0,
        1e-42,
        f32::MIN_POSITIVE,
        1e-30,
        1.0,
        1e30,
        f32::MAX,
        0.0,
        0.5,
    ];
    let times = [
        1i64 << 40,
        (1 << 40) + 1,
        (1 << 40) + 2,
        (1 << 40) + 3_600_000_000,
        (1 << 40) + 3_600_000_001,
        (1 << 40) + 7_200_000_000,
        (1 << 40) + 7_200_000_007,
        (1 << 40) + 7_200_000_008,
    ];
    for config in [EventSimConfig::clean(), EventSimConfig::noisy()] {
        let mut sim = EventSimulator::new(w, h, config).unwrap();
        let frames: Vec<(i64, FloatImage)> = times
            .iter()
            .enumerate()
            .map(|(k, &t)| {
                let img = FloatImage::from_fn(w, h, 1, |x, y, p| {
                    p[0] = values[(x + 3 * y + k) % values.len()];
                })
                .unwrap();
                (t, img)
            })
            .collect();
        let events = run(&mut sim, &frames);
        assert_valid(&events, sim.geometry(), times[0], times[7]);
        for y in 0..h {
            for x in 0..w {
                assert!(sim.reference_log(x, y).is_finite());
            }
        }
        // 0 → f32::MAX in one µs is ln(3.4e38 / 1e-3) ≈ 95.6 log units: hundreds of events.
        assert!(events.len() > 10_000, "{} events", events.len());
    }
}

#[test]
fn hours_long_sequences_with_noise_and_large_steps_stay_ordered() {
    let (w, h) = (8, 8);
    let config = EventSimConfig {
        shot_noise_hz: 0.2,
        ..EventSimConfig::noisy()
    };
    let mut sim = EventSimulator::new(w, h, config).unwrap();
    let t0 = 1i64 << 40;
    let hours = 3;
    let step = 600_000_000; // 10 minutes
    let n = hours * 6;
    let frames: Vec<(i64, FloatImage)> = (0..=n)
        .map(|k| {
            let t = k * step;
            let phase = t as f64 / 3.6e9 * std::f64::consts::TAU;
            let img = FloatImage::from_fn(w, h, 1, |x, y, p| {
                p[0] = (0.2 * (2.0 * (phase + 0.3 * (x + y) as f64).sin()).exp()) as f32;
            })
            .unwrap();
            (t0 + t, img)
        })
        .collect();
    let events = run(&mut sim, &frames);
    assert_valid(&events, sim.geometry(), t0, t0 + n * step);
    // Noise over 3 h: 0.2 Hz shot + 0.1 Hz leak per pixel is about 1 000 events per pixel.
    let per_pixel_mean = events.len() as f64 / (w * h) as f64;
    assert!(
        (500.0..5000.0).contains(&per_pixel_mean),
        "{per_pixel_mean}"
    );
    for y in 0..h {
        for x in 0..w {
            assert!(sim.reference_log(x, y).is_finite());
        }
    }
}

#[test]
fn shot_noise_and_leak_have_their_configured_rates() {
    let (w, h) = (32, 32);
    let static_frame = FloatImage::filled(w, h, 1, 0.3).unwrap();
    let simulate = |config: EventSimConfig| {
        let mut sim = EventSimulator::new(w, h, config).unwrap();
        let mut out = EventBuffer::new();
        sim.reset(0, &static_frame).unwrap();
        for k in 1..=100 {
            sim.advance(k * 1_000_000, &static_frame, &mut out).unwrap();
        }
        out
    };
    let pixels = (w * h) as f64;
    let shot = simulate(EventSimConfig {
        shot_noise_hz: 2.0,
        ..EventSimConfig::clean()
    });
    // 2 Hz × 100 s × 1024 pixels = 204 800 (Poisson σ 0.2 %).
    let expected = 2.0 * 100.0 * pixels;
    assert!(
        (shot.len() as f64 / expected - 1.0).abs() < 0.02,
        "{} shot events",
        shot.len()
    );
    let on = shot.on.iter().filter(|&&o| o).count() as f64 / shot.len() as f64;
    assert!((on - 0.5).abs() < 0.01, "ON fraction {on}");
    let leak = simulate(EventSimConfig {
        leak_hz: 1.0,
        ..EventSimConfig::clean()
    });
    // 1 Hz × 100 s per pixel, rates spread log-normally by 0.1 decades (mean factor 1.027).
    let expected = 100.0 * pixels * 1.027;
    assert!(
        (leak.len() as f64 / expected - 1.0).abs() < 0.04,
        "{} leak events",
        leak.len()
    );
    assert!(leak.on.iter().all(|&o| o), "leak events are ON");
}

/// A bright half-plane whose edge moves right at `speed` px/µs from `e0`, rendered with exact
/// pixel coverage (box filter), so a pixel's intensity rises linearly while the edge crosses it.
fn edge_frame(w: usize, h: usize, lo: f64, hi: f64, e0: f64, speed: f64, t: i64) -> FloatImage {
    let e = e0 + speed * t as f64;
    FloatImage::from_fn(w, h, 1, |x, _, p| {
        let cover = (e - (x as f64 - 0.5)).clamp(0.0, 1.0);
        p[0] = (lo + (hi - lo) * cover) as f32;
    })
    .unwrap()
}

#[test]
fn adaptive_sampling_gives_exact_times_under_fast_motion() {
    let (w, h) = (64, 2);
    // 10 000 px/s: 100 µs per pixel. The steepest log change, as the edge enters a pixel, is
    // (hi − lo)·speed/lo ≈ 0.09 per µs, so 1 µs steps keep it under the bound of 0.1.
    let (lo, hi, e0, speed) = (0.1, 1.0, 2.0, 0.01);
    let t_end = 3000;
    let config = EventSimConfig::clean();
    let (c, eps) = (config.contrast_pos, config.log_eps);
    let render = |t: i64| Ok::<_, std::convert::Infallible>(edge_frame(w, h, lo, hi, e0, speed, t));
    // Analytic crossing times of pixel x: the k-th ON event where lo + (hi − lo)·cover reaches
    // (lo + eps)·e^{kC} − eps.
    let n_expected = (((hi + eps) / (lo + eps)).ln() / c).floor() as usize;
    let analytic = |x: usize, k: usize| {
        let level = (lo + eps) * (k as f64 * c).exp() - eps;
        let cover = (level - lo) / (hi - lo);
        (x as f64 - 0.5 + cover - e0) / speed
    };
    let worst_error = |events: &EventBuffer| {
        let px = per_pixel(events, w, h);
        let mut worst = 0.0f64;
        // Pixels the edge crosses completely (row 0).
        for (x, list) in px.iter().enumerate().take(32).skip(3) {
            assert_eq!(list.len(), n_expected, "pixel {x}");
            for (k, &(t, on)) in list.iter().enumerate() {
                assert!(on);
                worst = worst.max((t as f64 - analytic(x, k + 1)).abs());
            }
        }
        worst
    };
    let adaptive = AdaptiveConfig {
        max_log_step: 0.1,
        min_step_us: 1,
        max_step_us: 1000,
    };
    let mut sim = EventSimulator::new(w, h, config.clone()).unwrap();
    let mut events = EventBuffer::new();
    let stats = simulate_adaptive(&mut sim, render, 0, t_end, &adaptive, &mut events).unwrap();
    assert_valid(&events, sim.geometry(), 0, t_end);
    let err = worst_error(&events);
    assert!(err <= 1.0, "adaptive: worst timing error {err} µs");
    assert!(stats.bisections > 0);
    assert_eq!(stats.steps_over_bound, 0);
    assert!(stats.max_log_change <= 0.1);
    // Every rendered frame is used once: the reset frame and one per step.
    assert_eq!(stats.samples_rendered, stats.steps + 1);
    assert_eq!(stats.events, events.len() as u64);
    assert_eq!(sim.time_us(), Some(t_end));

    // The same scene at 1 ms frames (10 px per frame): right counts, times off by far more.
    let frames: Vec<(i64, FloatImage)> = (0..=3)
        .map(|k| (k * 1000, edge_frame(w, h, lo, hi, e0, speed, k * 1000)))
        .collect();
    let fixed = run(
        &mut EventSimulator::new(w, h, config.clone()).unwrap(),
        &frames,
    );
    let err = worst_error(&fixed);
    assert!(err > 100.0, "fixed 1 ms frames: worst error only {err} µs");

    // Two chained calls continue where the first stopped, without re-rendering its end.
    let mut sim = EventSimulator::new(w, h, config).unwrap();
    let mut chained = EventBuffer::new();
    simulate_adaptive(&mut sim, render, 0, 1500, &adaptive, &mut chained).unwrap();
    let second = simulate_adaptive(&mut sim, render, 1500, t_end, &adaptive, &mut chained).unwrap();
    assert_eq!(second.samples_rendered, second.steps);
    assert_valid(&chained, sim.geometry(), 0, t_end);
    assert!(worst_error(&chained) <= 1.0);
    // A call that does not start where the simulator stands is refused.
    assert!(simulate_adaptive(&mut sim, render, 0, 10, &adaptive, &mut chained).is_err());
}

#[test]
fn evt3_file_round_trips_the_simulated_stream() {
    let (w, h) = (64, 48);
    let t0 = 1i64 << 40;
    let frames = texture_frames(w, h, 3000.0, 20, 1000, t0);
    let mut sim = EventSimulator::new(w, h, EventSimConfig::noisy()).unwrap();
    let events = run(&mut sim, &frames);
    assert!(events.len() > 10_000);
    // Exposure triggers at each frame time, as a frame camera's strobe would give.
    let triggers: Vec<TriggerEvent> = frames
        .iter()
        .flat_map(|(t, _)| {
            [
                TriggerEvent {
                    t: *t,
                    channel: 0,
                    rising: true,
                },
                TriggerEvent {
                    t: *t + 300,
                    channel: 0,
                    rising: false,
                },
            ]
        })
        .collect();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sim.raw");
    write_evt3(&path, sim.geometry(), &events, &triggers).unwrap();
    let mut reader = EventReader::open(&path, &OpenOptions::default()).unwrap();
    assert_eq!(reader.geometry(), Some(sim.geometry()));
    let (back, back_triggers) = reader.read_all().unwrap();
    assert_eq!(back, events);
    assert_eq!(back_triggers, triggers);
}

#[test]
fn misaligned_event_sensor_sees_the_frame_through_its_homography() {
    // A pulsing blob at a known place of the RGB frame: events of the 120×90 event sensor,
    // rotated, scaled and shifted against the frame, cluster where the homography says.
    let (fw, fh) = (200, 150);
    let (ew, eh) = (120, 90);
    let (bu, bv) = (118.3, 61.7);
    let hm = centred_homography((ew, eh), (fw, fh), 1.5, 0.2, (4.0, -3.0));
    let mut sim = EventSimulator::new(ew, eh, EventSimConfig::clean()).unwrap();
    let mut events = EventBuffer::new();
    for k in 0..=20i64 {
        let gain = 1.0 + 3.0 * (k as f64 * 0.7).sin().powi(2);
        let rgb = FloatImage::from_fn(fw, fh, 3, |x, y, p| {
            let r2 = (x as f64 - bu).powi(2) + (y as f64 - bv).powi(2);
            let v = (0.1 + gain * (-r2 / 18.0).exp()) as f32;
            p.copy_from_slice(&[v, v, v]);
        })
        .unwrap();
        let luma = resample_to_event_sensor(&rgb, hm, ew, eh).unwrap();
        if k == 0 {
            sim.reset(0, &luma).unwrap();
        } else {
            sim.advance(k * 1000, &luma, &mut events).unwrap();
        }
    }
    assert_valid(&events, sim.geometry(), 0, 20_000);
    assert!(events.len() > 500);
    let n = events.len() as f64;
    let ex = events.x.iter().map(|&x| x as f64).sum::<f64>() / n;
    let ey = events.y.iter().map(|&y| y as f64).sum::<f64>() / n;
    let (u, v) = hm.apply(ex, ey);
    assert!(
        (u - bu).abs() < 0.5 && (v - bv).abs() < 0.5,
        "centroid maps to ({u}, {v})"
    );
}
