//! The training loss, on sRGB images (the domain the scores are computed in):
//!
//! - **Charbonnier** `mean(√((ŷ − y)² + ε²))`, ε = 1e-3: L1-like (robust, sharp results: L2
//!   averages plausible answers into blur) but smooth at zero;
//! - **gradient term** ×0.5: Charbonnier of the horizontal and vertical differences — the
//!   structural part: an RS correction's errors are misplaced edges (skew), which a per-pixel
//!   term weighs by area but this one weighs by edge, and it is cheap and differentiable where
//!   SSIM's windows would cost more than the network's coarse levels;
//! - **warping term** ×0.2: the RS image warped by the flow of each level (and the full-
//!   resolution warp) against the ground truth at that level, so the warping encoder learns
//!   flow (the paper's supervision of its flow branch, EvUnroll's 0.3·flow), with a mild
//!   smoothness term ×0.01 on the flows.
use candle_core::{Result, Tensor};

use crate::correct::model::network::NetOutput;

pub const EPS: f64 = 1e-3;
pub const GRADIENT_WEIGHT: f64 = 0.5;
pub const WARP_WEIGHT: f64 = 0.2;
pub const SMOOTH_WEIGHT: f64 = 0.01;

pub fn charbonnier(a: &Tensor, b: &Tensor) -> Result<Tensor> {
    ((a - b)?.sqr()? + EPS * EPS)?.sqrt()?.mean_all()
}

fn dx(t: &Tensor) -> Result<Tensor> {
    let w = t.dim(3)?;
    t.narrow(3, 1, w - 1)? - t.narrow(3, 0, w - 1)?
}

fn dy(t: &Tensor) -> Result<Tensor> {
    let h = t.dim(2)?;
    t.narrow(2, 1, h - 1)? - t.narrow(2, 0, h - 1)?
}

/// The loss terms, for logging.
#[derive(Clone, Copy, Debug, Default)]
pub struct LossParts {
    pub total: f32,
    pub image: f32,
    pub gradient: f32,
    pub warp: f32,
}

/// Total loss of `out` against `gt` (N, 3, H, W), sRGB.
pub fn loss(out: &NetOutput, gt: &Tensor) -> Result<(Tensor, LossParts)> {
    let image = charbonnier(&out.image, gt)?;
    let gradient = ((charbonnier(&dx(&out.image)?, &dx(gt)?)?
        + charbonnier(&dy(&out.image)?, &dy(gt)?)?)?
        * 0.5)?;
    let mut warp = charbonnier(&out.warped_full, gt)?;
    let mut target = gt.avg_pool2d(crate::correct::model::network::UNSHUFFLE)?;
    let mut smooth: Option<Tensor> = None;
    for (l, (warped, flow)) in out.warped.iter().zip(&out.flows).enumerate() {
        if l > 0 {
            target = target.avg_pool2d(2)?;
        }
        warp = (warp + charbonnier(warped, &target)?)?;
        let s = (dx(flow)?.abs()?.mean_all()? + dy(flow)?.abs()?.mean_all()?)?;
        smooth = Some(match smooth {
            None => s,
            Some(prev) => (prev + s)?,
        });
    }
    let warp = (warp * 0.25)?;
    let smooth = smooth.expect("three levels");
    let total = (((&image + (&gradient * GRADIENT_WEIGHT)?)? + (&warp * WARP_WEIGHT)?)?
        + (smooth * SMOOTH_WEIGHT)?)?;
    let parts = LossParts {
        total: total.to_scalar::<f32>()?,
        image: image.to_scalar::<f32>()?,
        gradient: gradient.to_scalar::<f32>()?,
        warp: warp.to_scalar::<f32>()?,
    };
    Ok((total, parts))
}
