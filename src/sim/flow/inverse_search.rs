//! Patch-based inverse search (the DIS step): one translation per patch on a dense overlapping
//! grid by inverse-compositional Lucas–Kanade, then densification into a per-pixel field.
//!
//! Inverse compositional: the patch's gradients and 2×2 Hessian come from the *template*
//! (frame 0) and are computed once; each iteration only samples frame 1 at the current
//! displacement. Patches are mean-normalised (the residual ignores a constant brightness
//! offset), which keeps matching stable under exposure flicker between frames.
use rayon::prelude::*;

use super::field::FlowField;
use super::plane::Plane;

/// Patch and iteration settings for one level.
#[derive(Clone, Copy, Debug)]
pub(crate) struct SearchParams {
    pub patch: usize,
    pub stride: usize,
    pub iterations: usize,
    /// Integer displacements within ±radius (level pixels) of the start are tried before the
    /// descent (0 = none); used at the coarsest level only.
    pub scan_radius: usize,
}

/// Top-left corners of patches of `size` every `stride` along a side of `len` pixels, with a
/// last patch flush against the far border so every pixel is covered.
pub(crate) fn grid_positions(len: usize, size: usize, stride: usize) -> Vec<usize> {
    if len <= size {
        return vec![0];
    }
    let mut out: Vec<usize> = (0..=len - size).step_by(stride).collect();
    if *out.last().expect("at least 0") != len - size {
        out.push(len - size);
    }
    out
}

/// Patch translations on the grid, row-major (`ys.len()` rows of `xs.len()`).
pub(crate) struct PatchFlows {
    pub xs: Vec<usize>,
    pub ys: Vec<usize>,
    pub size: usize,
    pub flow: Vec<(f32, f32)>,
}

/// Whether a sample position lies inside the plane (half a pixel of slack).
#[inline]
fn inside(p: &Plane, x: f32, y: f32) -> bool {
    x >= -0.5 && y >= -0.5 && x <= p.width as f32 - 0.5 && y <= p.height as f32 - 0.5
}

/// One patch's template and its precomputed inverse-compositional system.
struct Patch<'a> {
    i1: &'a Plane,
    px: usize,
    py: usize,
    n: usize,
    t: [f32; 256],
    jx: [f32; 256],
    jy: [f32; 256],
    h: (f32, f32, f32),
    det: f32,
    t_mean: f32,
}

impl<'a> Patch<'a> {
    fn new(
        i0: &Plane,
        gx0: &Plane,
        gy0: &Plane,
        i1: &'a Plane,
        px: usize,
        py: usize,
        n: usize,
    ) -> Self {
        let mut p = Patch {
            i1,
            px,
            py,
            n,
            t: [0.0; 256],
            jx: [0.0; 256],
            jy: [0.0; 256],
            h: (0.0, 0.0, 0.0),
            det: 0.0,
            t_mean: 0.0,
        };
        let (mut gxm, mut gym, mut tm) = (0.0f32, 0.0f32, 0.0f32);
        for b in 0..n {
            for a in 0..n {
                let k = b * n + a;
                p.t[k] = i0.at(px + a, py + b);
                tm += p.t[k];
                p.jx[k] = gx0.at(px + a, py + b);
                p.jy[k] = gy0.at(px + a, py + b);
                gxm += p.jx[k];
                gym += p.jy[k];
            }
        }
        let inv = 1.0 / (n * n) as f32;
        let (gxm, gym) = (gxm * inv, gym * inv);
        p.t_mean = tm * inv;
        let (mut h11, mut h12, mut h22) = (0.0f32, 0.0f32, 0.0f32);
        for k in 0..n * n {
            p.jx[k] -= gxm;
            p.jy[k] -= gym;
            h11 += p.jx[k] * p.jx[k];
            h12 += p.jx[k] * p.jy[k];
            h22 += p.jy[k] * p.jy[k];
        }
        // A small ridge keeps flat or 1-D patches (aperture problem) from taking huge steps
        // along their ambiguous direction.
        let ridge = 1e-3 * (h11 + h22) + 1e-2;
        p.h = (h11 + ridge, h12, h22 + ridge);
        p.det = p.h.0 * p.h.2 - p.h.1 * p.h.1;
        p
    }

    fn centre(&self) -> (f32, f32) {
        let c = 0.5 * (self.n - 1) as f32;
        (self.px as f32 + c, self.py as f32 + c)
    }

    /// Samples frame 1 at displacement `d`; returns (samples, inside flags, count inside,
    /// mean of samples inside, mean of template inside).
    fn sample(&self, d: (f32, f32), w: &mut [f32; 256], ok: &mut [bool; 256]) -> (usize, f32, f32) {
        let n = self.n;
        let i1 = self.i1;
        let (fx, fy) = (self.px as f32 + d.0, self.py as f32 + d.1);
        // Fast path: the whole patch and its bilinear neighbours are inside, and one
        // displacement means one set of bilinear weights for every pixel of the patch.
        if fx >= 0.0
            && fy >= 0.0
            && fx + (n as f32) < (i1.width - 1) as f32
            && fy + (n as f32) < (i1.height - 1) as f32
        {
            let (x0, y0) = (fx as usize, fy as usize);
            let (ax, ay) = (fx - x0 as f32, fy - y0 as f32);
            let (w00, w10, w01, w11) = (
                (1.0 - ax) * (1.0 - ay),
                ax * (1.0 - ay),
                (1.0 - ax) * ay,
                ax * ay,
            );
            let stride = i1.width;
            let mut sw = 0.0f32;
            for b in 0..n {
                let top = &i1.data[(y0 + b) * stride + x0..(y0 + b) * stride + x0 + n + 1];
                let bot = &i1.data[(y0 + b + 1) * stride + x0..(y0 + b + 1) * stride + x0 + n + 1];
                for a in 0..n {
                    let v = w00 * top[a] + w10 * top[a + 1] + w01 * bot[a] + w11 * bot[a + 1];
                    w[b * n + a] = v;
                    sw += v;
                }
            }
            ok[..n * n].fill(true);
            let c = (n * n) as f32;
            return (n * n, sw / c, self.t_mean);
        }
        let (mut sw, mut st, mut count) = (0.0f32, 0.0f32, 0usize);
        for b in 0..n {
            for a in 0..n {
                let k = b * n + a;
                let (x, y) = ((self.px + a) as f32 + d.0, (self.py + b) as f32 + d.1);
                ok[k] = inside(i1, x, y);
                if ok[k] {
                    w[k] = i1.sample(x, y);
                    sw += w[k];
                    st += self.t[k];
                    count += 1;
                }
            }
        }
        let c = count.max(1) as f32;
        (count, sw / c, st / c)
    }

    /// Mean-normalised sum of squared differences at `d`, over the patch pixels whose match
    /// falls inside frame 1, scaled to the full patch. Infinite when fewer than a quarter fall
    /// inside: near the border the true match of a patch is partly outside, and comparing
    /// against clamped (replicated) border pixels would make a wrong displacement that stays
    /// inside look better than the right one.
    fn ssd(&self, d: (f32, f32)) -> f32 {
        let (mut w, mut ok) = ([0f32; 256], [false; 256]);
        let nn = self.n * self.n;
        let (count, wm, tm) = self.sample(d, &mut w, &mut ok);
        if count * 4 < nn {
            return f32::INFINITY;
        }
        let mut ssd = 0.0;
        for k in 0..nn {
            if ok[k] {
                let r = (w[k] - wm) - (self.t[k] - tm);
                ssd += r * r;
            }
        }
        ssd * nn as f32 / count as f32
    }

    /// Gauss–Newton from `start` (whose SSD is `start_ssd`); returns the result and its SSD.
    /// A patch that runs off (further than its own size) or gets worse keeps its start.
    fn descend(&self, start: (f32, f32), start_ssd: f32, iterations: usize) -> ((f32, f32), f32) {
        // NaN-safe: a flat patch (det 0) or a NaN determinant has nothing to descend on.
        if self.det.is_nan() || self.det <= 0.0 {
            return (start, start_ssd);
        }
        let nn = self.n * self.n;
        let (h11, h12, h22) = self.h;
        let (mut w, mut ok) = ([0f32; 256], [false; 256]);
        let mut d = start;
        for _ in 0..iterations {
            let (count, wm, tm) = self.sample(d, &mut w, &mut ok);
            if count * 4 < nn {
                break;
            }
            // Outside samples contribute no residual (the Hessian stays the full patch's: a
            // slightly short step, never a wrong direction).
            let (mut b1, mut b2) = (0.0f32, 0.0f32);
            for k in 0..nn {
                if ok[k] {
                    let r = (w[k] - wm) - (self.t[k] - tm);
                    b1 += self.jx[k] * r;
                    b2 += self.jy[k] * r;
                }
            }
            let du = (h22 * b1 - h12 * b2) / self.det;
            let dv = (h11 * b2 - h12 * b1) / self.det;
            d = (d.0 - du, d.1 - dv);
            if du * du + dv * dv < 1e-4 {
                break;
            }
        }
        let moved = ((d.0 - start.0).powi(2) + (d.1 - start.1).powi(2)).sqrt();
        let end_ssd = self.ssd(d);
        if moved <= self.n as f32 && end_ssd <= start_ssd {
            (d, end_ssd)
        } else {
            (start, start_ssd)
        }
    }

    /// Tries another displacement (a neighbour's, a scanned one): adopts it, after descending
    /// from it, when that beats the current one by more than rounding noise — on flat or
    /// identical patches every candidate scores ~0, and a candidate that wins by 1e-12 must not
    /// replace the zero motion.
    fn improve(&self, cur: &mut ((f32, f32), f32), cand: (f32, f32), iterations: usize) {
        let margin = 1e-3 * (self.n * self.n) as f32;
        let s = self.ssd(cand);
        if s + margin < cur.1 {
            let next = self.descend(cand, s, iterations);
            if next.1 + margin < cur.1 {
                *cur = next;
            }
        }
    }
}

/// Runs the inverse search on every patch. `init` is the dense field from the coarser level
/// (zeros at the coarsest). Each patch starts from the better (lower SSD) of that field at its
/// centre and its left neighbour's result; then three more sweeps (right to left, top to
/// bottom, bottom to top) offer each patch its neighbour's result. The sweeps carry a good
/// match across an object in any direction — without them an object that moves much further
/// than the background but is small at the coarse levels keeps the background's motion on the
/// side the first sweep reaches last.
pub(crate) fn search(
    i0: &Plane,
    gx0: &Plane,
    gy0: &Plane,
    i1: &Plane,
    init: &FlowField,
    params: SearchParams,
) -> PatchFlows {
    let n = params.patch.min(i0.width).min(i0.height).min(16);
    let xs = grid_positions(i0.width, n, params.stride);
    let ys = grid_positions(i0.height, n, params.stride);
    let (nx, ny) = (xs.len(), ys.len());
    let it = params.iterations;
    let patch = |gx: usize, gy: usize| Patch::new(i0, gx0, gy0, i1, xs[gx], ys[gy], n);
    // (displacement, SSD) per patch, row-major.
    let mut state = vec![((0f32, 0f32), 0f32); nx * ny];
    state.par_chunks_mut(nx).enumerate().for_each(|(gy, row)| {
        let mut left: Option<(f32, f32)> = None;
        for (gx, slot) in row.iter_mut().enumerate() {
            let p = patch(gx, gy);
            let (cx, cy) = p.centre();
            let centre = init.sample(cx, cy);
            let mut cur = (centre, p.ssd(centre));
            cur = p.descend(cur.0, cur.1, it);
            // Gauss–Newton only converges within about a texture correlation length, which
            // for fine, noise-like texture (gravel, foliage) is a pixel or two even at the
            // coarsest level; a scan there finds the basin of a large motion.
            let r = params.scan_radius as i32;
            if r > 0 {
                let mut best = (centre, f32::INFINITY);
                for dy in -r..=r {
                    for dx in -r..=r {
                        let d = (centre.0 + dx as f32, centre.1 + dy as f32);
                        let s = p.ssd(d);
                        if s < best.1 {
                            best = (d, s);
                        }
                    }
                }
                p.improve(&mut cur, best.0, it);
            }
            if let Some(l) = left {
                p.improve(&mut cur, l, it);
            }
            *slot = cur;
            left = Some(cur.0);
        }
    });
    state.par_chunks_mut(nx).enumerate().for_each(|(gy, row)| {
        for gx in (0..nx.saturating_sub(1)).rev() {
            let cand = row[gx + 1].0;
            patch(gx, gy).improve(&mut row[gx], cand, it);
        }
    });
    // Column sweeps on a transposed copy, so columns are contiguous and parallel.
    let mut cols: Vec<((f32, f32), f32)> = (0..nx * ny)
        .map(|k| state[(k % ny) * nx + k / ny])
        .collect();
    cols.par_chunks_mut(ny).enumerate().for_each(|(gx, col)| {
        for gy in 1..ny {
            let cand = col[gy - 1].0;
            patch(gx, gy).improve(&mut col[gy], cand, it);
        }
        for gy in (0..ny.saturating_sub(1)).rev() {
            let cand = col[gy + 1].0;
            patch(gx, gy).improve(&mut col[gy], cand, it);
        }
    });
    let flow = (0..nx * ny)
        .map(|k| cols[(k % nx) * ny + k / nx].0)
        .collect();
    PatchFlows {
        xs,
        ys,
        size: n,
        flow,
    }
}

/// For each coordinate along a side, the grid indices of the patches that cover it.
fn covering(positions: &[usize], size: usize, len: usize) -> Vec<(usize, usize)> {
    (0..len)
        .map(|x| {
            let first = positions.partition_point(|&p| p + size <= x);
            let end = positions.partition_point(|&p| p <= x);
            (first, end)
        })
        .collect()
}

/// Dense field from the patch translations: every pixel averages the patches that cover it,
/// each weighted by 1 / max(1, |I1(x + d) − I0(x)|) so patches that do not explain *this*
/// pixel (a motion boundary crossing the patch) count less.
pub(crate) fn densify(i0: &Plane, i1: &Plane, patches: &PatchFlows) -> FlowField {
    let (w, h) = (i0.width, i0.height);
    let cx = covering(&patches.xs, patches.size, w);
    let cy = covering(&patches.ys, patches.size, h);
    let nx = patches.xs.len();
    let mut out = FlowField::zeros(w, h);
    out.u
        .par_chunks_mut(w)
        .zip(out.v.par_chunks_mut(w))
        .enumerate()
        .for_each(|(y, (ru, rv))| {
            let (y0, y1) = cy[y];
            for x in 0..w {
                let (x0, x1) = cx[x];
                let base = i0.at(x, y);
                let (mut su, mut sv, mut sw) = (0.0f32, 0.0f32, 0.0f32);
                for gy in y0..y1 {
                    for gx in x0..x1 {
                        let d = patches.flow[gy * nx + gx];
                        let diff = (i1.sample(x as f32 + d.0, y as f32 + d.1) - base).abs();
                        let wt = 1.0 / diff.max(1.0);
                        su += wt * d.0;
                        sv += wt * d.1;
                        sw += wt;
                    }
                }
                if sw > 0.0 {
                    ru[x] = su / sw;
                    rv[x] = sv / sw;
                }
            }
        });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_covers_every_pixel() {
        assert_eq!(grid_positions(20, 8, 4), vec![0, 4, 8, 12]);
        assert_eq!(grid_positions(21, 8, 4), vec![0, 4, 8, 12, 13]);
        assert_eq!(grid_positions(5, 8, 4), vec![0]);
        let pos = grid_positions(21, 8, 4);
        for (x, (a, b)) in covering(&pos, 8, 21).into_iter().enumerate() {
            assert!(b > a, "pixel {x} uncovered");
            for &p in &pos[a..b] {
                assert!(p <= x && x < p + 8);
            }
        }
    }
}
