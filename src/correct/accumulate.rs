//! The pass over a frame's events that `integrate` and `edi` need: per-pixel FnF sums and
//! per-pixel exposure integrals, with per-tile activity for skipping.
//!
//! FnF sums are kept per pixel as two signed fixed-point counts, `[ON, OFF]` by the sensor's
//! *original* polarity (sign +1 after t_ref, −1 before, i.e. the flip), in units of
//! 1/[`SCALE`] event. The log change from the GS to the RS image is then
//! `Δ = (C+·on − C−·off) / SCALE`: an ON event before t_ref becomes an OFF event of the GS → RS
//! stream, but it still crossed the ON threshold C+. Integer sums make the result independent of
//! the order events are added in, so a GS sweep that moves t_ref incrementally
//! ([`Workspace::shift_t_ref`]) gives bit-identical images to separate corrections.
//!
//! Parallelism is by row bands (one per rayon thread, whole tile rows): each band reads only
//! the time slice its rows' windows can hold (rows are time-ordered, so that is a contiguous
//! slice of the sorted events) and writes only its own pixels. With t_ref in the middle the
//! bands' slices do not overlap, so the frame's events are read once in total; with t_ref at an
//! end they overlap by about half. No event is copied and nothing is allocated per event.
use rayon::prelude::*;

use super::tiles::Tiling;
use super::Contrast;
use crate::correct::fnf::{FnfFrame, MappedEvent, PassCounts, RowClock, Side};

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

impl PassReport {
    fn add(self, o: PassReport) -> PassReport {
        PassReport {
            pass: PassCounts {
                in_span: self.pass.in_span + o.pass.in_span,
                outside_frame: self.pass.outside_frame + o.pass.outside_frame,
            },
            fnf: self.fnf + o.fnf,
            flipped: self.flipped + o.flipped,
            exposure: self.exposure + o.exposure,
        }
    }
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
    /// Whether a pixel is in its band's `touched` list.
    listed: Vec<bool>,
    /// Per row band, the pixels an event reached (each once): what rendering visits and
    /// clearing resets, so neither scans the untouched majority of a frame.
    pub touched: Vec<Vec<u32>>,
    /// Row range of each band of `touched`.
    pub band_rows: Vec<(usize, usize)>,
}

/// One row band's share of the workspace.
struct Band<'a> {
    y0: usize,
    y1: usize,
    tiling: Tiling,
    /// First tile index of the band.
    tile0: usize,
    sums: &'a mut [[i32; 2]],
    fnf_tiles: &'a mut [u32],
    edi: &'a mut [EdiPixel],
    edi_tiles: &'a mut [u32],
    listed: &'a mut [bool],
    touched: &'a mut Vec<u32>,
}

impl Band<'_> {
    /// Records band-local pixel `i` as touched (once).
    #[inline(always)]
    fn mark(&mut self, i: usize) {
        if !self.listed[i] {
            self.listed[i] = true;
            self.touched.push((self.y0 * self.tiling.width + i) as u32);
        }
    }

    #[inline(always)]
    fn owns(&self, y: usize) -> bool {
        y >= self.y0 && y < self.y1
    }

    #[inline(always)]
    fn index(&self, x: usize, y: usize) -> usize {
        (y - self.y0) * self.tiling.width + x
    }

    #[inline(always)]
    fn tile(&self, x: usize, y: usize) -> usize {
        self.tiling.of(x, y) - self.tile0
    }

    /// Adds `sign` event(s) of polarity channel `p` (0 = ON, 1 = OFF); the band's own pixels
    /// only.
    #[inline(always)]
    fn add_sum(&mut self, e: &MappedEvent, p: usize, sign: i32) {
        if let Some((x, y)) = e.pixel {
            let (x, y) = (x as usize, y as usize);
            if self.owns(y) {
                let i = self.index(x, y);
                self.sums[i][p] += sign * SCALE;
                self.mark(i);
                let t = self.tile(x, y);
                self.fnf_tiles[t] += 1;
            }
            return;
        }
        for (x, y, wt) in corners(&self.tiling, e.x, e.y) {
            let q = (wt * SCALE as f32 + 0.5) as i32; // wt ≥ 0: rounds without libm
            if q != 0 && self.owns(y) {
                let i = self.index(x, y);
                self.sums[i][p] += sign * q;
                self.mark(i);
                let t = self.tile(x, y);
                self.fnf_tiles[t] += 1;
            }
        }
    }

    /// Adds an exposure event of log step `step` to the pixels' integrals.
    #[inline(always)]
    fn add_edi(&mut self, e: &MappedEvent, clock: &RowClock, step: f32) {
        let exposure = clock.exposure_us();
        let one = |band: &mut Self, x: usize, y: usize, wt: f32| {
            let mid = clock.mid(y);
            let (start, _) = clock.window(mid);
            let i = band.index(x, y);
            band.edi[i].add(e.t, start, mid, exposure, step * wt);
            band.mark(i);
            let t = band.tile(x, y);
            band.edi_tiles[t] += 1;
        };
        if let Some((x, y)) = e.pixel {
            if self.owns(y as usize) {
                one(self, x as usize, y as usize, 1.0);
            }
            return;
        }
        for (x, y, wt) in corners(&self.tiling, e.x, e.y) {
            if wt > 0.0 && self.owns(y) {
                one(self, x, y, wt);
            }
        }
    }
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
                listed: vec![false; width * height],
                touched: Vec::new(),
                band_rows: Vec::new(),
            };
        } else {
            self.clear();
        }
        if deblur && self.edi.len() != width * height {
            self.edi = vec![EdiPixel::default(); width * height];
        }
    }

    /// Zeroes what the last use touched.
    fn clear(&mut self) {
        let has_edi = !self.edi.is_empty();
        for list in &mut self.touched {
            for &i in list.iter() {
                let i = i as usize;
                self.sums[i] = [0; 2];
                if has_edi {
                    self.edi[i] = EdiPixel::default();
                }
                self.listed[i] = false;
            }
            list.clear();
        }
        self.fnf_tiles.fill(0);
        self.edi_tiles.fill(0);
    }

    /// The workspace split into row bands, one per rayon thread (whole tile rows).
    fn bands(&mut self) -> Vec<Band<'_>> {
        let tiling = self.tiling.expect("prepare() first");
        let n = rayon::current_num_threads().clamp(1, tiling.rows);
        let w = tiling.width;
        let mut rows = Vec::with_capacity(n);
        let mut tile_row = 0;
        for b in 0..n {
            let next = (tiling.rows * (b + 1)) / n;
            rows.push((tile_row, next));
            tile_row = next;
        }
        let band_rows: Vec<(usize, usize)> = rows
            .iter()
            .map(|&(a, b)| (a * tiling.size, (b * tiling.size).min(tiling.height)))
            .collect();
        if band_rows != self.band_rows {
            // Another split than last time (another thread pool): move the listed pixels to
            // the bands that now own their rows.
            let all: Vec<u32> = self.touched.iter_mut().flat_map(std::mem::take).collect();
            self.touched = vec![Vec::new(); n];
            for i in all {
                let y = i as usize / w;
                let b = band_rows
                    .iter()
                    .position(|&(y0, y1)| y >= y0 && y < y1)
                    .expect("a band owns every row");
                self.touched[b].push(i);
            }
            self.band_rows = band_rows.clone();
        }
        let mut out = Vec::with_capacity(n);
        let (mut sums, mut fnf_tiles) = (&mut self.sums[..], &mut self.fnf_tiles[..]);
        let (mut edi, mut edi_tiles) = (&mut self.edi[..], &mut self.edi_tiles[..]);
        let mut listed = &mut self.listed[..];
        for ((&(t0, t1), &(y0, y1)), touched) in rows.iter().zip(&band_rows).zip(&mut self.touched)
        {
            let px = (y1 - y0) * w;
            let tl = (t1 - t0) * tiling.cols;
            let (s, rest) = std::mem::take(&mut sums).split_at_mut(px);
            sums = rest;
            let (ft, rest) = std::mem::take(&mut fnf_tiles).split_at_mut(tl);
            fnf_tiles = rest;
            let edi_px = px.min(edi.len());
            let (e, rest) = std::mem::take(&mut edi).split_at_mut(edi_px);
            edi = rest;
            let (et, rest) = std::mem::take(&mut edi_tiles).split_at_mut(tl);
            edi_tiles = rest;
            let (l, rest) = std::mem::take(&mut listed).split_at_mut(px);
            listed = rest;
            out.push(Band {
                y0,
                y1,
                tiling,
                tile0: t0 * tiling.cols,
                sums: s,
                fnf_tiles: ft,
                edi: e,
                edi_tiles: et,
                listed: l,
                touched,
            });
        }
        out
    }

    /// FnF sums for the frame's t_ref and, with `deblur`, the exposure integrals.
    pub fn accumulate(
        &mut self,
        frame: &FnfFrame<'_>,
        contrast: Contrast,
        deblur: bool,
    ) -> PassReport {
        let clock = frame.clock();
        let t_ref = frame.t_ref_us();
        let deblur = deblur && clock.exposure_us() > 0 && !self.edi.is_empty();
        let span = if deblur {
            clock.exposure_span()
        } else {
            clock.fnf_span(t_ref)
        };
        let mut report: PassReport = self
            .bands()
            .into_par_iter()
            .map(|mut band| {
                // Rows one beyond the band too: a sub-pixel event there can reach its pixels.
                let first = band.y0.saturating_sub(1);
                let last = band.y1.min(clock.height() - 1);
                let (a, b) = (clock.mid(first), clock.mid(last));
                let (mut lo, mut hi) = (a.min(t_ref), b.max(t_ref));
                if deblur {
                    lo = lo.min(clock.window(a).0);
                    hi = hi.max(clock.window(b).1);
                }
                let mut r = PassReport::default();
                frame.for_each_mapped(lo, hi, |e| {
                    // Counted by the band of the event's own row, so each is counted once.
                    let own = match e.pixel {
                        Some((_, y)) => band.owns(y as usize),
                        None => band.owns((e.y + 0.5).max(0.0) as usize),
                    };
                    if let Some(side) = Side::of(e.t, e.row_mid, t_ref) {
                        let sign = if side == Side::After { 1 } else { -1 };
                        band.add_sum(&e, e.on as usize ^ 1, sign);
                        if own {
                            r.fnf += 1;
                            r.flipped += (side == Side::Before) as usize;
                        }
                    }
                    if deblur {
                        let (start, end) = clock.window(e.row_mid);
                        if e.t >= start && e.t < end {
                            band.add_edi(&e, clock, contrast.step(e.on));
                            r.exposure += own as usize;
                        }
                    }
                });
                r
            })
            .reduce(PassReport::default, PassReport::add);
        report.pass = frame.count_span(span.0, span.1);
        report
    }

    /// Moves the FnF sums from t_ref `from` to `to` (`from <= to`): every pixel's log change
    /// `L(t_y) − L(t_ref)` loses the events of `[from, to)`, whatever its row.
    pub fn shift_t_ref(&mut self, frame: &FnfFrame<'_>, from: i64, to: i64) -> PassCounts {
        self.bands().into_par_iter().for_each(|mut band| {
            frame.for_each_mapped(from, to, |e| band.add_sum(&e, e.on as usize ^ 1, -1));
        });
        frame.count_span(from, to)
    }

    /// The log change `L(t_y) − L(t_ref)` at pixel `i`.
    #[inline(always)]
    pub fn delta(&self, i: usize, contrast: Contrast) -> f32 {
        let [on, off] = self.sums[i];
        (contrast.pos * on as f32 - contrast.neg * off as f32) / SCALE as f32
    }
}

/// The four bilinear corners of a real position (clamped to the frame) and their weights.
#[inline(always)]
pub(crate) fn corners(tiling: &Tiling, x: f32, y: f32) -> [(usize, usize, f32); 4] {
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
