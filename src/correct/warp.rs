//! `warp` and `linear`: move the RS image's pixels to where their content was at t_ref.
//!
//! Per tile, contrast maximisation ([`super::motion`]) estimates the displacement `d(τ)` of the
//! content from t_ref to t_ref + τ. The output pixel p takes the RS image at `q = p + d(τ_q)`,
//! where `τ_q = t(q_y) − t_ref` is the time of the RS row q lies in — solved by fixed-point
//! iteration, since vertical motion changes the row and so the time; sampled bilinearly.
//!
//! - `warp` estimates a quadratic-in-time `d` from the FnF events: each row contributes the
//!   events between its own time and t_ref, so the estimate describes exactly the intervals
//!   the rows need, without assuming constant speed.
//! - `linear` is the constant-velocity baseline the paper compares against (its Table 2): one
//!   velocity per tile from all of the tile's events over the readout (no FnF), scaled per row
//!   by `t_y − t_ref`.
//!
//! Tile trajectories are interpolated bilinearly between the centres of tiles that have an
//! estimate; a tile without one (too few events: nothing moved there, or no texture to see it
//! move) passes through untouched. Warping cannot fill occlusions nor follow illumination
//! changes — `integrate` can.
use rayon::prelude::*;

use super::accumulate::Workspace;
use super::motion::{Estimator, Model, TileEvents, Trajectory};
use super::photometric::apply;
use super::tiles::Tiling;
use super::{Contrast, Correction, CorrectionInput, CorrectionStats, Method, MotionStats, Options};
use crate::fnf::{FnfFrame, RowClock, Side};
use crate::image::FloatImage;

/// Events grouped by tile.
struct Buckets {
    start: Vec<usize>,
    x: Vec<f32>,
    y: Vec<f32>,
    tau_ms: Vec<f32>,
}

impl Buckets {
    fn of(tiling: &Tiling, x: Vec<f32>, y: Vec<f32>, tau: Vec<f32>) -> Self {
        let tile_of = |i: usize| {
            let xi = ((x[i] + 0.5).max(0.0) as usize).min(tiling.width - 1);
            let yi = ((y[i] + 0.5).max(0.0) as usize).min(tiling.height - 1);
            tiling.of(xi, yi)
        };
        let mut start = vec![0usize; tiling.count() + 1];
        for i in 0..x.len() {
            start[tile_of(i) + 1] += 1;
        }
        for k in 0..tiling.count() {
            start[k + 1] += start[k];
        }
        let mut fill = start.clone();
        let n = x.len();
        let (mut bx, mut by, mut bt) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        for i in 0..n {
            let k = tile_of(i);
            let j = fill[k];
            fill[k] += 1;
            bx[j] = x[i];
            by[j] = y[i];
            bt[j] = tau[i];
        }
        Self {
            start,
            x: bx,
            y: by,
            tau_ms: bt,
        }
    }

    fn tile(&self, k: usize) -> TileEvents<'_> {
        let r = self.start[k]..self.start[k + 1];
        TileEvents {
            x: &self.x[r.clone()],
            y: &self.y[r.clone()],
            tau_ms: &self.tau_ms[r],
        }
    }

    fn count(&self, k: usize) -> usize {
        self.start[k + 1] - self.start[k]
    }
}

/// `fill`: pixels whose RS sample lies outside the image (content that entered the view
/// during the readout) take `integrate`'s value instead of a replicated border.
pub(crate) fn correct(
    ws: &mut Workspace,
    input: &CorrectionInput<'_>,
    frame: &FnfFrame<'_>,
    options: &Options,
    method: Method,
    mut image: FloatImage,
    fill: bool,
) -> Correction {
    let (w, h, _) = input.rs.dims();
    let tiling = Tiling::new(w, h, options.tile);
    let t_ref = frame.t_ref_us();
    let clock = frame.clock();
    let model = if method == Method::Linear {
        Model::Constant
    } else {
        Model::Quadratic
    };
    let (mut x, mut y, mut tau) = (Vec::new(), Vec::new(), Vec::new());
    let mut stats = CorrectionStats {
        method: Some(method),
        t_ref_us: t_ref,
        tiles: tiling.count(),
        ..Default::default()
    };
    if model == Model::Quadratic {
        // FnF at tile resolution: a tile keeps the events between t_ref and its rows' times
        // (the union of its rows' FnF windows). Per-row windows would make the event density
        // grow towards the row farthest from t_ref, and contrast maximisation rewards moving
        // events into denser rows whatever the motion (see docs/correction.md).
        let windows: Vec<(i64, i64)> = (0..tiling.rows)
            .map(|ty| {
                let (_, ys) = tiling.bounds(ty * tiling.cols);
                let (a, b) = (clock.mid(ys.start), clock.mid(ys.end - 1));
                (a.min(t_ref), b.max(t_ref))
            })
            .collect();
        let (lo, hi) = clock.fnf_span(t_ref);
        let (mut kept, mut flipped) = (0, 0);
        let pass = frame.for_each_mapped(lo, hi, |e| {
            match Side::of(e.t, e.row_mid, t_ref) {
                Some(Side::After) => kept += 1,
                Some(Side::Before) => {
                    kept += 1;
                    flipped += 1;
                }
                None => {}
            }
            let yi = ((e.y + 0.5).max(0.0) as usize).min(h - 1);
            let (a, b) = windows[yi / tiling.size];
            if e.t >= a && e.t < b {
                x.push(e.x);
                y.push(e.y);
                tau.push((e.t - t_ref) as f32 / 1000.0);
            }
        });
        stats.events_in_span = pass.in_span;
        stats.events_outside_frame = pass.outside_frame;
        stats.events_fnf = kept;
        stats.events_flipped = flipped;
    } else {
        let (first, last) = (clock.mid(0), clock.mid(h - 1));
        let pass = frame.for_each_mapped(first, last + 1, |e| {
            x.push(e.x);
            y.push(e.y);
            tau.push((e.t - t_ref) as f32 / 1000.0);
        });
        stats.events_in_span = pass.in_span;
        stats.events_outside_frame = pass.outside_frame;
    }
    let buckets = Buckets::of(&tiling, x, y, tau);
    let mo = &options.motion;
    let estimates: Vec<(Option<Trajectory>, usize)> = (0..tiling.count())
        .into_par_iter()
        .map_init(Estimator::default, |est, k| {
            let n = buckets.count(k);
            if options.skip && n < mo.min_events {
                return (None, 0);
            }
            let (xs, ys) = tiling.bounds(k);
            let bounds = (
                xs.start as f32,
                ys.start as f32,
                xs.end as f32,
                ys.end as f32,
            );
            let before = est.evaluations;
            let traj = est.estimate(
                &buckets.tile(k),
                bounds,
                mo.max_displacement_px,
                model,
                mo.max_events,
            );
            (
                (n >= mo.min_events).then_some(traj),
                est.evaluations - before,
            )
        })
        .collect();
    let tiles: Vec<Option<Trajectory>> = estimates.iter().map(|e| e.0).collect();
    if std::env::var("WARP_DEBUG").is_ok() {
        for (k, t) in tiles.iter().enumerate() {
            let (_, ys) = tiling.bounds(k);
            if let Some(t) = t {
                let a = t.at((clock.mid(ys.start) - t_ref) as f32 / 1000.0);
                let b = t.at((clock.mid(ys.end - 1) - t_ref) as f32 / 1000.0);
                eprintln!(
                    "tile {k} n {} {t:?} d(top) {a:?} d(bottom) {b:?}",
                    buckets.count(k)
                );
            }
        }
    }
    let mut motion = MotionStats {
        evaluations: estimates.iter().map(|e| e.1).sum(),
        ..Default::default()
    };
    for (k, t) in tiles.iter().enumerate() {
        let n = buckets.count(k);
        match t {
            Some(traj) => {
                motion.tiles_estimated += 1;
                let (_, ys) = tiling.bounds(k);
                for row in [ys.start, ys.end - 1] {
                    let d = traj.at((clock.mid(row) - t_ref) as f32 / 1000.0);
                    motion.max_displacement_px = motion.max_displacement_px.max(d[0].hypot(d[1]));
                }
            }
            None if n > 0 => motion.tiles_too_few_events += 1,
            None => {}
        }
    }
    stats.tiles_active = motion.tiles_estimated;
    stats.tiles_skipped = if options.skip {
        tiles.iter().filter(|t| t.is_none()).count()
    } else {
        0
    };
    stats.motion = Some(motion);

    let fallback = fill.then(|| {
        ws.prepare(w, h, options.tile, false);
        ws.accumulate(frame, input.contrast, false);
        Fallback {
            ws,
            contrast: input.contrast,
            eps: input.log_eps,
        }
    });
    stats.pixels_changed = backward_warp(
        &mut image,
        input.rs,
        &tiling,
        &tiles,
        clock,
        t_ref,
        options.skip,
        fallback.as_ref(),
    );
    Correction { image, stats }
}

/// `integrate` for the pixels warping cannot fill.
struct Fallback<'a> {
    ws: &'a Workspace,
    contrast: Contrast,
    eps: f32,
}

/// Writes into `image` (a copy of `rs`) the RS image sampled at `q = p + d(t(q_y) − t_ref)`
/// for every pixel p whose tile has a trajectory (every pixel when not skipping: the others
/// then sample at q = p, which is the same value). Returns the pixels changed.
#[allow(clippy::too_many_arguments)]
fn backward_warp(
    image: &mut FloatImage,
    rs: &FloatImage,
    tiling: &Tiling,
    tiles: &[Option<Trajectory>],
    clock: &RowClock,
    t_ref: i64,
    skip: bool,
    fallback: Option<&Fallback<'_>>,
) -> usize {
    let (w, h, ch) = rs.dims();
    let (xmax, ymax) = ((w - 1) as f32, (h - 1) as f32);
    let field = Field::new(tiling, tiles);
    image
        .data_mut()
        .par_chunks_mut(w * ch)
        .enumerate()
        .map(|(py, row)| {
            let mut changed = 0;
            for px in 0..w {
                if skip && tiles[tiling.of(px, py)].is_none() {
                    continue;
                }
                let traj = field.at(px, py).unwrap_or_default();
                let (fx, fy) = (px as f32, py as f32);
                // The RS row q lies in sets the time, and the time sets q: three fixed-point
                // steps converge for any vertical speed below one row per row time.
                let mut q = (fx, fy);
                for _ in 0..3 {
                    let tau = (clock.mid_at(q.1) - t_ref) as f32 / 1000.0;
                    let d = traj.at(tau);
                    q = (fx + d[0], fy + d[1]);
                }
                let outside = !(q.0 >= 0.0 && q.0 <= xmax && q.1 >= 0.0 && q.1 <= ymax);
                let pixel = &mut row[px * ch..(px + 1) * ch];
                let mut differs = false;
                match fallback {
                    Some(f) if outside => {
                        let g = (-f.ws.delta(py * w + px, f.contrast)).exp();
                        for slot in pixel {
                            let v = apply(*slot, g, f.eps);
                            differs |= v != *slot;
                            *slot = v;
                        }
                    }
                    _ => {
                        for (c, slot) in pixel.iter_mut().enumerate() {
                            let v = rs.sample_bilinear(q.0, q.1, c);
                            differs |= v != *slot;
                            *slot = v;
                        }
                    }
                }
                changed += differs as usize;
            }
            changed
        })
        .sum()
}

/// Tile trajectories interpolated between tile centres.
struct Field<'a> {
    tiling: Tiling,
    tiles: &'a [Option<Trajectory>],
    /// Per column: (left tile, right tile, weight of the right one).
    cols: Vec<(usize, usize, f32)>,
    rows: Vec<(usize, usize, f32)>,
}

impl<'a> Field<'a> {
    fn new(tiling: &Tiling, tiles: &'a [Option<Trajectory>]) -> Self {
        let centres_x: Vec<f32> = (0..tiling.cols).map(|tx| tiling.centre(tx, 0).0).collect();
        let centres_y: Vec<f32> = (0..tiling.rows).map(|ty| tiling.centre(0, ty).1).collect();
        let lookup = |n: usize, centres: &[f32]| -> Vec<(usize, usize, f32)> {
            (0..n)
                .map(|p| {
                    let p = p as f32;
                    let i0 = centres.iter().rposition(|&c| c <= p).unwrap_or(0);
                    let i1 = (i0 + 1).min(centres.len() - 1);
                    let f = if i1 == i0 {
                        0.0
                    } else {
                        ((p - centres[i0]) / (centres[i1] - centres[i0])).clamp(0.0, 1.0)
                    };
                    (i0, i1, f)
                })
                .collect()
        };
        Self {
            tiling: *tiling,
            tiles,
            cols: lookup(tiling.width, &centres_x),
            rows: lookup(tiling.height, &centres_y),
        }
    }

    /// The trajectory at pixel (x, y); `None` when the pixel's own tile has none.
    fn at(&self, x: usize, y: usize) -> Option<Trajectory> {
        let own = self.tiles[self.tiling.of(x, y)]?;
        let (c0, c1, fx) = self.cols[x];
        let (r0, r1, fy) = self.rows[y];
        let mut acc = Trajectory::default();
        let mut total = 0.0;
        for (tx, ty, wt) in [
            (c0, r0, (1.0 - fx) * (1.0 - fy)),
            (c1, r0, fx * (1.0 - fy)),
            (c0, r1, (1.0 - fx) * fy),
            (c1, r1, fx * fy),
        ] {
            if wt <= 0.0 {
                continue;
            }
            if let Some(t) = &self.tiles[ty * self.tiling.cols + tx] {
                acc = acc.scaled_add(t, wt);
                total += wt;
            }
        }
        if total <= 0.0 {
            return Some(own);
        }
        Some(Trajectory::default().scaled_add(&acc, 1.0 / total))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::correct::scene::{Motion, Scene};
    use crate::image::Transfer;
    use crate::metrics::{for_metrics, psnr};
    use crate::timing::RowTiming;

    /// With the true trajectory the warp is limited only by bilinear resampling: this is the
    /// ceiling the estimated trajectories are compared with.
    #[test]
    fn the_true_trajectory_reconstructs_the_gs_image() {
        let timing = RowTiming::new(64, 10_000, 4_000, 0).unwrap();
        let t_ref = timing.row_mid_us(0);
        let motion = Motion {
            velocity: [1500.0, 500.0],
            acceleration: [4e5, 0.0],
            t0_us: t_ref,
        };
        let scene = Scene::translating(96, 64, 7, motion);
        let rs = scene.render_rs(&timing, 1);
        let truth = for_metrics(&scene.render_gs(t_ref), Transfer::Srgb);
        let tiling = Tiling::new(96, 64, 32);
        // d(τ) = v·τ + a·τ²/2 in px/ms and px/ms².
        let traj = Trajectory {
            b: [1.5, 0.5],
            c: [0.2, 0.0],
        };
        let tiles = vec![Some(traj); tiling.count()];
        let mut image = rs.clone();
        let clock = RowClock::new(&timing);
        let changed = backward_warp(&mut image, &rs, &tiling, &tiles, &clock, t_ref, true, None);
        let before = psnr(&for_metrics(&rs, Transfer::Srgb), &truth, 1.0).unwrap();
        let after = psnr(&for_metrics(&image, Transfer::Srgb), &truth, 1.0).unwrap();
        let crop = |img: &FloatImage| {
            FloatImage::from_fn(80, 48, 3, |x, y, p| {
                p.copy_from_slice(img.pixel(x + 8, y + 8))
            })
            .unwrap()
        };
        let inner = psnr(
            &crop(&for_metrics(&image, Transfer::Srgb)),
            &crop(&truth),
            1.0,
        )
        .unwrap();
        eprintln!("true-trajectory warp: {before:.2} → {after:.2} dB (interior {inner:.2})");
        assert!(after > before + 10.0, "{before} → {after}");
        assert!(changed > 96 * 60);
    }
}
