//! The fusion decoder, coarse to fine: at each level it concatenates the synthesis features,
//! the warped RS features, the warped RS image, its validity and the RS image itself, fuses
//! them by a convolution, re-weights the channels by a squeeze-and-excitation block (which
//! source to trust) and aligns them spatially by a modulated deformable convolution (where to
//! look). The finest level predicts, at full resolution through a pixel shuffle, a residual and
//! a blend between the RS image and the fully warped RS image: static parts come through the
//! RS image shortcut unchanged.
use candle_core::{Module, Result, Tensor};
use candle_nn::VarBuilder;

use super::conv::Conv3;

use super::dcn::ModulatedDeformConv;
use super::layers::{conv3_macs, conv3_zero, up2, ConvAct, SLOPE};
use super::se::SqueezeExcite;
use super::{synthesis_encoder, warping_encoder};

pub const WIDTHS: [usize; 3] = [24, 48, 64];
const SE_REDUCTION: usize = 4;

#[derive(Debug, Clone)]
struct Level {
    fuse: ConvAct,
    se: SqueezeExcite,
    dcn: ModulatedDeformConv,
}

impl Level {
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let f = self.se.forward(&self.fuse.forward(x)?)?;
        candle_nn::ops::leaky_relu(&self.dcn.forward(&f, &f)?, SLOPE)
    }
}

#[derive(Debug, Clone)]
pub struct FusionDecoder {
    levels: [Level; 3],
    /// 4·U² channels at the finest level: 3·U² → the full-resolution residual (3), U² → the
    /// blend logit (1), through a pixel shuffle by U.
    head: Conv3,
    unshuffle: usize,
}

/// What each level receives besides the coarser level's output.
pub struct LevelInputs<'a> {
    pub synthesis: &'a Tensor,
    pub warped_features: &'a Tensor,
    pub warped_rs: &'a Tensor,
    pub valid: &'a Tensor,
    pub rs: &'a Tensor,
}

/// Image channels each level adds: warped RS (3), validity (1), RS (3).
const IMAGE_CHANNELS: usize = 7;

fn in_channels(level: usize) -> usize {
    let coarser = if level == 2 { 0 } else { WIDTHS[level + 1] };
    coarser
        + synthesis_encoder::WIDTHS[level]
        + warping_encoder::FEATURE_WIDTHS[level]
        + IMAGE_CHANNELS
}

impl FusionDecoder {
    pub fn new(unshuffle: usize, vb: VarBuilder) -> Result<Self> {
        let level = |i: usize| -> Result<Level> {
            let v = vb.pp(format!("level{}", i + 1));
            let w = WIDTHS[i];
            Ok(Level {
                fuse: ConvAct::new(in_channels(i), w, 1, v.pp("fuse"))?,
                se: SqueezeExcite::new(w, SE_REDUCTION, v.pp("se"))?,
                dcn: ModulatedDeformConv::new(w, w, w, v.pp("dcn"))?,
            })
        };
        Ok(Self {
            levels: [level(0)?, level(1)?, level(2)?],
            // Zero at the start: the untrained network returns the RS image exactly.
            head: conv3_zero(WIDTHS[0], 4 * unshuffle * unshuffle, vb.pp("head"))?,
            unshuffle,
        })
    }

    /// Levels finest first; returns (residual, blend logit) at full resolution.
    pub fn forward(&self, inputs: [LevelInputs<'_>; 3]) -> Result<(Tensor, Tensor)> {
        let mut x: Option<Tensor> = None;
        for level in (0..3).rev() {
            let i = &inputs[level];
            let mut parts: Vec<Tensor> = Vec::with_capacity(6);
            if let Some(coarse) = &x {
                parts.push(up2(coarse)?);
            }
            parts.extend([
                i.synthesis.clone(),
                i.warped_features.clone(),
                i.warped_rs.clone(),
                i.valid.clone(),
                i.rs.clone(),
            ]);
            x = Some(self.levels[level].forward(&Tensor::cat(&parts, 1)?)?);
        }
        let h = self.head.forward(&x.expect("three levels"))?;
        let u = self.unshuffle;
        let residual = candle_nn::ops::pixel_shuffle(&h.narrow(1, 0, 3 * u * u)?, u)?;
        let blend = candle_nn::ops::pixel_shuffle(&h.narrow(1, 3 * u * u, u * u)?, u)?;
        Ok((residual, blend))
    }

    pub fn macs_per_pixel(unshuffle: usize) -> [u64; 3] {
        let mut out = [0u64; 3];
        for (i, o) in out.iter_mut().enumerate() {
            let w = WIDTHS[i];
            let k = 9u64;
            let dcn = (w * w) as u64 * k + 3 * k * (w as u64) * k + 4 * w as u64 * k;
            *o = conv3_macs(in_channels(i), w) + dcn;
        }
        out[0] += conv3_macs(WIDTHS[0], 4 * unshuffle * unshuffle);
        out
    }
}
