//! One pixel over one interval: exact threshold crossings of linearly interpolated log
//! intensity, refractory period, leak and shot noise.
//!
//! Within an interval `[t_a, t_b]` both the log intensity `L` (linear interpolation between the
//! two samples) and the reference (constant, or drifting down at the leak rate) are linear in
//! time, so their difference `D = L − ref` is linear too. An ON event fires each time `D` reaches
//! `+c_pos` and an OFF event each time it reaches `−c_neg`; the reference then moves to the
//! crossing level (`D` drops by `c_pos` or rises by `c_neg`). The k-th crossing of a segment is
//! found in closed form from the segment start, so thousands of crossings in one interval do not
//! accumulate rounding. Between intervals `−c_neg < D < c_pos` holds.
use crate::synthetic::SplitMix64;

use super::random::{exponential_wait_us, uniform};

/// No event yet: the refractory check passes for any time.
pub(crate) const NEVER: i64 = i64::MIN;

/// Everything a pixel remembers between intervals.
#[derive(Clone, Debug)]
pub(crate) struct PixelState {
    /// Reference level (log units); f64 so that hours of leak and millions of events do not
    /// drift it.
    pub ref_log: f64,
    /// Time of the last emitted event (refractory period), or [`NEVER`].
    pub last_event_us: i64,
    /// Time of the next shot-noise event, `i64::MAX` when there is no shot noise.
    pub next_shot_us: i64,
    /// Noise stream of this pixel (shot-noise arrivals and polarities, leak phase).
    pub rng: SplitMix64,
    /// Log intensity of the last sample.
    pub log_prev: f32,
    pub c_pos: f32,
    pub c_neg: f32,
    /// Downward drift of the reference, log units per µs.
    pub leak_per_us: f32,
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
        let t = self.t_a + (s * self.dt).round() as i64;
        t.clamp(lo, hi)
    }
}

/// Emits an event unless the pixel is refractory; returns whether it was emitted.
#[inline]
fn emit(
    state: &mut PixelState,
    t: i64,
    on: bool,
    x: u16,
    y: u16,
    iv: &Interval,
    out: &mut Vec<RawEvent>,
) -> bool {
    if t.saturating_sub(state.last_event_us) >= iv.refractory_us {
        out.push(RawEvent { t, x, y, on });
        state.last_event_us = t;
        true
    } else {
        false
    }
}

/// Advances one pixel to the sample `log_b` at `iv.t_b`, appending its events in time order.
#[inline(always)]
pub(crate) fn step(
    state: &mut PixelState,
    log_b: f32,
    iv: &Interval,
    x: u16,
    y: u16,
    out: &mut Vec<RawEvent>,
) {
    let l_a = state.log_prev as f64;
    let l_b = log_b as f64;
    let leak = state.leak_per_us as f64 * iv.dt;
    // Change of D over the whole interval (per unit of s = (t − t_a)/dt).
    let slope = (l_b - l_a) + leak;
    let d_a = l_a - state.ref_log;
    let d_b = d_a + slope;
    let c_pos = state.c_pos as f64;
    let c_neg = state.c_neg as f64;
    state.log_prev = log_b;
    if state.next_shot_us > iv.t_b && d_b < c_pos && d_b > -c_neg {
        // No crossing and no noise: most pixels of most steps.
        state.ref_log -= leak;
        return;
    }
    let mut s0 = 0.0;
    let mut t0 = iv.t_a;
    let mut d0 = d_a;
    loop {
        let shot = state.next_shot_us <= iv.t_b;
        let (s1, t1) = if shot {
            let t = state.next_shot_us;
            ((t - iv.t_a) as f64 * iv.inv_dt, t)
        } else {
            (1.0, iv.t_b)
        };
        let d1 = d0 + slope * (s1 - s0);
        if slope > 0.0 && d1 >= c_pos {
            let n = (d1 / c_pos).floor() as u64;
            for k in 1..=n {
                let s = s0 + (k as f64 * c_pos - d0) / slope;
                let t = iv.time_at(s, t0, t1);
                emit(state, t, true, x, y, iv, out);
            }
            d0 = d1 - n as f64 * c_pos;
        } else if slope < 0.0 && d1 <= -c_neg {
            let n = (-d1 / c_neg).floor() as u64;
            for k in 1..=n {
                let s = s0 + (-(k as f64) * c_neg - d0) / slope;
                let t = iv.time_at(s, t0, t1);
                emit(state, t, false, x, y, iv, out);
            }
            d0 = d1 + n as f64 * c_neg;
        } else {
            d0 = d1;
        }
        s0 = s1;
        t0 = t1;
        if !shot {
            break;
        }
        // A shot-noise event trips the comparator: the pixel resets to the current level.
        let on = state.rng.next_u64() & 1 == 1;
        if emit(state, t1, on, x, y, iv, out) {
            d0 = 0.0;
        }
        state.next_shot_us = t1.saturating_add(exponential_wait_us(&mut state.rng, iv.shot_per_us));
    }
    state.ref_log = l_b - d0;
}

/// Sets the pixel's reference to `log` at a reset: exactly the level (no leak), or a random
/// point below it so that leak events of different pixels are not synchronised (v2e does the
/// same).
pub(crate) fn reset(state: &mut PixelState, log: f32, t_us: i64, shot_per_us: f64) {
    state.log_prev = log;
    let phase = if state.leak_per_us > 0.0 {
        uniform(&mut state.rng) * state.c_pos as f64
    } else {
        0.0
    };
    state.ref_log = log as f64 - phase;
    state.last_event_us = NEVER;
    state.next_shot_us = t_us.saturating_add(exponential_wait_us(&mut state.rng, shot_per_us));
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pixel(c_pos: f32, c_neg: f32) -> PixelState {
        PixelState {
            ref_log: 0.0,
            last_event_us: NEVER,
            next_shot_us: i64::MAX,
            rng: SplitMix64::new(1),
            log_prev: 0.0,
            c_pos,
            c_neg,
            leak_per_us: 0.0,
        }
    }

    fn run(state: &mut PixelState, log_b: f32, t_a: i64, t_b: i64, refr: i64) -> Vec<RawEvent> {
        let mut out = Vec::new();
        step(
            state,
            log_b,
            &Interval::new(t_a, t_b, refr, 0.0),
            0,
            0,
            &mut out,
        );
        out
    }

    #[test]
    fn crossings_are_at_exact_interpolated_times() {
        // D rises 0 → 1.0 over 1000 µs: crossings of 0.25 at 250, 500, 750, 1000 µs.
        let mut p = pixel(0.25, 0.25);
        let ev = run(&mut p, 1.0, 0, 1000, 0);
        let t: Vec<i64> = ev.iter().map(|e| e.t).collect();
        assert_eq!(t, vec![250, 500, 750, 1000]);
        assert!(ev.iter().all(|e| e.on));
        assert!((p.ref_log - 1.0).abs() < 1e-12);
        // Falling 1.0 → 0.3 with c_neg 0.3: crossings at levels 0.7 and 0.4, after 3/7 and 6/7
        // of 700 µs; the reference ends at 0.4.
        let mut p = pixel(0.25, 0.3);
        p.log_prev = 1.0;
        p.ref_log = 1.0;
        let ev = run(&mut p, 0.3, 1000, 1700, 0);
        assert_eq!(ev.len(), 2);
        assert_eq!(ev[0].t, 1300);
        assert!(!ev[0].on);
        assert_eq!(ev[1].t, 1600);
        assert!((p.ref_log - 0.4).abs() < 1e-6);
    }

    #[test]
    fn reference_carries_between_intervals() {
        // 0.16 per 100 µs step with threshold 0.2: levels 0.2, 0.4, 0.6 are reached a quarter,
        // half and three quarters into steps 2, 3 and 4.
        let mut p = pixel(0.2, 0.2);
        let mut all = Vec::new();
        for k in 1..=4 {
            all.extend(run(&mut p, 0.16 * k as f32, (k - 1) * 100, k * 100, 0));
        }
        let t: Vec<i64> = all.iter().map(|e| e.t).collect();
        assert_eq!(t, vec![125, 250, 375]);
    }

    #[test]
    fn refractory_drops_events_but_moves_the_reference() {
        let mut p = pixel(0.125, 0.125);
        // Eight crossings 10 µs apart; with 25 µs refractory every third is kept.
        let ev = run(&mut p, 1.0, 0, 80, 25);
        let t: Vec<i64> = ev.iter().map(|e| e.t).collect();
        assert_eq!(t, vec![10, 40, 70]);
        assert!((p.ref_log - 1.0).abs() < 1e-6);
    }

    #[test]
    fn leak_makes_a_static_pixel_fire_on_events() {
        let mut p = pixel(0.2, 0.2);
        // 0.2 log units per 10 000 µs.
        p.leak_per_us = 2e-5;
        let ev = run(&mut p, 0.0, 0, 35_000, 0);
        let t: Vec<i64> = ev.iter().map(|e| e.t).collect();
        assert_eq!(t, vec![10_000, 20_000, 30_000]);
        assert!(ev.iter().all(|e| e.on));
    }
}
