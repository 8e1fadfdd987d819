//! Motion between two GS frames and flow-based synthesis of the frames in between.
use std::ops::Range;

use rayon::prelude::*;

use crate::image::FloatImage;
use crate::sim::flow::{occlusion_mask, FlowField, FlowFrame, FlowParams};

/// Fixed-point iterations that turn the first guess of the intermediate flows into the flows
/// of a linear motion (see [`PairMotion::synthesize_rows`]).
const FIXED_POINT_ITERATIONS: usize = 4;

/// Largest residual of the trajectory equation for a fixed point to count as converged, px.
const CONVERGED_PX: f32 = 0.5;

/// Everything about one consecutive frame pair that interpolation needs: flows both ways and
/// which pixels of each frame are occluded in (or leave) the other.
#[derive(Clone, Debug)]
pub struct PairMotion {
    /// F_0→1.
    pub forward: FlowField,
    /// F_1→0.
    pub backward: FlowField,
    /// 1 where a pixel of frame 0 has no visible match in frame 1.
    pub occluded0: Vec<f32>,
    /// 1 where a pixel of frame 1 has no visible match in frame 0.
    pub occluded1: Vec<f32>,
    /// max over pixels of max(|F_0→1|, |F_1→0|), px: the vid2e displacement of the pair.
    pub max_displacement: f32,
}

impl PairMotion {
    /// Estimates both flows (in parallel) and the occlusion masks.
    pub fn estimate(
        f0: &FlowFrame,
        f1: &FlowFrame,
        params: &FlowParams,
    ) -> Result<Self, crate::sim::flow::FlowError> {
        let (fw, bw) = rayon::join(
            || crate::sim::flow::estimate_flow_frames(f0, f1, params),
            || crate::sim::flow::estimate_flow_frames(f1, f0, params),
        );
        Ok(Self::from_flows(fw?, bw?))
    }

    /// From flows computed elsewhere (the same size).
    pub fn from_flows(forward: FlowField, backward: FlowField) -> Self {
        let occluded0 = occlusion_mask(&forward, &backward);
        let occluded1 = occlusion_mask(&backward, &forward);
        let max_displacement = forward.max_magnitude().max(backward.max_magnitude());
        Self {
            forward,
            backward,
            occluded0,
            occluded1,
            max_displacement,
        }
    }

    /// The frame at fraction `t` ∈ [0, 1] of the pair (frame 0 at 0, frame 1 at 1).
    pub fn synthesize(&self, i0: &FloatImage, i1: &FloatImage, t: f32) -> FloatImage {
        let (w, h, c) = i0.dims();
        let data = self.synthesize_rows(i0, i1, t, 0..h);
        FloatImage::from_vec(w, h, c, data).expect("rows × width × channels samples")
    }

    /// Rows `rows` of the frame at fraction `t` (row-major, interleaved channels).
    ///
    /// Per pixel x:
    /// 1. first guess of the flows from time t to the two frames, as in vid2e/Super SloMo
    ///    (`F_t→0 = −t(1−t)F_0→1 + t²F_1→0`, `F_t→1 = (1−t)²F_0→1 − t(1−t)F_1→0`);
    /// 2. fixed-point steps `F_t→0 ← −t·F_0→1(x + F_t→0)`, `F_t→1 ← −(1−t)·F_1→0(x + F_t→1)`:
    ///    the points p0 of frame 0 and p1 of frame 1 whose linear trajectories pass through x
    ///    at t. This stands in for Super SloMo's refinement network; the first guess reads
    ///    both flows at x, which is only right where the flow is locally constant, and is
    ///    badly wrong next to a moving object. A trajectory that does not converge (residual
    ///    over half a pixel: no point of that frame passes through x) or leaves its frame is
    ///    not used;
    /// 3. visibility from forward–backward consistency at p0 and p1: a trajectory seen in
    ///    both frames (`occluded0(p0)` or `occluded1(p1)` clear) is the content at x — it is in
    ///    front — and is sampled in both frames, completing the other end along its own flow;
    ///    content seen in one frame only (being covered or uncovered) comes from that frame
    ///    alone. Where neither frame sees a trajectory through x both converged samples (or,
    ///    failing that, the first guesses) are blended;
    /// 4. the vid2e blend `((1−t)V₀·I0(x+F_t→0) + t·V₁·I1(x+F_t→1)) / ((1−t)V₀ + t·V₁)` with
    ///    those visibilities (0 or 1) and sample points.
    pub fn synthesize_rows(
        &self,
        i0: &FloatImage,
        i1: &FloatImage,
        t: f32,
        rows: Range<usize>,
    ) -> Vec<f32> {
        let (w, h, c) = i0.dims();
        assert_eq!(i1.dims(), (w, h, c), "frame sizes differ");
        assert!(rows.end <= h);
        let mut out = vec![0f32; rows.len() * w * c];
        if t <= 0.0 {
            out.copy_from_slice(&i0.data()[rows.start * w * c..rows.end * w * c]);
            return out;
        }
        if t >= 1.0 {
            out.copy_from_slice(&i1.data()[rows.start * w * c..rows.end * w * c]);
            return out;
        }
        let (f01, f10) = (&self.forward, &self.backward);
        let inside =
            |x: f32, y: f32| x >= -0.5 && y >= -0.5 && x <= w as f32 - 0.5 && y <= h as f32 - 0.5;
        let sample_mask = |m: &[f32], x: f32, y: f32| {
            let (i00, i10, i01, i11, fx, fy) = crate::sim::flow::field_taps(w, h, x, y);
            let top = m[i00] + (m[i10] - m[i00]) * fx;
            let bottom = m[i01] + (m[i11] - m[i01]) * fx;
            top + (bottom - top) * fy
        };
        out.par_chunks_mut(w * c)
            .zip(rows.clone())
            .for_each(|(row, y)| {
                let yf = y as f32;
                let s = 1.0 - t;
                for x in 0..w {
                    let xf = x as f32;
                    let (u01, v01) = f01.at(x, y);
                    let (u10, v10) = f10.at(x, y);
                    let guess0 = (-t * s * u01 + t * t * u10, -t * s * v01 + t * t * v10);
                    let guess1 = (s * s * u01 - t * s * u10, s * s * v01 - t * s * v10);
                    let (mut a, mut b) = (guess0, guess1);
                    for _ in 0..FIXED_POINT_ITERATIONS {
                        let (fu, fv) = f01.sample(xf + a.0, yf + a.1);
                        a = (-t * fu, -t * fv);
                        let (gu, gv) = f10.sample(xf + b.0, yf + b.1);
                        b = (-s * gu, -s * gv);
                    }
                    let (p0x, p0y) = (xf + a.0, yf + a.1);
                    let (p1x, p1y) = (xf + b.0, yf + b.1);
                    // Residual of the trajectory equations x = p0 + t·F_0→1(p0) and
                    // x = p1 + (1−t)·F_1→0(p1) at the result.
                    let (fu, fv) = f01.sample(p0x, p0y);
                    let (gu, gv) = f10.sample(p1x, p1y);
                    let r0 = (a.0 + t * fu).hypot(a.1 + t * fv);
                    let r1 = (b.0 + s * gu).hypot(b.1 + s * gv);
                    let conv0 = r0 < CONVERGED_PX && inside(p0x, p0y);
                    let conv1 = r1 < CONVERGED_PX && inside(p1x, p1y);
                    let seen0 = conv0 && sample_mask(&self.occluded0, p0x, p0y) < 0.5;
                    let seen1 = conv1 && sample_mask(&self.occluded1, p1x, p1y) < 0.5;
                    // (sample in frame 0, sample in frame 1, V0, V1)
                    let (q0, q1, v0, v1) = match (seen0, seen1) {
                        (true, true) => ((p0x, p0y), (p1x, p1y), 1.0, 1.0),
                        (true, false) => {
                            let q = (p0x + fu, p0y + fv);
                            ((p0x, p0y), q, 1.0, if inside(q.0, q.1) { 1.0 } else { 0.0 })
                        }
                        (false, true) => {
                            let q = (p1x + gu, p1y + gv);
                            (q, (p1x, p1y), if inside(q.0, q.1) { 1.0 } else { 0.0 }, 1.0)
                        }
                        (false, false) => match (conv0, conv1) {
                            (true, false) => ((p0x, p0y), (p1x, p1y), 1.0, 0.0),
                            (false, true) => ((p0x, p0y), (p1x, p1y), 0.0, 1.0),
                            (true, true) => ((p0x, p0y), (p1x, p1y), 1.0, 1.0),
                            (false, false) => (
                                (xf + guess0.0, yf + guess0.1),
                                (xf + guess1.0, yf + guess1.1),
                                1.0,
                                1.0,
                            ),
                        },
                    };
                    let (k0, k1) = ((1.0 - t) * v0, t * v1);
                    let inv = 1.0 / (k0 + k1);
                    let (k0, k1) = (k0 * inv, k1 * inv);
                    for ch in 0..c {
                        row[x * c + ch] = k0 * i0.sample_bilinear(q0.0, q0.1, ch)
                            + k1 * i1.sample_bilinear(q1.0, q1.1, ch);
                    }
                }
            });
        out
    }
}
