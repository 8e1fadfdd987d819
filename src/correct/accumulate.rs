//! The one pass over a frame's events that `integrate` and `edi` need: per-pixel FnF sums and
//! per-pixel exposure integrals, with per-tile activity for skipping.
//!
//! FnF sums are kept per pixel as two signed fixed-point counts, `[ON, OFF]` by the sensor's
//! *original* polarity (sign +1 after t_ref, −1 before, i.e. the flip), in units of
//! 1/[`SCALE`] event. The log change from the GS to the RS image is then
//! `Δ = (C+·on − C−·off) / SCALE`: an ON event before t_ref becomes an OFF event of the GS → RS
//! stream, but it still crossed the ON threshold C+. Integer sums make the result independent of
//! the order events are added in, so a GS sweep that moves t_ref incrementally
//! ([`Workspace::shift_t_ref`]) gives bit-identical images to separate corrections.
use super::tiles::Tiling;
use super::Contrast;
use crate::fnf::{FnfFrame, PassCounts, RowClock, Side};

/// Fixed-point unit of one event (bilinear weights are rounded to 1/SCALE).
pub(crate) const SCALE: i32 = 1024;

/// Running state of one pixel's exposure integral `∫ exp(E(t)) dt` over its row's window,
/// with `E` the log change since the window start.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct EdiPixel {
    /// Log change since the window start.
    cur: f32,
    /// Log change from the window start to the row's mid-exposure.
    mid: f32,
    /// Integral so far, µs.
    integral: f32,
    /// 1 + µs since the window start of the last event; 0 = no event yet.
    last: i32,
}

impl EdiPixel {
    #[inline(always)]
    fn add(&mut self, t: i64, start: i64, mid: i64, exposure: i64, step: f32) {
        let rel = (t - start).clamp(0, exposure) as i32 + 1;
        if self.last == 0 {
            self.last = 1;
        }
        self.integral += self.cur.exp() * (rel - self.last) as f32;
        self.last = rel;
        if t < mid {
            self.mid += step;
        }
        self.cur += step;
    }

    /// `M = (1/T)∫ exp(L(t) − L(t_y)) dt`: the blur factor relative to the mid-exposure.
    #[inline(always)]
    pub(crate) fn blur_factor(&self, exposure: i64) -> f32 {
        if self.last == 0 || exposure <= 0 {
            return 1.0;
        }
        let integral = self.integral + self.cur.exp() * (exposure as i32 + 1 - self.last) as f32;
        integral / exposure as f32 * (-self.mid).exp()
    }
}

/// What the pass counted.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) struct PassReport {
    pub pass: PassCounts,
    pub fnf: usize,
    pub flipped: usize,
    pub exposure: usize,
}

/// Per-pixel buffers reused across corrections. Between uses every buffer is zero; a use
/// clears only the tiles it touched.
#[derive(Debug, Default)]
pub(crate) struct Workspace {
    pub tiling: Option<Tiling>,
    pub sums: Vec<[i32; 2]>,
    pub fnf_tiles: Vec<u32>,
    pub edi: Vec<EdiPixel>,
    pub edi_tiles: Vec<u32>,
}

impl Workspace {
    /// Ready for a `width × height` frame with `tile`-pixel tiles, all zero.
    pub fn prepare(&mut self, width: usize, height: usize, tile: usize, deblur: bool) {
        let tiling = Tiling::new(width, height, tile);
        if self.tiling != Some(tiling) {
            *self = Self {
                tiling: Some(tiling),
                sums: vec![[0; 2]; width * height],
                fnf_tiles: vec![0; tiling.count()],
                edi: Vec::new(),
                edi_tiles: vec![0; tiling.count()],
            };
        } else {
            self.clear();
        }
        if deblur && self.edi.len() != width * height {
            self.edi = vec![EdiPixel::default(); width * height];
        }
    }

    /// Zeroes the tiles the last use touched.
    fn clear(&mut self) {
        let Some(tiling) = self.tiling else { return };
        for i in 0..tiling.count() {
            let (xs, ys) = tiling.bounds(i);
            if self.fnf_tiles[i] > 0 {
                for y in ys.clone() {
                    self.sums[y * tiling.width + xs.start..y * tiling.width + xs.end].fill([0; 2]);
                }
                self.fnf_tiles[i] = 0;
            }
            if self.edi_tiles[i] > 0 {
                for y in ys {
                    self.edi[y * tiling.width + xs.start..y * tiling.width + xs.end]
                        .fill(EdiPixel::default());
                }
                self.edi_tiles[i] = 0;
            }
        }
    }

    fn tiling(&self) -> Tiling {
        self.tiling.expect("prepare() first")
    }

    /// FnF sums for the frame's t_ref and, with `deblur`, the exposure integrals: one pass.
    pub fn accumulate(&mut self, frame: &FnfFrame<'_>, contrast: Contrast, deblur: bool) -> PassReport {
        let tiling = self.tiling();
        let clock = frame.clock();
        let t_ref = frame.t_ref_us();
        let exposure = clock.exposure_us();
        let deblur = deblur && exposure > 0;
        let (lo, hi) = if deblur {
            clock.exposure_span()
        } else {
            clock.fnf_span(t_ref)
        };
        let (mut fnf, mut flipped, mut in_exposure) = (0, 0, 0);
        let Self {
            sums,
            fnf_tiles,
            edi,
            edi_tiles,
            ..
        } = self;
        let pass = frame.for_each_mapped(lo, hi, |e| {
            if let Some(side) = Side::of(e.t, e.row_mid, t_ref) {
                fnf += 1;
                let sign = match side {
                    Side::After => 1,
                    Side::Before => {
                        flipped += 1;
                        -1
                    }
                };
                splat_sums(sums, fnf_tiles, &tiling, e.x, e.y, e.on as usize ^ 1, sign);
            }
            if deblur {
                let (start, end) = clock.window(e.row_mid);
                if e.t >= start && e.t < end {
                    in_exposure += 1;
                    let step = contrast.step(e.on);
                    splat_edi(edi, edi_tiles, &tiling, clock, e.x, e.y, e.t, step);
                }
            }
        });
        PassReport {
            pass,
            fnf,
            flipped,
            exposure: in_exposure,
        }
    }

    /// Moves the FnF sums from t_ref `from` to `to` (`from <= to`): every pixel's log change
    /// `L(t_y) − L(t_ref)` loses the events of `[from, to)`, whatever its row.
    pub fn shift_t_ref(&mut self, frame: &FnfFrame<'_>, from: i64, to: i64) -> PassCounts {
        let tiling = self.tiling();
        let Self {
            sums, fnf_tiles, ..
        } = self;
        frame.for_each_mapped(from, to, |e| {
            splat_sums(sums, fnf_tiles, &tiling, e.x, e.y, e.on as usize ^ 1, -1);
        })
    }

    /// The log change `L(t_y) − L(t_ref)` at pixel `i`.
    #[inline(always)]
    pub fn delta(&self, i: usize, contrast: Contrast) -> f32 {
        let [on, off] = self.sums[i];
        (contrast.pos * on as f32 - contrast.neg * off as f32) / SCALE as f32
    }
}

/// Adds `sign` event(s) of polarity channel `p` (0 = ON, 1 = OFF) at frame position (x, y).
#[inline(always)]
fn splat_sums(
    sums: &mut [[i32; 2]],
    tiles: &mut [u32],
    tiling: &Tiling,
    x: f32,
    y: f32,
    p: usize,
    sign: i32,
) {
    let w = tiling.width;
    if x.fract() == 0.0 && y.fract() == 0.0 {
        let (xi, yi) = (x as usize, y as usize);
        sums[yi * w + xi][p] += sign * SCALE;
        tiles[tiling.of(xi, yi)] += 1;
        return;
    }
    for (xi, yi, wt) in corners(tiling, x, y) {
        let q = (wt * SCALE as f32).round() as i32;
        if q != 0 {
            sums[yi * w + xi][p] += sign * q;
            tiles[tiling.of(xi, yi)] += 1;
        }
    }
}

#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn splat_edi(
    edi: &mut [EdiPixel],
    tiles: &mut [u32],
    tiling: &Tiling,
    clock: &RowClock,
    x: f32,
    y: f32,
    t: i64,
    step: f32,
) {
    let w = tiling.width;
    let exposure = clock.exposure_us();
    let mut one = |xi: usize, yi: usize, wt: f32| {
        let mid = clock.mid(yi);
        let (start, _) = clock.window(mid);
        edi[yi * w + xi].add(t, start, mid, exposure, step * wt);
        tiles[tiling.of(xi, yi)] += 1;
    };
    if x.fract() == 0.0 && y.fract() == 0.0 {
        one(x as usize, y as usize, 1.0);
        return;
    }
    for (xi, yi, wt) in corners(tiling, x, y) {
        if wt > 0.0 {
            one(xi, yi, wt);
        }
    }
}

/// The four bilinear corners of a real position (clamped to the frame) and their weights.
#[inline(always)]
fn corners(tiling: &Tiling, x: f32, y: f32) -> [(usize, usize, f32); 4] {
    let x = x.clamp(0.0, (tiling.width - 1) as f32);
    let y = y.clamp(0.0, (tiling.height - 1) as f32);
    let (x0, y0) = (x as usize, y as usize);
    let (fx, fy) = (x - x0 as f32, y - y0 as f32);
    let x1 = (x0 + 1).min(tiling.width - 1);
    let y1 = (y0 + 1).min(tiling.height - 1);
    [
        (x0, y0, (1.0 - fx) * (1.0 - fy)),
        (x1, y0, fx * (1.0 - fy)),
        (x0, y1, (1.0 - fx) * fy),
        (x1, y1, fx * fy),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blur_factor_is_the_mean_of_exp_over_the_window() {
        // Window [0, 100), mid 50; +0.5 at t = 20, −0.3 at t = 70.
        let mut p = EdiPixel::default();
        p.add(20, 0, 50, 100, 0.5);
        p.add(70, 0, 50, 100, -0.3);
        // E relative to mid (0.5 after the first event): −0.5 on [0,20), 0 on [20,70),
        // −0.3 on [70,100).
        let expect = (20.0 * (-0.5f32).exp() + 50.0 + 30.0 * (-0.3f32).exp()) / 100.0;
        assert!((p.blur_factor(100) - expect).abs() < 1e-6);
        assert_eq!(EdiPixel::default().blur_factor(100), 1.0);
    }
}
