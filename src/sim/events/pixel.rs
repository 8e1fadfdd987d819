//! One pixel over one interval: exact threshold crossings of linearly interpolated log
//! intensity, refractory period, leak and shot noise.
//!
//! Within an interval `[t_a, t_b]` both the log intensity `L` (linear interpolation between the
//! two samples) and the reference (constant, or drifting down at the leak rate) are linear in
//! time, so their difference `D = L − ref` is linear too. An ON event fires each time `D` reaches
//! `+c_pos` and an OFF event each time it reaches `−c_neg`; the reference then moves to the
//! crossing level (`D` drops by `c_pos` or rises by `c_neg`). The k-th crossing of a segment is
//! found in closed form from the segment start, so thousands of crossings in one interval do not
//! accumulate rounding. Between intervals `−c_neg < D < c_pos` holds, which is why a pixel whose
//! `D` at `t_b` is still inside the band cannot have crossed: the simulator's fast path needs
//! only `L(t_b)` and the reference, and calls [`step`] for the others.
use crate::synthetic::SplitMix64;

use super::random::exponential_wait_us;

/// No event yet: the refractory check passes for any time.
pub(crate) const NEVER: i64 = i64::MIN;

/// A pixel's state and parameters for one [`step`], copied out of the simulator's columns.
#[derive(Clone, Debug)]
pub(crate) struct Pixel {
    /// Reference level at `t_a` (log units); updated to `t_b`.
    pub ref_log: f64,
    /// Log intensity at `t_a` and `t_b`.
    pub log_a: f64,
    pub log_b: f64,
    pub c_pos: f64,
    pub c_neg: f64,
    /// Downward drift of the reference, log units per µs.
    pub leak_per_us: f64,
    /// Time of the last emitted event (refractory period), or [`NEVER`].
    pub last_event_us: i64,
    /// Time of the next shot-noise event, `i64::MAX` when there is none.
    pub next_shot_us: i64,
}

/// An event before it is placed in the time-sorted output.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct RawEvent {
    pub t: i64,
    pub x: u16,
    pub y: u16,
    pub on: bool,
}

/// The interval every pixel of one step shares.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Interval {
    pub t_a: i64,
    pub t_b: i64,
    pub dt: f64,
    pub inv_dt: f64,
    pub refractory_us: i64,
    /// Shot-noise rate, events per µs per pixel.
    pub shot_per_us: f64,
}

impl Interval {
    pub fn new(t_a: i64, t_b: i64, refractory_us: i64, shot_per_us: f64) -> Self {
        let dt = (t_b - t_a) as f64;
        Self {
            t_a,
            t_b,
            dt,
            inv_dt: 1.0 / dt,
            refractory_us,
            shot_per_us,
        }
    }

    /// Absolute µs of interval position `s` ∈ [0, 1], rounded to the nearest µs and kept within
    /// `[lo, hi]` (the integer bounds of the current segment, so rounding never reorders).
    #[inline]
    fn time_at(&self, s: f64, lo: i64, hi: i64) -> i64 {
        // s ≥ 0, so adding ½ and truncating rounds to nearest (without SSE4.1, `round` is a
        // libm call per event).
        let t = self.t_a + (s * self.dt + 0.5) as i64;
        t.clamp(lo, hi)
    }
}

/// Emits an event unless the pixel is refractory; returns whether it was emitted.
#[inline]
fn emit(
    px: &mut Pixel,
    t: i64,
    on: bool,
    (x, y): (u16, u16),
    iv: &Interval,
    out: &mut Vec<RawEvent>,
) -> bool {
    if t.saturating_sub(px.last_event_us) >= iv.refractory_us {
        out.push(RawEvent { t, x, y, on });
        px.last_event_us = t;
        true
    } else {
        false
    }
}

/// Advances one pixel from `t_a` to `t_b`, appending its events in time order. `rng` is the
/// pixel's noise stream (needed only when `next_shot_us` falls in the interval).
pub(crate) fn step(
    px: &mut Pixel,
    rng: Option<&mut SplitMix64>,
    iv: &Interval,
    at: (u16, u16),
    out: &mut Vec<RawEvent>,
) {
    let leak = px.leak_per_us * iv.dt;
    // Change of D over the whole interval (per unit of s = (t − t_a)/dt).
    let slope = (px.log_b - px.log_a) + leak;
    let (c_pos, c_neg) = (px.c_pos, px.c_neg);
    let mut rng = rng;
    let mut s0 = 0.0;
    let mut t0 = iv.t_a;
    let mut d0 = px.log_a - px.ref_log;
    loop {
        let shot = px.next_shot_us <= iv.t_b && rng.is_some();
        let (s1, t1) = if shot {
            let t = px.next_shot_us;
            ((t - iv.t_a) as f64 * iv.inv_dt, t)
        } else {
            (1.0, iv.t_b)
        };
        let d1 = d0 + slope * (s1 - s0);
        // Counts are floors of positive ratios: truncation (`as`) is the floor there.
        if slope > 0.0 && d1 >= c_pos {
            let n = (d1 / c_pos) as u64;
            let inv = 1.0 / slope;
            for k in 1..=n {
                let s = s0 + (k as f64 * c_pos - d0) * inv;
                let t = iv.time_at(s, t0, t1);
                emit(px, t, true, at, iv, out);
            }
            d0 = d1 - n as f64 * c_pos;
        } else if slope < 0.0 && d1 <= -c_neg {
            let n = (-d1 / c_neg) as u64;
            let inv = 1.0 / slope;
            for k in 1..=n {
                let s = s0 + (-(k as f64) * c_neg - d0) * inv;
                let t = iv.time_at(s, t0, t1);
                emit(px, t, false, at, iv, out);
            }
            d0 = d1 + n as f64 * c_neg;
        } else {
            d0 = d1;
        }
        s0 = s1;
        t0 = t1;
        let Some(rng) = rng.as_deref_mut().filter(|_| shot) else {
            break;
        };
        // A shot-noise event trips the comparator: the pixel resets to the current level.
        let on = rng.next_u64() & 1 == 1;
        if emit(px, t1, on, at, iv, out) {
            d0 = 0.0;
        }
        px.next_shot_us = t1.saturating_add(exponential_wait_us(rng, iv.shot_per_us));
    }
    px.ref_log = px.log_b - d0;
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pixel(c_pos: f64, c_neg: f64) -> Pixel {
        Pixel {
            ref_log: 0.0,
            log_a: 0.0,
            log_b: 0.0,
            c_pos,
            c_neg,
            leak_per_us: 0.0,
            last_event_us: NEVER,
            next_shot_us: i64::MAX,
        }
    }

    fn run(p: &mut Pixel, log_b: f64, t_a: i64, t_b: i64, refr: i64) -> Vec<RawEvent> {
        let mut out = Vec::new();
        p.log_b = log_b;
        step(
            p,
            None,
            &Interval::new(t_a, t_b, refr, 0.0),
            (0, 0),
            &mut out,
        );
        p.log_a = log_b;
        out
    }

    fn times(ev: &[RawEvent]) -> Vec<i64> {
        ev.iter().map(|e| e.t).collect()
    }

    #[test]
    fn crossings_are_at_exact_interpolated_times() {
        // D rises 0 → 1.0 over 1000 µs: crossings of 0.25 at 250, 500, 750, 1000 µs.
        let mut p = pixel(0.25, 0.25);
        let ev = run(&mut p, 1.0, 0, 1000, 0);
        assert_eq!(times(&ev), vec![250, 500, 750, 1000]);
        assert!(ev.iter().all(|e| e.on));
        assert!((p.ref_log - 1.0).abs() < 1e-12);
        // Falling 1.0 → 0.3 with c_neg 0.3: crossings at levels 0.7 and 0.4, after 3/7 and 6/7
        // of 700 µs; the reference ends at 0.4.
        let mut p = pixel(0.25, 0.3);
        p.log_a = 1.0;
        p.ref_log = 1.0;
        let ev = run(&mut p, 0.3, 1000, 1700, 0);
        assert_eq!(times(&ev), vec![1300, 1600]);
        assert!(ev.iter().all(|e| !e.on));
        assert!((p.ref_log - 0.4).abs() < 1e-12);
    }

    #[test]
    fn reference_carries_between_intervals() {
        // 0.16 per 100 µs step with threshold 0.2: levels 0.2, 0.4, 0.6 are reached a quarter,
        // half and three quarters into steps 2, 3 and 4.
        let mut p = pixel(0.2, 0.2);
        let mut all = Vec::new();
        for k in 1..=4 {
            all.extend(run(&mut p, 0.16 * k as f64, (k - 1) * 100, k * 100, 0));
        }
        assert_eq!(times(&all), vec![125, 250, 375]);
    }

    #[test]
    fn refractory_drops_events_but_moves_the_reference() {
        let mut p = pixel(0.125, 0.125);
        // Eight crossings 10 µs apart; with 25 µs refractory every third is kept.
        let ev = run(&mut p, 1.0, 0, 80, 25);
        assert_eq!(times(&ev), vec![10, 40, 70]);
        assert!((p.ref_log - 1.0).abs() < 1e-12);
    }

    #[test]
    fn leak_makes_a_static_pixel_fire_on_events() {
        let mut p = pixel(0.2, 0.2);
        // 0.2 log units per 10 000 µs.
        p.leak_per_us = 2e-5;
        let ev = run(&mut p, 0.0, 0, 35_000, 0);
        assert_eq!(times(&ev), vec![10_000, 20_000, 30_000]);
        assert!(ev.iter().all(|e| e.on));
        // The reference drifted 0.7 down and came back 0.6 with the events.
        assert!((p.ref_log + 0.1).abs() < 1e-12);
    }

    #[test]
    fn shot_noise_resets_the_pixel_and_reorders_nothing() {
        // D rises 0 → 0.5 over 1000 µs (threshold 0.2, crossing due at 400 µs); a shot at 300 µs
        // resets D to 0, so the crossing moves to 300 + 400 = 700 µs.
        let mut p = pixel(0.2, 0.2);
        p.next_shot_us = 300;
        p.log_b = 0.5;
        let mut rng = SplitMix64::new(3);
        let mut out = Vec::new();
        // Rate 1e-9 per µs: the next shot lies far beyond the interval.
        step(
            &mut p,
            Some(&mut rng),
            &Interval::new(0, 1000, 0, 1e-9),
            (4, 5),
            &mut out,
        );
        assert_eq!(times(&out), vec![300, 700]);
        assert!(out[1].on);
        assert!(p.next_shot_us > 1000);
        assert!((p.ref_log - 0.35).abs() < 1e-12);
    }
}
