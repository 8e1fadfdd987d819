//! `warp` and `linear`: move the RS image's pixels to where their content was at t_ref.
//!
//! Per tile, contrast maximisation ([`super::motion`]) estimates the displacement `d(τ)` of the
//! content from t_ref to t_ref + τ. The output pixel p takes the RS image at `q = p + d(τ_q)`,
//! where `τ_q = t(q_y) − t_ref` is the time of the RS row q lies in — solved by fixed-point
//! iteration, since vertical motion changes the row and so the time; sampled bilinearly.
//!
//! - `warp` estimates a quadratic-in-time `d` from the FnF events: each row contributes the
//!   events between its own time and t_ref, so the estimate describes exactly the intervals
//!   the rows need, without assuming constant speed. (The whole readout's events, as
//!   `linear` takes them, measured better on the benchmark scenes but failed on strongly
//!   accelerating motion: `motion::Plan::of`.)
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
use super::motion::{
    significance, Anchors, Estimator, Model, Plan, TileEvents, Trajectory, SIGNIFICANCE_Z, WEAK_Z,
};
use super::photometric::apply;
use super::tiles::Tiling;
use super::{Contrast, Correction, CorrectionInput, CorrectionStats, Method, MotionStats, Options};
use crate::correct::fnf::{FnfFrame, RowClock, Side};
use crate::image::FloatImage;

/// Events grouped by tile.
struct Buckets {
    start: Vec<usize>,
    x: Vec<f32>,
    y: Vec<f32>,
    tau_ms: Vec<f32>,
}

impl Buckets {
    /// Groups entries `(tile, x, y, τ)` by tile (a counting sort; order kept within a tile).
    fn of(tiles: usize, k: Vec<u32>, x: Vec<f32>, y: Vec<f32>, tau: Vec<f32>) -> Self {
        let mut start = vec![0usize; tiles + 1];
        for &t in &k {
            start[t as usize + 1] += 1;
        }
        for t in 0..tiles {
            start[t + 1] += start[t];
        }
        let mut fill = start.clone();
        let n = k.len();
        let (mut bx, mut by, mut bt) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        for i in 0..n {
            let t = k[i] as usize;
            let j = fill[t];
            fill[t] += 1;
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

/// One correction's per-tile trajectories, kept by [`super::Corrector`] to start the next
/// frame's search from ([`Options::warm_start`]).
#[derive(Clone, Debug)]
pub(crate) struct Warm {
    method: Method,
    width: usize,
    height: usize,
    tile: usize,
    tiles: Vec<Option<Trajectory>>,
    /// Per tile: whether its own estimate beat rest significantly (else what it kept came
    /// from its neighbours or is rest).
    significant: Vec<bool>,
    /// Per tile: the events it had (a tile whose count changes a lot is searched cold).
    counts: Vec<usize>,
    /// Corrections this chain of warm starts has made (picks the tiles searched cold).
    frame: u64,
}

/// Whether a tile's events changed from `before` to `now` by more than a factor 2 (beyond
/// `min_events` of slack): the scene in it changed (motion appeared, stopped or sped up), so
/// the previous frame's trajectory says little and the cold search decides.
fn count_changed(before: usize, now: usize, min_events: usize) -> bool {
    now > 2 * before + min_events || 2 * now + min_events < before
}

/// In a warm-started frame, a tile whose own previous estimate was not significant (at rest,
/// or following its neighbours) is searched cold once every this many frames (round robin over
/// the tiles), and from its previous trajectory otherwise: that search finds motion that starts
/// gently, the periodic cold search motion that appears suddenly (within this many frames). A
/// tile that found significant motion and no longer does from its previous trajectory is always
/// searched cold (the motion changed).
const COLD_REFRESH_FRAMES: u64 = 4;

/// `fill`: pixels whose RS sample lies outside the image (content that entered the view
/// during the readout) take `integrate`'s value instead of a replicated border, and the
/// events then also judge the warp ([`super::trust`]): where they contradict it, the pixel
/// keeps the RS image.
///
/// `warm`: the previous frame's trajectories; used where they are of the same method and
/// tiling. Returns the correction and this frame's trajectories.
#[allow(clippy::too_many_arguments)]
pub(crate) fn correct(
    ws: &mut Workspace,
    input: &CorrectionInput<'_>,
    frame: &FnfFrame<'_>,
    options: &Options,
    method: Method,
    mut image: FloatImage,
    fill: bool,
    warm: Option<&Warm>,
) -> (Correction, Warm) {
    let (w, h, _) = input.rs.dims();
    let model = if method == Method::Linear {
        Model::Constant
    } else {
        Model::Quadratic
    };
    let mo = &options.motion;
    let plan = if options.warm_start {
        Plan::of(mo.search).live()
    } else {
        Plan::of(mo.search)
    };
    let tiling = Tiling::new(w, h, options.tile);
    let t_ref = frame.t_ref_us();
    let clock = frame.clock();
    let mut stats = CorrectionStats {
        method: Some(method),
        t_ref_us: t_ref,
        tiles: tiling.count(),
        ..Default::default()
    };
    let supports = supports(&tiling, clock, t_ref, model == Model::Constant);
    let lo = supports.iter().map(|s| s.lo).min().unwrap_or(t_ref);
    let hi = supports.iter().map(|s| s.hi).max().unwrap_or(t_ref);
    // The pass over the events, on two threads: each gathers one half of the time span, and
    // the halves are joined in time order (the order `Buckets` keeps within a tile).
    let mid = lo + (hi - lo) / 2;
    let (first, second) = rayon::join(
        || gather(frame, &tiling, &supports, t_ref, lo, mid),
        || gather(frame, &tiling, &supports, t_ref, mid, hi),
    );
    let gathered = first.then(second);
    stats.events_in_span = gathered.in_span;
    stats.events_outside_frame = gathered.outside_frame;
    if model == Model::Quadratic {
        stats.events_fnf = gathered.kept;
        stats.events_flipped = gathered.flipped;
    }
    let Gathered { ks, x, y, tau, .. } = gathered;
    let buckets = Buckets::of(tiling.count(), ks, x, y, tau);
    let warm = warm.filter(|p| {
        (p.method, p.width, p.height, p.tile) == (method, w, h, tiling.size)
            && p.tiles.len() == tiling.count()
    });
    let frame_index = warm.map_or(0, |p| p.frame + 1);
    let previous = warm.map(|p| (&p.tiles[..], &p.significant[..], &p.counts[..]));
    // Per tile: its best trajectory (`None`: too few events), the evaluations it took, how
    // significantly it beats zero motion (see `consensus` for what is accepted), and whether
    // the warm start gave it.
    let estimate_tile = |est: &mut Estimator, k: usize| -> TileEstimate {
        est.plan = plan;
        let n = buckets.count(k);
        if options.skip && n < mo.min_events {
            return (None, 0, 0.0, false);
        }
        let before = est.evaluations;
        let bounds = supports[k].bounds();
        let search = |est: &mut Estimator, start| {
            est.estimate(
                &buckets.tile(k),
                bounds,
                mo.max_displacement_px,
                model,
                plan.max_events,
                start,
            )
        };
        let start = previous.and_then(|(t, _, _)| t[k]);
        let was_significant = previous.is_some_and(|(_, z, _)| z[k]);
        let changed = previous.is_some_and(|(_, _, c)| count_changed(c[k], n, mo.min_events));
        let refresh = (frame_index + k as u64).is_multiple_of(COLD_REFRESH_FRAMES);
        let start = start.filter(|_| !changed && (was_significant || !refresh));
        let mut warmed = start.is_some();
        let mut e = if warmed && !was_significant {
            // At rest (or following its neighbours) before: a quick look first, and where
            // it finds motion (which appeared: it may be far from rest), the cold search.
            let quick = est.settle(
                &buckets.tile(k),
                bounds,
                mo.max_displacement_px,
                plan.max_events,
                start,
            );
            if quick.z >= SIGNIFICANCE_Z {
                warmed = false;
                search(est, None)
            } else {
                quick
            }
        } else {
            search(est, start)
        };
        // A warm start from significant motion that no longer finds it may have started in
        // the wrong basin (the motion changed): the full search decides.
        if warmed && was_significant && e.z < SIGNIFICANCE_Z {
            e = search(est, None);
            warmed = false;
        }
        (
            (n >= mo.min_events).then_some(e.trajectory),
            est.evaluations - before,
            e.z,
            warmed,
        )
    };
    let is_anchor = |k: usize| plan.anchors.contains(k % tiling.cols, k / tiling.cols);
    let mut estimates: Vec<TileEstimate> = (0..tiling.count())
        .into_par_iter()
        .map_init(Estimator::default, |est, k| {
            if is_anchor(k) {
                estimate_tile(est, k)
            } else {
                (None, 0, 0.0, false)
            }
        })
        .collect();
    if plan.anchors != Anchors::Every {
        let between: Vec<(usize, TileEstimate)> = (0..tiling.count())
            .into_par_iter()
            .filter(|&k| !is_anchor(k))
            .map_init(Estimator::default, |est, k| {
                est.plan = plan;
                let own = previous.and_then(|(t, _, _)| t[k]);
                if let Some(e) =
                    from_anchors(est, k, own, &tiling, &estimates, &buckets, &supports, mo)
                {
                    return (k, e);
                }
                // No anchor nearby found clear motion: a quick look from rest, and the tile's
                // own search only where that finds motion.
                let before = est.evaluations;
                let quick = est.settle(
                    &buckets.tile(k),
                    supports[k].bounds(),
                    mo.max_displacement_px,
                    plan.max_events,
                    None,
                );
                if quick.z >= SIGNIFICANCE_Z {
                    let (t, evaluations, z, warmed) = estimate_tile(est, k);
                    return (k, (t, evaluations + est.evaluations - before, z, warmed));
                }
                let n = buckets.count(k);
                let t = (n >= mo.min_events).then_some(quick.trajectory);
                (k, (t, est.evaluations - before, quick.z, false))
            })
            .collect();
        for (k, e) in between {
            estimates[k] = e;
        }
    }
    let estimates3: Vec<(Option<Trajectory>, usize, f64)> =
        estimates.iter().map(|e| (e.0, e.1, e.2)).collect();
    let tiles = consensus(
        &tiling,
        &supports,
        &buckets,
        &estimates3,
        mo,
        plan.max_events,
        clock,
        t_ref,
    );
    let mut motion = MotionStats {
        evaluations: estimates.iter().map(|e| e.1).sum(),
        tiles_warm: estimates
            .iter()
            .zip(&tiles)
            .filter(|(e, t)| e.3 && t.is_some())
            .count(),
        tiles_at_rest: estimates
            .iter()
            .filter(|e| e.0.is_some() && e.2 < SIGNIFICANCE_Z)
            .count(),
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
    if let Some(f) = &fallback {
        let moving: Vec<bool> = tiles
            .iter()
            .map(|t| t.is_some_and(|t| t != Trajectory::default()))
            .collect();
        let verdict = super::trust::revert_untrusted(
            &mut image,
            input.rs,
            f.eps,
            0.5 * (f.contrast.pos + f.contrast.neg),
            &tiling,
            &moving,
            |i| -f.ws.delta(i, f.contrast),
        );
        motion.tiles_fallback = verdict.tiles_reverted;
        motion.pixels_fallback = verdict.pixels_reverted;
        stats.pixels_changed -= verdict.pixels_reverted.min(stats.pixels_changed);
    }
    stats.motion = Some(motion);
    let warm = Warm {
        method,
        width: w,
        height: h,
        tile: tiling.size,
        tiles: tiles.clone(),
        significant: estimates.iter().map(|e| e.2 >= SIGNIFICANCE_Z).collect(),
        counts: (0..tiling.count()).map(|k| buckets.count(k)).collect(),
        frame: frame_index,
    };
    (Correction { image, stats }, warm)
}

/// A tile's trajectory (`None`: too few events), the evaluations it took, how significantly
/// it beats rest, and whether the warm start gave it.
type TileEstimate = (Option<Trajectory>, usize, f64, bool);

/// A tile between anchors ([`Anchors`]): of the trajectories its neighbouring
/// anchors found significantly, their mean, its own from the previous frame (`previous`,
/// live) and rest, the one its own events sharpen most. `None` where no neighbouring anchor
/// found significant motion. (An anchor's chance alignment of noise is not offered: half of
/// its support's events are the tile's, which would make it look significant here too.)
#[allow(clippy::too_many_arguments)]
fn from_anchors(
    est: &mut Estimator,
    k: usize,
    previous: Option<Trajectory>,
    tiling: &Tiling,
    anchors: &[TileEstimate],
    buckets: &Buckets,
    supports: &[Support],
    mo: &super::MotionOptions,
) -> Option<TileEstimate> {
    let n = buckets.count(k);
    if n < mo.min_events {
        return Some((None, 0, 0.0, false));
    }
    let (tx, ty) = ((k % tiling.cols) as i64, (k / tiling.cols) as i64);
    let mut candidates: Vec<Trajectory> = Vec::with_capacity(6);
    for dy in -1..=1 {
        for dx in -1..=1 {
            let (nx, ny) = (tx + dx, ty + dy);
            if nx < 0 || ny < 0 || nx as usize >= tiling.cols || ny as usize >= tiling.rows {
                continue;
            }
            let (t, _, z, _) = anchors[ny as usize * tiling.cols + nx as usize];
            if let Some(t) = t.filter(|_| z >= SIGNIFICANCE_Z) {
                candidates.push(t);
            }
        }
    }
    if candidates.is_empty() {
        return None;
    }
    if candidates.len() > 1 {
        let w = 1.0 / candidates.len() as f32;
        let mean = candidates
            .iter()
            .fold(Trajectory::default(), |m, t| m.scaled_add(t, w));
        candidates.push(mean);
    }
    let own = previous.map(|p| {
        candidates.push(p);
        candidates.len() - 1
    });
    candidates.push(Trajectory::default());
    let before = est.evaluations;
    let scores = est.scores(
        &buckets.tile(k),
        supports[k].bounds(),
        mo.max_displacement_px,
        est.plan.max_events,
        &candidates,
    )?;
    let rest = *scores.last()?;
    let best =
        (0..candidates.len()).max_by(|&a, &b| scores[a].total_cmp(&scores[b]).then(b.cmp(&a)))?;
    let (trajectory, z) = (candidates[best], significance(scores[best], rest));
    Some((
        Some(trajectory),
        est.evaluations - before,
        z,
        own == Some(best),
    ))
}

/// What one pass over a time span of the events gathered: per (tile, event) entry the tile,
/// position and time since t_ref (ms), and the pass's counts.
#[derive(Default)]
struct Gathered {
    ks: Vec<u32>,
    x: Vec<f32>,
    y: Vec<f32>,
    tau: Vec<f32>,
    /// Events inside the FnF window of their row, and of those the ones before t_ref.
    kept: usize,
    flipped: usize,
    in_span: usize,
    outside_frame: usize,
}

impl Gathered {
    /// This span followed by `later`'s.
    fn then(mut self, later: Gathered) -> Gathered {
        self.ks.extend(later.ks);
        self.x.extend(later.x);
        self.y.extend(later.y);
        self.tau.extend(later.tau);
        self.kept += later.kept;
        self.flipped += later.flipped;
        self.in_span += later.in_span;
        self.outside_frame += later.outside_frame;
        self
    }
}

/// The events of `[lo, hi)` for every tile whose support holds them (at most 2×2 tiles:
/// supports overlap by half a tile).
fn gather(
    frame: &FnfFrame<'_>,
    tiling: &Tiling,
    supports: &[Support],
    t_ref: i64,
    lo: i64,
    hi: i64,
) -> Gathered {
    let half = (tiling.size / 2) as f32;
    let size = tiling.size as f32;
    let mut g = Gathered::default();
    let pass = frame.for_each_mapped(lo, hi, |e| {
        match Side::of(e.t, e.row_mid, t_ref) {
            Some(Side::After) => g.kept += 1,
            Some(Side::Before) => {
                g.kept += 1;
                g.flipped += 1;
            }
            None => {}
        }
        let tx0 = ((e.x - half).max(0.0) / size) as usize;
        let ty0 = ((e.y - half).max(0.0) / size) as usize;
        let tx1 = (((e.x + half).max(0.0) / size) as usize).min(tiling.cols - 1);
        let ty1 = (((e.y + half).max(0.0) / size) as usize).min(tiling.rows - 1);
        for ty in ty0..=ty1 {
            for tx in tx0..=tx1 {
                let k = ty * tiling.cols + tx;
                let sp = &supports[k];
                if e.x >= sp.x0
                    && e.x < sp.x1
                    && e.y >= sp.y0
                    && e.y < sp.y1
                    && e.t >= sp.lo
                    && e.t < sp.hi
                {
                    g.ks.push(k as u32);
                    g.x.push(e.x);
                    g.y.push(e.y);
                    g.tau.push((e.t - t_ref) as f32 / 1000.0);
                }
            }
        }
    });
    g.in_span = pass.in_span;
    g.outside_frame = pass.outside_frame;
    g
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
                        let mut sample = [0f32; 4];
                        let sample = &mut sample[..ch.min(4)];
                        rs.sample_bilinear_pixel(q.0, q.1, sample);
                        for (slot, &v) in pixel.iter_mut().zip(sample.iter()) {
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

/// Where a tile's motion is estimated from: the tile grown by half a tile on every side
/// (clipped to the frame), so neighbouring supports overlap and each estimate rests on about
/// four tiles' worth of events; and the time window its events come from.
struct Support {
    x0: f32,
    y0: f32,
    x1: f32,
    y1: f32,
    lo: i64,
    hi: i64,
}

impl Support {
    fn bounds(&self) -> (f32, f32, f32, f32) {
        (self.x0, self.y0, self.x1, self.y1)
    }
}

/// Supports of every tile and the time window their events come from. `full_readout`
/// (`linear`, the constant-velocity baseline): the whole readout. Otherwise (`warp`) FnF at
/// support resolution: the events between t_ref and the times of the support's rows, i.e. the
/// union of those rows' FnF windows (per-row windows would make the event density grow towards
/// the row farthest from t_ref, and contrast maximisation rewards moving events into denser
/// rows whatever the motion).
fn supports(tiling: &Tiling, clock: &RowClock, t_ref: i64, full_readout: bool) -> Vec<Support> {
    let half = tiling.size / 2;
    let h = tiling.height;
    (0..tiling.count())
        .map(|k| {
            let (xs, ys) = tiling.bounds(k);
            let (y0, y1) = (ys.start.saturating_sub(half), (ys.end + half).min(h));
            let (lo, hi) = if full_readout {
                (clock.mid(0), clock.mid(h - 1) + 1)
            } else {
                (clock.mid(y0).min(t_ref), clock.mid(y1 - 1).max(t_ref))
            };
            Support {
                x0: xs.start.saturating_sub(half) as f32 - 0.5,
                y0: y0 as f32 - 0.5,
                x1: (xs.end + half).min(tiling.width) as f32 - 0.5,
                y1: y1 as f32 - 0.5,
                lo,
                hi,
            }
        })
        .collect()
}

/// One round of neighbourhood consensus on the independent estimates. A tile whose own motion
/// is not significant against rest (`SIGNIFICANCE_Z`) is first decided by its neighbours'
/// agreement (`docs/correction.md` §5.4): coherent weak evidence goes on as below, agreeing
/// neighbours that its own events do not contradict are followed, and otherwise it stays at
/// rest. Each estimated tile
/// scores its own trajectory, its 8 neighbours' and zero motion on its own events; of those
/// within [`CONSENSUS_TOLERANCE`] of the best score it keeps the one closest to the median of
/// the neighbourhood's displacements (at the tile's farthest row time). Where the tile's events
/// decide clearly (an object moving on its own) only its own trajectory is within tolerance
/// and it stays; where they barely decide (few events, small motion, a texture that aligns
/// with itself at another shift) the neighbourhood's agreement does.
#[allow(clippy::too_many_arguments)]
fn consensus(
    tiling: &Tiling,
    supports: &[Support],
    buckets: &Buckets,
    estimates: &[(Option<Trajectory>, usize, f64)],
    mo: &super::MotionOptions,
    max_events: usize,
    clock: &RowClock,
    t_ref: i64,
) -> Vec<Option<Trajectory>> {
    (0..tiling.count())
        .into_par_iter()
        .map_init(Estimator::default, |est, k| {
            let raw = estimates[k].0?;
            let (tx, ty) = ((k % tiling.cols) as i64, (k / tiling.cols) as i64);
            let (_, ys) = tiling.bounds(k);
            let far = far_time(ys.clone(), clock, t_ref);
            let neighbours: Vec<(Trajectory, f64)> = (-1..=1)
                .flat_map(|dy| (-1..=1).map(move |dx| (dx, dy)))
                .filter(|&d| d != (0, 0))
                .filter_map(|(dx, dy)| {
                    let (nx, ny) = (tx + dx, ty + dy);
                    let inside = nx >= 0
                        && ny >= 0
                        && (nx as usize) < tiling.cols
                        && (ny as usize) < tiling.rows;
                    inside
                        .then(|| &estimates[ny as usize * tiling.cols + nx as usize])
                        .and_then(|e| e.0.map(|t| (t, e.2)))
                })
                .collect();
            // What a neighbour offers as a candidate: its trajectory if its own events gave at
            // least weak evidence, rest otherwise.
            let effective = |(t, z): (Trajectory, f64)| {
                if z >= WEAK_Z {
                    t
                } else {
                    Trajectory::default()
                }
            };
            let z = estimates[k].2;
            if z < SIGNIFICANCE_Z {
                // The tile's own events could not tell motion from rest clearly.
                // 1. Weak evidence that at least half of the neighbours share (their own
                //    weak-or-better estimates within `AGREE_PX` or 25 %): it goes on to the
                //    consensus below like a significant one — chance alignments of noise point
                //    anywhere, real motion is coherent.
                let d = raw.at(far);
                let agree = neighbours
                    .iter()
                    .filter(|(t, nz)| {
                        let e = t.at(far);
                        *nz >= WEAK_Z
                            && (e[0] - d[0]).hypot(e[1] - d[1])
                                <= AGREE_PX.max(0.25 * d[0].hypot(d[1]))
                    })
                    .count();
                let coherent = z >= WEAK_Z && agree > 0 && agree * 2 >= neighbours.len();
                if !coherent {
                    // 2. At least half of the neighbours agreeing on a motion (weak evidence or
                    //    better, within `AGREE_PX` or 25 % of the one nearest to their median):
                    //    that one. 3. Otherwise at rest.
                    let moving: Vec<Trajectory> = neighbours
                        .iter()
                        .filter(|(_, nz)| *nz >= WEAK_Z)
                        .map(|(t, _)| *t)
                        .collect();
                    if moving.is_empty() {
                        return Some(Trajectory::default());
                    }
                    let m = medoid(&moving, far);
                    let dm = m.at(far);
                    let near = moving
                        .iter()
                        .filter(|t| {
                            let e = t.at(far);
                            (e[0] - dm[0]).hypot(e[1] - dm[1])
                                <= AGREE_PX.max(0.25 * dm[0].hypot(dm[1]))
                        })
                        .count();
                    if near * 2 < neighbours.len() {
                        return Some(Trajectory::default());
                    }
                    // ... provided the tile's own events do not contradict it: they must favour
                    // it over rest by at least the weak margin.
                    let own_view = est.scores(
                        &buckets.tile(k),
                        supports[k].bounds(),
                        mo.max_displacement_px,
                        max_events,
                        &[m, Trajectory::default()],
                    );
                    return Some(match own_view {
                        Some(s) if significance(s[0], s[1]) >= WEAK_Z => m,
                        _ => Trajectory::default(),
                    });
                }
            }
            let own = raw;
            let neighbour_trajectories: Vec<Trajectory> =
                neighbours.iter().map(|&n| effective(n)).collect();
            let mut candidates = vec![own];
            candidates.extend(neighbour_trajectories);
            let neighbourhood = candidates.len();
            candidates.push(Trajectory::default());
            let bounds = supports[k].bounds();
            let Some(scores) = est.scores(
                &buckets.tile(k),
                bounds,
                mo.max_displacement_px,
                max_events,
                &candidates,
            ) else {
                return Some(own);
            };
            let best = scores.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let at: Vec<[f32; 2]> = candidates.iter().map(|c| c.at(far)).collect();
            let median = |axis: usize| {
                let mut v: Vec<f32> = at[..neighbourhood].iter().map(|d| d[axis]).collect();
                v.sort_by(f32::total_cmp);
                v[v.len() / 2]
            };
            let m = [median(0), median(1)];
            let pick = (0..candidates.len())
                .filter(|&i| scores[i] >= best - CONSENSUS_TOLERANCE * best.abs())
                .min_by(|&a, &b| {
                    let da = (at[a][0] - m[0]).hypot(at[a][1] - m[1]);
                    let db = (at[b][0] - m[0]).hypot(at[b][1] - m[1]);
                    da.total_cmp(&db)
                })
                .unwrap_or(0);
            Some(candidates[pick])
        })
        .collect()
}

/// The time (ms from t_ref) of the tile rows' farthest from t_ref, where displacements are
/// compared.
fn far_time(ys: std::ops::Range<usize>, clock: &RowClock, t_ref: i64) -> f32 {
    [ys.start, ys.end - 1]
        .into_iter()
        .map(|r| (clock.mid(r) - t_ref) as f32 / 1000.0)
        .fold(0f32, |m, t| if t.abs() > m.abs() { t } else { m })
}

/// The trajectory of `set` whose displacement at `tau` is nearest to the set's per-axis median.
fn medoid(set: &[Trajectory], tau: f32) -> Trajectory {
    let at: Vec<[f32; 2]> = set.iter().map(|t| t.at(tau)).collect();
    let median = |axis: usize| {
        let mut v: Vec<f32> = at.iter().map(|d| d[axis]).collect();
        v.sort_by(f32::total_cmp);
        v[v.len() / 2]
    };
    let m = [median(0), median(1)];
    let i = (0..set.len())
        .min_by(|&a, &b| {
            let da = (at[a][0] - m[0]).hypot(at[a][1] - m[1]);
            let db = (at[b][0] - m[0]).hypot(at[b][1] - m[1]);
            da.total_cmp(&db)
        })
        .unwrap_or(0);
    set[i]
}

/// Neighbouring weak estimates within this distance (px, at the tile's farthest row time; or
/// 25 % of the displacement when that is more) agree ([`consensus`]).
const AGREE_PX: f32 = 1.0;

/// Relative score margin within which a tile defers to its neighbourhood ([`consensus`]).
const CONSENSUS_TOLERANCE: f64 = 0.05;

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
    use crate::correct::analytic_scene::{AnalyticScene, Motion};
    use crate::correct::metrics::{for_metrics, psnr};
    use crate::image::Transfer;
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
        let scene = AnalyticScene::translating(96, 64, 7, motion);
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
