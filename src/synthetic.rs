//! Deterministic synthetic event streams: for the demo, for tests that must run without
//! `../shared/data`, and for decoder benchmarks.
use evshutter_rig::{EventBuffer, Geometry, TriggerEvent};

/// The workspace's seeded generator, re-exported here for the benchmarks and tests that draw
/// synthetic data: the same stream on every machine, not cryptographic quality.
pub use evshutter_rig::rng::SplitMix64;

/// A dense stream as a busy EVK4 produces it under fast motion: at each microsecond several
/// rows fire runs of neighbouring pixels with one polarity (what EVT 3.0 vectors encode).
/// `fill` is the probability that a pixel of a run fires.
pub fn dense_stream(geometry: Geometry, events: usize, fill: f64, seed: u64) -> EventBuffer {
    let mut rng = SplitMix64::new(seed);
    let mut out = EventBuffer::with_capacity(events + 64);
    let mut t = 1_000_000i64;
    let threshold = (fill.clamp(0.0, 1.0) * u64::MAX as f64) as u64;
    while out.len() < events {
        t += 1;
        let rows = 1 + rng.below(8) as u16;
        let first_row = rng.below(geometry.height.saturating_sub(rows) as u64 + 1) as u16;
        for y in first_row..first_row + rows {
            let run = 8 + rng.below(57) as u16;
            let x0 = rng.below(geometry.width.saturating_sub(run) as u64 + 1) as u16;
            let on = rng.next_u64() & 1 == 1;
            for x in x0..x0 + run {
                if rng.next_u64() <= threshold {
                    out.push(x, y, t, on);
                }
            }
        }
    }
    out
}

/// A moving bright bar over a dark background, seen by an event sensor: ON events at its
/// leading edge, OFF events at its trailing edge, plus a GS-strobe-like trigger pair per frame.
pub fn moving_bar(
    geometry: Geometry,
    duration_us: i64,
    speed_px_per_s: f64,
    seed: u64,
) -> (EventBuffer, Vec<TriggerEvent>) {
    let mut rng = SplitMix64::new(seed);
    let mut events = EventBuffer::new();
    let width = geometry.width as f64;
    let bar = (width / 8.0).max(2.0);
    let mut last_lead = -1i64;
    for t in 0..duration_us {
        let lead = ((t as f64 * 1e-6 * speed_px_per_s) % (width + bar)) as i64;
        if lead == last_lead {
            continue;
        }
        last_lead = lead;
        let trail = lead - bar as i64;
        for (x, on) in [(lead, true), (trail, false)] {
            if x < 0 || x >= geometry.width as i64 {
                continue;
            }
            for y in 0..geometry.height {
                if rng.below(4) != 0 {
                    events.push(x as u16, y, t, on);
                }
            }
        }
    }
    let mut triggers = Vec::new();
    let mut t = 0;
    while t + 5_000 < duration_us {
        triggers.push(TriggerEvent {
            t,
            channel: 0,
            rising: true,
        });
        triggers.push(TriggerEvent {
            t: t + 5_000,
            channel: 0,
            rising: false,
        });
        t += 1_000_000 / 30;
    }
    (events, triggers)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dense_stream_is_sorted_in_bounds_and_reproducible() {
        let g = Geometry::new(1280, 720);
        let a = dense_stream(g, 10_000, 0.8, 7);
        let b = dense_stream(g, 10_000, 0.8, 7);
        assert_eq!(a, b);
        assert!(a.len() >= 10_000);
        assert_eq!(a.as_slice().first_unsorted(), None);
        assert!((0..a.len()).all(|i| g.contains(a.x[i], a.y[i])));
    }

    #[test]
    fn moving_bar_has_both_polarities_and_strobes() {
        let g = Geometry::new(64, 48);
        let (ev, tr) = moving_bar(g, 200_000, 500.0, 1);
        assert!(ev.on.iter().any(|&p| p) && ev.on.iter().any(|&p| !p));
        assert_eq!(ev.as_slice().first_unsorted(), None);
        assert_eq!(tr.len(), 12);
    }
}
