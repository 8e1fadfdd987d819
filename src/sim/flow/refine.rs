//! Variational refinement (the last step of DIS at every level, after Brox et al. 2004 and
//! DeepFlow): minimises, over a flow increment (du, dv),
//!
//! ```text
//! E = Σ δ·Ψ(brightness residual²) + γ·Ψ(gradient residual²) + α·Ψ(|∇(u+du)|² + |∇(v+dv)|²)
//! ```
//!
//! with Ψ(s²) = √(s² + ε²) (a smooth L1), residuals linearised around the current flow. The
//! patch search is blocky and only as precise as a patch; this step makes the field
//! sub-pixel accurate where there is texture and fills textureless areas smoothly from their
//! surroundings, while the robust smoothness keeps motion boundaries sharp.
//!
//! Solver: lagged fixed-point iterations (Ψ' frozen) with red–black successive
//! over-relaxation. Red pixels only have black neighbours, so one colour is updated in
//! parallel rows while the other is read from a snapshot — exactly Gauss–Seidel, no races.
use rayon::prelude::*;

use super::field::FlowField;
use super::plane::Plane;

/// Weights and iteration counts of the refinement (intensities in 0..255 units).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RefineParams {
    /// Smoothness weight α.
    pub alpha: f32,
    /// Gradient-constancy weight γ (robust to additive brightness changes).
    pub gamma: f32,
    /// Brightness-constancy weight δ.
    pub delta: f32,
    /// Fixed-point (re-linearisation of Ψ') iterations.
    pub outer: usize,
    /// SOR sweeps per fixed-point iteration.
    pub inner: usize,
    /// Over-relaxation factor ω ∈ (0, 2).
    pub omega: f32,
}

impl Default for RefineParams {
    fn default() -> Self {
        Self {
            alpha: 300.0,
            gamma: 10.0,
            delta: 5.0,
            outer: 5,
            inner: 5,
            omega: 1.6,
        }
    }
}

const EPS2: f32 = 1e-6; // ε = 0.001

#[inline]
fn psi_deriv(s2: f32) -> f32 {
    0.5 / (s2 + EPS2).sqrt()
}

/// Backward warp of a plane by a flow: `out(x) = p(x + flow(x))` (bilinear, border clamp),
/// plus whether each sample fell inside the plane.
pub(crate) fn warp_plane(p: &Plane, flow: &FlowField) -> (Plane, Vec<bool>) {
    let (w, h) = (p.width, p.height);
    let mut out = Plane::zeros(w, h);
    let mut inside = vec![false; w * h];
    out.data
        .par_chunks_mut(w)
        .zip(inside.par_chunks_mut(w))
        .enumerate()
        .for_each(|(y, (row, ins))| {
            for x in 0..w {
                let (u, v) = flow.at(x, y);
                let (sx, sy) = (x as f32 + u, y as f32 + v);
                row[x] = p.sample(sx, sy);
                ins[x] = sx >= 0.0 && sy >= 0.0 && sx <= (w - 1) as f32 && sy <= (h - 1) as f32;
            }
        });
    (out, inside)
}

/// Per-pixel terms of the linearised data energy, fixed during one warp.
struct DataTerms {
    ix: Vec<f32>,
    iy: Vec<f32>,
    iz: Vec<f32>,
    ixx: Vec<f32>,
    ixy: Vec<f32>,
    iyy: Vec<f32>,
    ixz: Vec<f32>,
    iyz: Vec<f32>,
    valid: Vec<bool>,
}

fn data_terms(i0: &Plane, i1: &Plane, flow: &FlowField) -> DataTerms {
    let (warped, valid) = warp_plane(i1, flow);
    let (gx0, gy0) = i0.gradients();
    let (gxw, gyw) = warped.gradients();
    let avg = |a: &Plane, b: &Plane| Plane {
        width: a.width,
        height: a.height,
        data: a
            .data
            .iter()
            .zip(&b.data)
            .map(|(p, q)| 0.5 * (p + q))
            .collect(),
    };
    let ix = avg(&gx0, &gxw);
    let iy = avg(&gy0, &gyw);
    let (ixx, ixy_a) = ix.gradients();
    let (iyx, iyy) = iy.gradients();
    let diff = |a: &Plane, b: &Plane| -> Vec<f32> {
        a.data.iter().zip(&b.data).map(|(p, q)| p - q).collect()
    };
    DataTerms {
        iz: diff(&warped, i0),
        ixz: diff(&gxw, &gx0),
        iyz: diff(&gyw, &gy0),
        ixy: ixy_a
            .data
            .iter()
            .zip(&iyx.data)
            .map(|(p, q)| 0.5 * (p + q))
            .collect(),
        ix: ix.data,
        iy: iy.data,
        ixx: ixx.data,
        iyy: iyy.data,
        valid,
    }
}

/// Per-pixel constants of one fixed-point iteration's linear system.
#[derive(Clone, Copy, Debug, Default)]
struct Sys {
    rhs_u: f32,
    rhs_v: f32,
    a12: f32,
    inv_u: f32,
    inv_v: f32,
    /// α-scaled edge weights to the left, right, upper and lower neighbours (0 at the border).
    wl: f32,
    wr: f32,
    wu: f32,
    wd: f32,
}

/// Pixels of one colour of the red–black checkerboard, stored contiguously: pixel (x, y) has
/// colour (x + y) mod 2 and sits at `y·half + x/2` of its colour's array. A half-sweep then
/// streams only its own colour's constants and writes only its own array, while reading the
/// other colour's (unchanged) values — no copies, no races.
struct Split<T> {
    half: usize,
    colour: [Vec<T>; 2],
}

impl<T: Copy + Default + Send + Sync> Split<T> {
    fn new(w: usize, h: usize) -> Self {
        let half = w.div_ceil(2);
        Self {
            half,
            colour: [vec![T::default(); half * h], vec![T::default(); half * h]],
        }
    }
}

/// Refines `flow` (mapping `i0` onto `i1`) in place.
pub(crate) fn refine(i0: &Plane, i1: &Plane, flow: &mut FlowField, p: &RefineParams) {
    let (w, h) = (i0.width, i0.height);
    let n = w * h;
    if p.outer == 0 || n < 4 {
        return;
    }
    let d = data_terms(i0, i1, flow);
    let mut du = vec![0f32; n];
    let mut dv = vec![0f32; n];
    // a11, a12, a22, b1, b2 per pixel.
    let mut coef = vec![[0f32; 5]; n];
    let mut psi_s = vec![0f32; n];
    let mut sys: Split<Sys> = Split::new(w, h);
    // (du, dv) per pixel, split by colour.
    let mut inc: Split<(f32, f32)> = Split::new(w, h);
    let half = sys.half;
    for _ in 0..p.outer {
        // Data coefficients with Ψ' at the current increment.
        coef.par_iter_mut().enumerate().for_each(|(i, c)| {
            if !d.valid[i] {
                *c = [0.0; 5];
                return;
            }
            let e_i = d.iz[i] + d.ix[i] * du[i] + d.iy[i] * dv[i];
            let e_gx = d.ixz[i] + d.ixx[i] * du[i] + d.ixy[i] * dv[i];
            let e_gy = d.iyz[i] + d.ixy[i] * du[i] + d.iyy[i] * dv[i];
            let wi = p.delta * psi_deriv(e_i * e_i);
            let wg = p.gamma * psi_deriv(e_gx * e_gx + e_gy * e_gy);
            let (ix, iy, ixx, ixy, iyy) = (d.ix[i], d.iy[i], d.ixx[i], d.ixy[i], d.iyy[i]);
            *c = [
                wi * ix * ix + wg * (ixx * ixx + ixy * ixy),
                wi * ix * iy + wg * (ixx * ixy + ixy * iyy),
                wi * iy * iy + wg * (ixy * ixy + iyy * iyy),
                -(wi * ix * d.iz[i] + wg * (ixx * d.ixz[i] + ixy * d.iyz[i])),
                -(wi * iy * d.iz[i] + wg * (ixy * d.ixz[i] + iyy * d.iyz[i])),
            ];
        });
        // Smoothness Ψ' of the total flow, forward differences.
        psi_s.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
            for (x, out) in row.iter_mut().enumerate() {
                let i = y * w + x;
                let (uc, vc) = (flow.u[i] + du[i], flow.v[i] + dv[i]);
                let mut s2 = 0.0;
                if x + 1 < w {
                    let j = i + 1;
                    s2 += (flow.u[j] + du[j] - uc).powi(2) + (flow.v[j] + dv[j] - vc).powi(2);
                }
                if y + 1 < h {
                    let j = i + w;
                    s2 += (flow.u[j] + du[j] - uc).powi(2) + (flow.v[j] + dv[j] - vc).powi(2);
                }
                *out = psi_deriv(s2);
            }
        });
        // Everything the SOR sweeps need that does not change during them: edge weights
        // (α·mean Ψ' of the two pixels), right-hand sides including the smoothness pull of
        // the *fixed* flow (α Σ w_ij (u_j − u_i)), the coupling a12 and the inverse diagonals.
        for colour in 0..2 {
            sys.colour[colour]
                .par_chunks_mut(half)
                .zip(inc.colour[colour].par_chunks_mut(half))
                .enumerate()
                .for_each(|(y, (row, irow))| {
                    for x in ((y + colour) % 2..w).step_by(2) {
                        let i = y * w + x;
                        let edge = |j: usize| 0.5 * p.alpha * (psi_s[i] + psi_s[j]);
                        let wr = if x + 1 < w { edge(i + 1) } else { 0.0 };
                        let wl = if x > 0 { edge(i - 1) } else { 0.0 };
                        let wd = if y + 1 < h { edge(i + w) } else { 0.0 };
                        let wu = if y > 0 { edge(i - w) } else { 0.0 };
                        let (ui, vi) = (flow.u[i], flow.v[i]);
                        let (mut pull_u, mut pull_v) = (0.0, 0.0);
                        for (wt, j) in [
                            (wr, i + 1),
                            (wl, i.wrapping_sub(1)),
                            (wd, i + w),
                            (wu, i.wrapping_sub(w)),
                        ] {
                            if wt != 0.0 {
                                pull_u += wt * (flow.u[j] - ui);
                                pull_v += wt * (flow.v[j] - vi);
                            }
                        }
                        let c = coef[i];
                        let sw = wr + wd + wl + wu;
                        row[x / 2] = Sys {
                            rhs_u: c[3] + pull_u,
                            rhs_v: c[4] + pull_v,
                            a12: c[1],
                            inv_u: 1.0 / (c[0] + sw),
                            inv_v: 1.0 / (c[2] + sw),
                            wl,
                            wr,
                            wu,
                            wd,
                        };
                        irow[x / 2] = (du[i], dv[i]);
                    }
                });
        }
        for _ in 0..p.inner {
            for colour in 0..2 {
                let [red, black] = &mut inc.colour;
                let (mine, other) = if colour == 0 {
                    (red, &*black)
                } else {
                    (black, &*red)
                };
                let consts = &sys.colour[colour];
                mine.par_chunks_mut(half)
                    .zip(consts.par_chunks(half))
                    .enumerate()
                    .for_each(|(y, (row, crow))| {
                        // Neighbours are of the other colour: for x = s + 2k, the left one is
                        // at k − 1 + s and the right one at k + s in this row, the upper and
                        // lower ones at k in the rows above and below. Where a neighbour does
                        // not exist its weight is 0, so any valid index will do — the loop
                        // stays branch-free.
                        let s = (y + colour) % 2;
                        let count = (w - s).div_ceil(2);
                        let same = &other[y * half..(y + 1) * half];
                        let up = &other[y.saturating_sub(1) * half..][..half];
                        let down = &other[(y + 1).min(h - 1) * half..][..half];
                        for k in 0..count {
                            let e = &crow[k];
                            let l = same[(k + s).max(1) - 1];
                            let r = same[(k + s).min(half - 1)];
                            let (a, b) = (up[k], down[k]);
                            let nu = e.wl * l.0 + e.wr * r.0 + e.wu * a.0 + e.wd * b.0;
                            let nv = e.wl * l.1 + e.wr * r.1 + e.wu * a.1 + e.wd * b.1;
                            let (cu, cv) = row[k];
                            let gu = (e.rhs_u - e.a12 * cv + nu) * e.inv_u;
                            let new_u = cu + p.omega * (gu - cu);
                            let gv = (e.rhs_v - e.a12 * new_u + nv) * e.inv_v;
                            row[k] = (new_u, cv + p.omega * (gv - cv));
                        }
                    });
            }
        }
        // Back to full layout for the next linearisation.
        du.par_chunks_mut(w)
            .zip(dv.par_chunks_mut(w))
            .enumerate()
            .for_each(|(y, (ru, rv))| {
                for x in 0..w {
                    let (a, b) = inc.colour[(x + y) % 2][y * half + x / 2];
                    ru[x] = a;
                    rv[x] = b;
                }
            });
    }
    flow.u.par_iter_mut().zip(&du).for_each(|(a, b)| *a += b);
    flow.v.par_iter_mut().zip(&dv).for_each(|(a, b)| *a += b);
}
