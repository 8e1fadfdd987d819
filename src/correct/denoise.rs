//! Event denoising before the correction: a background-activity filter (BAF).
//!
//! Noise events (shot noise, leak) are isolated in space and time, while a moving edge fires
//! a connected front: the pixels next to an edge pixel fire within a short time of it (along
//! the edge at nearly the same time, across it as the edge moves on). The filter keeps an event
//! only if one of its 8 neighbours (3×3 neighbourhood, the pixel itself excluded so that a
//! pixel firing repeatedly, e.g. a hot pixel, does not support itself) fired within
//! `dt_us` of it — before *or after*, since correction runs offline on a whole frame's events.
//! The two-sided test keeps the first event of an edge front, which the causal filter of the
//! literature (Delbrück 2008) drops. Each integrating method turns every noise event into a
//! brightness step of one contrast threshold (about 22 % at C = 0.2), so removing them is what
//! lets `integrate` and `edi` gain over the RS image under noise.
//!
//! Cost: two passes over the events (forward with each pixel's last time, backward with its
//! next time), 8 map reads each, one map of `(W+2)·(H+2)` stamps relative to the window's start
//! (the border avoids bounds tests): u16 when the window spans under 65 ms, which keeps a
//! 970×625 map (1.2 MB) in L2 cache; u32 or u64 otherwise.
//! With 5 Hz shot noise and `dt_us` = 500 µs, a noise event survives with probability about
//! 8 · 5 Hz · 1 ms ≈ 4 % (when no real event is near), so about 96 % of the noise goes.
use std::fmt;
use std::str::FromStr;

use evshutter_rig::events::{EventBuffer, EventSlice, Geometry};
use rayon::prelude::*;
use serde::Serialize;

use super::CorrectError;

/// Which event denoising runs before the correction.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase", tag = "kind")]
pub enum Denoise {
    /// Per method, as measured best: [`Denoise::AUTO_INTEGRATING`] for `integrate` and `edi`,
    /// off for `warp` and `linear` (at the windows that remove most noise, the filter also
    /// removes the sparse events of slow edges that motion estimation lives on: `linear` on
    /// the slow `translate` scene falls from 46.6 to 34.9 dB at ±500 µs).
    Auto,
    /// Every event is used as recorded.
    Off,
    /// Background-activity filter with a neighbour within ± `dt_us`.
    Baf { dt_us: i64 },
}

impl Denoise {
    /// The window of a bare `baf`.
    pub const DEFAULT_DT_US: i64 = 500;

    /// The default of [`super::Options::denoise`]: off, so the library's methods cost what the
    /// methods cost. On 970×625 with 300 k events the filter adds about 7 ms to `integrate`'s
    /// 3.6 ms (`bench-correct --denoise auto`). `evshutter preview`, like the offline
    /// commands, asks for [`Denoise::Auto`] unless told otherwise.
    pub const DEFAULT: Denoise = Denoise::Off;

    /// The default of the offline commands (`correct`, `eval`, `bench`, `demo`), chosen by
    /// measurement (`docs/correction.md` §5.5): quality over the filter's few milliseconds.
    pub const OFFLINE_DEFAULT: Denoise = Denoise::Auto;

    /// What `Auto` runs for `integrate` and `edi`: ±500 µs measured best with ±250 µs (means
    /// over the six benchmark scenes, noisy events, gain over `none`: `integrate` off −2.52 dB,
    /// ±250 µs +0.61, ±500 µs +0.50, ±1 ms +0.04, ±2 ms −0.58, ±5 ms −1.44; `edi` −1.71, +0.96,
    /// +0.97, +0.64, +0.12, −0.67); the wider of the two keeps more of slow edges.
    pub const AUTO_INTEGRATING: Denoise = Denoise::Baf { dt_us: 500 };

    /// What runs for `method` (resolves `Auto`).
    pub fn for_method(self, method: super::Method) -> Denoise {
        use super::Method;
        match (self, method) {
            (Denoise::Auto, Method::Integrate | Method::Edi) => Self::AUTO_INTEGRATING,
            (Denoise::Auto, _) => Denoise::Off,
            (d, _) => d,
        }
    }

    /// `Auto` on a stream known to be noise-free (a simulation without shot or leak noise,
    /// [`super::EventModel::noise_free`]) runs no filter: there it could only remove signal
    /// (on the clean `tests/correct_sim.rs` scenes ±500 µs cost `integrate` 3 dB). An explicit
    /// choice is kept.
    pub fn for_stream(self, noise_free: bool) -> Denoise {
        match self {
            Denoise::Auto if noise_free => Denoise::Off,
            d => d,
        }
    }

    pub fn baf() -> Self {
        Denoise::Baf {
            dt_us: Self::DEFAULT_DT_US,
        }
    }
}

impl fmt::Display for Denoise {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Denoise::Auto => f.write_str("auto"),
            Denoise::Off => f.write_str("off"),
            Denoise::Baf { dt_us } => write!(f, "baf:{dt_us}"),
        }
    }
}

impl FromStr for Denoise {
    type Err = CorrectError;
    /// `auto`, `off`, `baf` (±500 µs) or `baf:DT_US` (1 ≤ DT_US ≤ 1 000 000).
    fn from_str(s: &str) -> Result<Self, CorrectError> {
        let s = s.trim();
        let bad = |why| CorrectError::BadOption {
            name: "denoise",
            value: s.to_string(),
            why,
        };
        match s.split_once(':') {
            None if s.eq_ignore_ascii_case("auto") => Ok(Denoise::Auto),
            None if s.eq_ignore_ascii_case("off") => Ok(Denoise::Off),
            None if s.eq_ignore_ascii_case("baf") => Ok(Denoise::baf()),
            Some((kind, dt)) if kind.eq_ignore_ascii_case("baf") => {
                let dt_us: i64 = dt
                    .trim()
                    .parse()
                    .map_err(|_| bad("expected baf:DT_US with DT_US an integer (µs)"))?;
                if !(1..=1_000_000).contains(&dt_us) {
                    return Err(bad("DT_US must be 1..=1000000 µs"));
                }
                Ok(Denoise::Baf { dt_us })
            }
            _ => Err(bad("expected auto, off, baf or baf:DT_US")),
        }
    }
}

/// What the denoising did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct DenoiseStats {
    /// The window, µs.
    pub dt_us: i64,
    /// Events examined (the frame's span plus the window on each side).
    pub examined: usize,
    /// Events removed as isolated.
    pub removed: usize,
}

/// The events of `events` that have a neighbour within ± `dt_us` (see the module doc), in their
/// order. `events` must be sorted by time (an event out of order only loses its support from
/// the events it is out of order with). Events outside `geometry` are kept (validation
/// downstream reports them with their index).
pub fn background_activity(
    events: EventSlice<'_>,
    geometry: Geometry,
    dt_us: i64,
) -> (EventBuffer, DenoiseStats) {
    let bands = if events.len() < 20_000 {
        1
    } else {
        rayon::current_num_threads()
    };
    filter_in_bands(events, geometry, dt_us, bands)
}

/// [`background_activity`] with the rows split into `bands` bands filtered in parallel (the
/// result does not depend on `bands`).
fn filter_in_bands(
    events: EventSlice<'_>,
    geometry: Geometry,
    dt_us: i64,
    bands: usize,
) -> (EventBuffer, DenoiseStats) {
    let n = events.len();
    let (w, h) = (geometry.width as usize, geometry.height as usize);
    // Events outside the geometry are kept as they are.
    let mut keep: Vec<bool> = (0..n)
        .map(|i| (events.x[i] as usize) >= w || (events.y[i] as usize) >= h)
        .collect();
    if let (Some(&first), Some(&last)) = (events.t.first(), events.t.last()) {
        // Stamps relative to `t0` are ≥ dt + 1, so a map cell of 0 ("never") is always more
        // than dt before; the cell's maximum ("never after") is more than dt after the last.
        let t0 = first - dt_us - 1;
        let reach = (last - t0).saturating_add(dt_us + 1);
        // Row bands in parallel: each records the events of its rows and of the row on either
        // side, and decides for its own rows only.
        let bands = bands.clamp(1, h.max(1));
        let band = |b: usize| {
            let rows = (h * b / bands, h * (b + 1) / bands);
            let dt = dt_us as u32;
            if reach < u16::MAX as i64 {
                // A frame's span usually fits: a u16 map of 970×625 is 1.2 MB and stays in L2.
                supported_in_band::<u16>(events, w, rows, dt, t0)
            } else if reach < u32::MAX as i64 {
                supported_in_band::<u32>(events, w, rows, dt, t0)
            } else {
                supported_in_band::<u64>(events, w, rows, dt, t0)
            }
        };
        let kept: Vec<Vec<u32>> = (0..bands).into_par_iter().map(band).collect();
        for i in kept.into_iter().flatten() {
            keep[i as usize] = true;
        }
    }
    let kept = keep.iter().filter(|&&k| k).count();
    let mut out = EventBuffer::with_capacity(kept);
    for (i, _) in keep.iter().enumerate().filter(|(_, &k)| k) {
        out.push(events.x[i], events.y[i], events.t[i], events.on[i]);
    }
    (
        out,
        DenoiseStats {
            dt_us,
            examined: n,
            removed: n - kept,
        },
    )
}

/// A per-pixel time stamp relative to the window's start, as narrow as the window allows.
trait Stamp: Copy {
    const NEVER_AFTER: Self;
    fn from_rel(rel: u64) -> Self;
    fn rel(self) -> u64;
}

macro_rules! stamp {
    ($t:ty) => {
        impl Stamp for $t {
            const NEVER_AFTER: Self = <$t>::MAX;
            #[inline(always)]
            fn from_rel(rel: u64) -> Self {
                rel as $t
            }
            #[inline(always)]
            fn rel(self) -> u64 {
                self as u64
            }
        }
    };
}
stamp!(u16);
stamp!(u32);
stamp!(u64);

/// Whether one of the 8 neighbours of map cell `c` is `near`: three row runs, above (3 cells),
/// beside (2), below (3).
#[inline(always)]
fn supported<S: Stamp>(map: &[S], c: usize, stride: usize, near: impl Fn(S) -> bool) -> bool {
    let (up, down) = (c - stride, c + stride);
    near(map[up - 1])
        || near(map[up])
        || near(map[up + 1])
        || near(map[c - 1])
        || near(map[c + 1])
        || near(map[down - 1])
        || near(map[down])
        || near(map[down + 1])
}

/// The indices, in order, of the events of rows `[y0, y1)` (and `x < w`) with a neighbour
/// within ± dt: a forward pass with each pixel's last stamp, then a backward pass with its next
/// stamp for the events the first did not support. The map covers rows `y0 − 1 ..= y1` (whose
/// events can support the band's) with a border all round, so no bounds tests.
fn supported_in_band<S: Stamp>(
    events: EventSlice<'_>,
    w: usize,
    (y0, y1): (usize, usize),
    dt: u32,
    t0: i64,
) -> Vec<u32> {
    let stride = w + 2;
    // Local map row of image row y: y − (y0 − 1) + 1, so row y0 − 1 is map row 1.
    let first_row = y0 as isize - 1;
    let recorded: Vec<u32> = (0..events.len())
        .filter(|&i| {
            let y = events.y[i] as isize;
            (events.x[i] as usize) < w && y >= first_row && y <= y1 as isize
        })
        .map(|i| i as u32)
        .collect();
    let cell = |i: usize| {
        ((events.y[i] as isize - first_row + 1) as usize) * stride + events.x[i] as usize + 1
    };
    let own = |i: usize| (y0..y1).contains(&(events.y[i] as usize));
    let rel = |i: usize| (events.t[i] - t0) as u64;
    let dt = dt as u64;
    let mut map = vec![S::from_rel(0); stride * (y1 - y0 + 4)];
    let mut ok = vec![false; recorded.len()];
    for (k, &i) in recorded.iter().enumerate() {
        let i = i as usize;
        let (c, r) = (cell(i), rel(i));
        if own(i) {
            // Out-of-order stamps wrap to huge differences: no support, never a false one.
            ok[k] = supported(&map, c, stride, |s: S| r.wrapping_sub(s.rel()) <= dt);
        }
        map[c] = S::from_rel(r);
    }
    map.fill(S::NEVER_AFTER);
    for (k, &i) in recorded.iter().enumerate().rev() {
        let i = i as usize;
        let (c, r) = (cell(i), rel(i));
        if own(i) && !ok[k] {
            ok[k] = supported(&map, c, stride, |s: S| s.rel().wrapping_sub(r) <= dt);
        }
        map[c] = S::from_rel(r);
    }
    recorded
        .into_iter()
        .zip(ok)
        .filter_map(|(i, ok)| ok.then_some(i))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn slice(b: &EventBuffer) -> EventSlice<'_> {
        b.as_slice()
    }

    #[test]
    fn row_bands_give_the_same_answer_as_one() {
        // Random events plus edges crossing the band boundaries, on a 97×61 sensor.
        let mut b = EventBuffer::default();
        let mut state = 12345u64;
        let mut rand = |m: u64| {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 33) % m
        };
        for k in 0..30_000i64 {
            let (x, y) = if k % 3 == 0 {
                ((k / 3 % 97) as u16, (k / 300 % 61) as u16)
            } else {
                (rand(97) as u16, rand(61) as u16)
            };
            b.push(x, y, 1_000 + k * 2, k % 2 == 0);
        }
        let g = Geometry::new(97, 61);
        let (one, s1) = filter_in_bands(slice(&b), g, 200, 1);
        assert!(s1.removed > 1000 && s1.removed < 29_000, "{s1:?}");
        for bands in [2, 3, 7, 61, 100] {
            let (many, s) = filter_in_bands(slice(&b), g, 200, bands);
            assert_eq!(s, s1, "{bands} bands");
            assert_eq!(many, one, "{bands} bands");
        }
    }

    #[test]
    fn every_stamp_width_gives_the_same_answer() {
        // Pairs of neighbouring events 300 µs apart (supported) and lone events (not), spread
        // over 20 ms (u16 map), 10 s (u32) and 2 hours at a 2^40 µs offset (u64).
        for (span, offset) in [(20_000i64, 0i64), (10_000_000, 5), (7_200_000_000, 1 << 40)] {
            let mut b = EventBuffer::default();
            let step = span / 40;
            for k in 0..40i64 {
                let t = offset + k * step;
                let x = (k % 10) as u16 * 4 + 1;
                if k % 2 == 0 {
                    b.push(x, 5, t, true);
                    b.push(x + 1, 6, t + 300, false);
                } else {
                    b.push(x, 20, t, true);
                }
            }
            let (kept, stats) = background_activity(slice(&b), Geometry::new(48, 32), 500);
            assert_eq!(stats.removed, 20, "span {span}");
            assert_eq!(kept.len(), 40);
            assert!(kept.y.iter().all(|&y| y != 20), "span {span}");
        }
    }

    #[test]
    fn parses_and_prints() {
        assert_eq!("off".parse::<Denoise>().unwrap(), Denoise::Off);
        assert_eq!("auto".parse::<Denoise>().unwrap(), Denoise::Auto);
        use crate::correct::Method;
        assert_eq!(
            Denoise::Auto.for_method(Method::Edi),
            Denoise::Baf { dt_us: 500 }
        );
        assert_eq!(Denoise::Auto.for_method(Method::Warp), Denoise::Off);
        assert_eq!(
            Denoise::Baf { dt_us: 9 }.for_method(Method::Warp),
            Denoise::Baf { dt_us: 9 }
        );
        assert_eq!("baf".parse::<Denoise>().unwrap(), Denoise::baf());
        assert_eq!(
            " BAF:500 ".parse::<Denoise>().unwrap(),
            Denoise::Baf { dt_us: 500 }
        );
        assert_eq!(Denoise::Baf { dt_us: 500 }.to_string(), "baf:500");
        for bad in ["baf:0", "baf:x", "median", "baf:2000000", "off:3"] {
            let e = bad.parse::<Denoise>().unwrap_err().to_string();
            assert!(e.contains("denoise"), "{bad}: {e}");
        }
    }

    /// Isolated events (no neighbour within the window, however close in time other far pixels
    /// fire) are removed; a neighbour just inside the window, before or after, keeps an event.
    #[test]
    fn isolated_events_go_and_supported_ones_stay() {
        let mut b = EventBuffer::new();
        b.push(10, 10, 1_000, true); // alone: nothing within 2 px
        b.push(30, 10, 1_500, false); // supported by (31, 11) 1 999 µs later
        b.push(20, 20, 2_000, true); // alone: its only company is its own pixel
        b.push(20, 20, 2_100, true);
        b.push(31, 11, 3_499, true); // supported by (30, 10) before it
        b.push(50, 5, 4_000, true); // (52, 5) is two pixels away: not a neighbour
        b.push(52, 5, 4_000, true);
        b.push(0, 0, 9_000, true); // corner pixel (map border): (1, 1) is 2 001 µs later, too late
        b.push(1, 1, 11_001, true);
        let (out, stats) = background_activity(slice(&b), Geometry::new(64, 32), 2_000);
        let kept: Vec<(u16, u16, i64)> = (0..out.len())
            .map(|i| (out.x[i], out.y[i], out.t[i]))
            .collect();
        assert_eq!(kept, vec![(30, 10, 1_500), (31, 11, 3_499)]);
        assert_eq!(
            stats,
            DenoiseStats {
                dt_us: 2_000,
                examined: 9,
                removed: 7
            }
        );
    }

    /// A vertical edge moving right at 500 px/s over a 64×32 patch fires every pixel of each
    /// column (with 0–200 µs of jitter along the column), a column every 2 ms, over 128 ms; 5 Hz
    /// shot noise per pixel (the `noisy` simulator preset's rate) is added. With dt = 2.5 ms every
    /// edge event is kept (its column neighbours fire with it), and most of the noise goes.
    /// What survives, by Poisson statistics: a noise event with a noise neighbour within ±2.5 ms
    /// (1 − exp(−8 · 5 Hz · 5 ms) ≈ 18 %), or one near the passing edge (its own or a
    /// neighbouring column fires within ±2.5 ms: a window of about 9 ms in 128 ms, 7 %) — at
    /// most about 25 %, less where the two overlap. Measured: 276 of 1311 (21 %).
    #[test]
    fn keeps_a_moving_edge_and_removes_shot_noise() {
        let (w, h) = (64u16, 32u16);
        // (t, x, y, on, is_edge)
        let mut ev: Vec<(i64, u16, u16, bool, bool)> = Vec::new();
        for col in 0..w {
            for y in 0..h {
                ev.push((
                    col as i64 * 2_000 + (y as i64 % 3) * 100,
                    col,
                    y,
                    true,
                    true,
                ));
            }
        }
        let edge = ev.len();
        // Deterministic pseudo-random noise (an LCG): 5 Hz × 2048 px × 128 ms ≈ 1311 events.
        let mut s: u64 = 12345;
        let mut rnd = |m: u64| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 33) % m
        };
        let noise = 1_311;
        for _ in 0..noise {
            let t = rnd(128_000) as i64;
            let (x, y) = (rnd(w as u64) as u16, rnd(h as u64) as u16);
            ev.push((t, x, y, rnd(2) == 0, false));
        }
        ev.sort_by_key(|e| e.0);
        let mut b = EventBuffer::new();
        for e in &ev {
            b.push(e.1, e.2, e.0, e.3);
        }
        let (out, stats) = background_activity(slice(&b), Geometry::new(w, h), 2_500);
        // Which inputs survived: the output keeps the input order, so walk both.
        let mut j = 0;
        let (mut edge_kept, mut noise_kept) = (0, 0);
        for e in &ev {
            if j < out.len() && (out.t[j], out.x[j], out.y[j]) == (e.0, e.1, e.2) {
                j += 1;
                if e.4 {
                    edge_kept += 1;
                } else {
                    noise_kept += 1;
                }
            }
        }
        assert_eq!(j, out.len());
        assert_eq!(edge_kept, edge, "every edge event stays");
        let frac = noise_kept as f64 / noise as f64;
        eprintln!("noise kept: {noise_kept} of {noise} ({frac:.3})");
        assert!(frac > 0.2 && frac < 0.4, "noise kept {frac:.3}");
        assert_eq!(stats.removed, noise - noise_kept);
        assert_eq!(stats.examined, edge + noise);
    }
}
