//! Dense optical flow between two frames, for the RS simulator (interpolating GS sequences)
//! and for correction.
//!
//! # Method: DIS (Kroeger et al., ECCV 2016), coarse to fine, full resolution
//!
//! At every pyramid level, from the coarsest up:
//! 1. **inverse search** ([`inverse_search`]): a translation per 8×8 patch on a grid with
//!    50 % overlap, by inverse-compositional Lucas–Kanade on mean-normalised patches, started
//!    from the coarser level's field (or the left neighbour's result, whichever fits better);
//! 2. **densification**: every pixel averages its covering patches, weighted by how well each
//!    explains that pixel;
//! 3. **variational refinement** ([`refine`]): a robust (smooth-L1) brightness + gradient
//!    constancy and smoothness energy, a few fixed-point/SOR iterations.
//!
//! Why this design: large displacements (≥ 20 px per frame at 160 fps is the case the
//! simulator must get right) are handled by the pyramid — 6 levels at 970×625, so 30 px is
//! under 1 px at the coarsest level — while the per-patch search is cheap (a 2×2 solve per
//! iteration with a precomputed Hessian) and robust to texture repetition, unlike per-pixel
//! Lucas–Kanade. Pure variational methods (Horn–Schunck, TV-L1) are as accurate after enough
//! warps but need 10–50× the iterations at full resolution; here the variational step only
//! polishes an already good field. Everything is data-parallel per row or patch row (rayon).
//!
//! Flow is estimated on sRGB-encoded luminance ([`Plane::from_image`]); the caller's images
//! stay linear.
//!
//! Conventions: [`FlowField`] F_a→b maps pixel x of frame a to x + F(x) in frame b;
//! [`warp_backward`]`(b, F_a→b)` ≈ a; [`occlusion_mask`] flags pixels of a without a visible
//! match in b.
mod consistency;
pub mod exact_pair;
mod field;
mod inverse_search;
mod plane;
mod refine;
mod warp;

pub use consistency::occlusion_mask;
pub(crate) use field::bilinear_taps as field_taps;
pub use field::FlowField;
pub use plane::Plane;
pub use refine::RefineParams;
pub use warp::warp_backward;

use inverse_search::SearchParams;

use crate::image::FloatImage;

/// Two frames that cannot be compared.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FlowError {
    #[error("frames differ in size: {0}x{1} and {2}x{3}")]
    SizeMismatch(usize, usize, usize, usize),
    #[error("invalid flow parameters: {0}")]
    Params(String),
}

/// Settings of the estimator. [`FlowParams::default`] is the accurate setting the simulator
/// uses; [`FlowParams::fast`] skips the full-resolution level (about 3× faster, ~0.1–0.2 px
/// less precise).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FlowParams {
    /// Patch side, pixels (4..=16).
    pub patch_size: usize,
    /// Patch spacing, pixels (1..=patch_size); half the patch gives 50 % overlap.
    pub patch_stride: usize,
    /// Gauss–Newton iterations per patch (stops early when the step is under 0.01 px).
    pub iterations: usize,
    /// At the coarsest level each patch also scans the integer displacements within this
    /// radius (coarsest-level pixels; ×2^levels at full resolution) for its start.
    pub coarse_scan_radius: usize,
    /// Most pyramid levels; fewer are used when the coarsest would be smaller than
    /// 2 patches (or 16 px) on its short side.
    pub max_levels: usize,
    /// Finest level estimated (0 = full resolution); finer levels are bilinearly upsampled.
    pub finest_level: usize,
    /// Variational refinement at each level (`outer = 0` turns it off).
    pub refine: RefineParams,
}

impl Default for FlowParams {
    fn default() -> Self {
        Self {
            patch_size: 8,
            patch_stride: 4,
            iterations: 12,
            coarse_scan_radius: 4,
            max_levels: 8,
            finest_level: 0,
            refine: RefineParams::default(),
        }
    }
}

impl FlowParams {
    /// The default with the last (full-resolution) level upsampled instead of estimated.
    pub fn fast() -> Self {
        Self {
            finest_level: 1,
            ..Self::default()
        }
    }

    fn check(&self) -> Result<(), FlowError> {
        if !(4..=16).contains(&self.patch_size) {
            return Err(FlowError::Params(format!(
                "patch_size {} (4..=16)",
                self.patch_size
            )));
        }
        if self.patch_stride == 0 || self.patch_stride > self.patch_size {
            return Err(FlowError::Params(format!(
                "patch_stride {} (1..=patch_size {})",
                self.patch_stride, self.patch_size
            )));
        }
        if self.max_levels == 0 {
            return Err(FlowError::Params("max_levels 0 (at least 1)".into()));
        }
        if !(0.0..2.0).contains(&self.refine.omega) || self.refine.omega == 0.0 {
            return Err(FlowError::Params(format!(
                "refine.omega {} (0 < ω < 2)",
                self.refine.omega
            )));
        }
        Ok(())
    }

    /// Pyramid levels for an image of this size.
    fn levels_for(&self, width: usize, height: usize) -> usize {
        let min_side = (2 * self.patch_size).max(16);
        let short = width.min(height);
        let mut levels = 1;
        while levels < self.max_levels && (short >> levels) >= min_side {
            levels += 1;
        }
        levels
    }
}

/// A frame prepared for flow estimation: its pyramid and gradients. Build it once per frame
/// when the frame takes part in several pairs (each inner frame of a sequence does, twice).
#[derive(Clone, Debug)]
pub struct FlowFrame {
    levels: Vec<Plane>,
    grads: Vec<(Plane, Plane)>,
}

impl FlowFrame {
    pub fn new(img: &FloatImage, params: &FlowParams) -> Self {
        Self::from_plane(Plane::from_image(img), params)
    }

    /// From an already encoded plane (see [`Plane::from_image`] for the expected scale).
    pub fn from_plane(plane: Plane, params: &FlowParams) -> Self {
        let n = params.levels_for(plane.width, plane.height);
        let levels = plane::pyramid(plane, n);
        let grads = levels.iter().map(Plane::gradients).collect();
        Self { levels, grads }
    }

    pub fn width(&self) -> usize {
        self.levels[0].width
    }
    pub fn height(&self) -> usize {
        self.levels[0].height
    }
}

/// F_a→b between two images (any channel count; flow runs on luminance).
pub fn estimate_flow(
    a: &FloatImage,
    b: &FloatImage,
    params: &FlowParams,
) -> Result<FlowField, FlowError> {
    params.check()?;
    let fa = FlowFrame::new(a, params);
    let fb = FlowFrame::new(b, params);
    estimate_flow_frames(&fa, &fb, params)
}

/// Both directions, F_a→b and F_b→a, sharing the pyramids.
pub fn estimate_bidirectional(
    a: &FloatImage,
    b: &FloatImage,
    params: &FlowParams,
) -> Result<(FlowField, FlowField), FlowError> {
    params.check()?;
    let (fa, fb) = rayon::join(|| FlowFrame::new(a, params), || FlowFrame::new(b, params));
    let (ab, ba) = rayon::join(
        || estimate_flow_frames(&fa, &fb, params),
        || estimate_flow_frames(&fb, &fa, params),
    );
    Ok((ab?, ba?))
}

/// F_a→b between two prepared frames (built with the same `params`).
pub fn estimate_flow_frames(
    a: &FlowFrame,
    b: &FlowFrame,
    params: &FlowParams,
) -> Result<FlowField, FlowError> {
    params.check()?;
    if (a.width(), a.height()) != (b.width(), b.height()) {
        return Err(FlowError::SizeMismatch(
            a.width(),
            a.height(),
            b.width(),
            b.height(),
        ));
    }
    let levels = a.levels.len().min(b.levels.len());
    let finest = params.finest_level.min(levels - 1);
    let coarsest = levels - 1;
    let mut flow = FlowField::zeros(a.levels[coarsest].width, a.levels[coarsest].height);
    for l in (finest..=coarsest).rev() {
        let (i0, i1) = (&a.levels[l], &b.levels[l]);
        if l != coarsest {
            flow = upsample_flow(&flow, i0.width, i0.height);
        }
        let (gx, gy) = &a.grads[l];
        let patches = inverse_search::search(
            i0,
            gx,
            gy,
            i1,
            &flow,
            SearchParams {
                patch: params.patch_size,
                stride: params.patch_stride,
                iterations: params.iterations,
                scan_radius: if l == coarsest {
                    params.coarse_scan_radius
                } else {
                    0
                },
            },
        );
        flow = inverse_search::densify(i0, i1, &patches);
        refine::refine(i0, i1, &mut flow, &params.refine);
    }
    for l in (0..finest).rev() {
        flow = upsample_flow(&flow, a.levels[l].width, a.levels[l].height);
    }
    Ok(flow)
}

/// A coarse field at twice the resolution (`width × height`, each ⌈half⌉ of the coarse size
/// rounded up as [`Plane::half`] does): bilinear in position, vectors doubled.
pub fn upsample_flow(coarse: &FlowField, width: usize, height: usize) -> FlowField {
    use rayon::prelude::*;
    let mut out = FlowField::zeros(width, height);
    out.u
        .par_chunks_mut(width)
        .zip(out.v.par_chunks_mut(width))
        .enumerate()
        .for_each(|(y, (ru, rv))| {
            let cy = (y as f32 - 0.5) * 0.5;
            for x in 0..width {
                let (u, v) = coarse.sample((x as f32 - 0.5) * 0.5, cy);
                ru[x] = 2.0 * u;
                rv[x] = 2.0 * v;
            }
        });
    out
}

#[cfg(test)]
mod tests;
