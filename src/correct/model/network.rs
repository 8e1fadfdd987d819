//! The EvShutter network (Erbach et al., CVPR 2023, Sec. 3.3) at a CPU's size: an hourglass
//! with two encoders — the warping encoder (flow from the events alone, warping the RS image
//! pyramid and the RS features) and the synthesis encoder (RS image + events) — fused coarse to
//! fine by a decoder with SE blocks and modulated deformable convolutions, and a shortcut from
//! the RS image. Works at ½ resolution and below (pixel unshuffle in, pixel shuffle out); any
//! image size (replicate-padded to a multiple of 16 inside, cropped back).
//!
//! Inputs: the RS image **sRGB-encoded** in [0, 1] (the domain the scores and the loss live in,
//! and the one where a residual on the RS image is perceptually even), and the event tensor of
//! [`super::input`] (the FnF voxel grid, or the linearised input of the ablation).
use candle_core::{Result, Tensor};
use candle_nn::VarBuilder;

use super::fusion_decoder::{FusionDecoder, LevelInputs};
use super::input::Encoding;
use super::synthesis_encoder::SynthesisEncoder;
use super::warp::backward_warp;
use super::warping_encoder::WarpingEncoder;

/// The input is pixel-unshuffled by this much: the finest level works at ¼ resolution (a
/// CPU budget: at ½ the same widths cost 4× and missed 2 s per 970×625 frame by far).
pub const UNSHUFFLE: usize = 4;
/// Sides are padded to a multiple of this (the unshuffle, then two more halvings).
pub const MULTIPLE: usize = 4 * UNSHUFFLE;

#[derive(Debug, Clone)]
pub struct EvShutterNet {
    encoding: Encoding,
    warping: WarpingEncoder,
    synthesis: SynthesisEncoder,
    fusion: FusionDecoder,
}

/// The corrected image and what the warping branch did (for the warping loss and for looking).
pub struct NetOutput {
    /// (N, 3, H, W), sRGB, not clamped.
    pub image: Tensor,
    /// Flows at ¼, ⅛, 1/16 (x, y displacement in each level's pixels).
    pub flows: [Tensor; 3],
    /// The RS image pyramid warped by those flows (outside filled with the RS image).
    pub warped: [Tensor; 3],
    /// The full-resolution RS image warped by the upsampled finest flow.
    pub warped_full: Tensor,
}

impl EvShutterNet {
    pub fn new(encoding: Encoding, vb: VarBuilder) -> Result<Self> {
        let u2 = UNSHUFFLE * UNSHUFFLE;
        let (ev, rsc) = (u2 * encoding.channels(), 3 * u2);
        Ok(Self {
            encoding,
            warping: WarpingEncoder::new(ev, rsc, vb.pp("warping_encoder"))?,
            synthesis: SynthesisEncoder::new(ev, rsc, vb.pp("synthesis_encoder"))?,
            fusion: FusionDecoder::new(UNSHUFFLE, vb.pp("fusion_decoder"))?,
        })
    }

    pub fn encoding(&self) -> Encoding {
        self.encoding
    }

    /// `rs` (N, 3, H, W) sRGB, `events` (N, E, H, W) with E = `encoding.channels()`.
    pub fn forward(&self, rs: &Tensor, events: &Tensor) -> Result<NetOutput> {
        let (n, c, h, w) = rs.dims4()?;
        let e = self.encoding.channels();
        if c != 3 || events.dims4()? != (n, e, h, w) {
            candle_core::bail!(
                "network input: RS image {:?} and events {:?} (expected 3 and {e} channels of the same size)",
                rs.dims(),
                events.dims()
            );
        }
        let (ph, pw) = (
            h.div_ceil(MULTIPLE) * MULTIPLE,
            w.div_ceil(MULTIPLE) * MULTIPLE,
        );
        let pad = |t: &Tensor| -> Result<Tensor> {
            let t = if ph > h {
                t.pad_with_same(2, 0, ph - h)?
            } else {
                t.clone()
            };
            if pw > w {
                t.pad_with_same(3, 0, pw - w)
            } else {
                Ok(t)
            }
        };
        let image = pad(rs)?;
        let events = pad(events)?;
        let i1 = image.avg_pool2d(UNSHUFFLE)?;
        let i2 = i1.avg_pool2d(2)?;
        let i3 = i2.avg_pool2d(2)?;
        let rs12 = candle_nn::ops::pixel_unshuffle(&image, UNSHUFFLE)?;
        let ev = candle_nn::ops::pixel_unshuffle(&events, UNSHUFFLE)?;
        let warping = self.warping.forward(&ev, &rs12)?;
        let synthesis = self.synthesis.forward(&rs12, &ev)?;
        let pyramid = [&i1, &i2, &i3];
        let mut warped = Vec::with_capacity(3);
        let mut valid = Vec::with_capacity(3);
        let mut warped_features = Vec::with_capacity(3);
        for (l, level) in pyramid.iter().enumerate() {
            let (wi, v) = fill_warp(level, &warping.flows[l])?;
            warped.push(wi);
            valid.push(v);
            warped_features.push(backward_warp(&warping.features[l], &warping.flows[l])?.0);
        }
        let inputs = |l: usize| LevelInputs {
            synthesis: &synthesis[l],
            warped_features: &warped_features[l],
            warped_rs: &warped[l],
            valid: &valid[l],
            rs: pyramid[l],
        };
        let (residual, blend) = self.fusion.forward([inputs(0), inputs(1), inputs(2)])?;
        let (fh, fw) = (ph, pw);
        let flow0 = (warping.flows[0].upsample_nearest2d(fh, fw)? * UNSHUFFLE as f64)?;
        let (warped_full, _) = fill_warp(&image, &flow0)?;
        let blend = candle_nn::ops::sigmoid(&blend)?;
        let out = ((&image + (warped_full.sub(&image)?.broadcast_mul(&blend))?)? + residual)?;
        let crop = |t: Tensor| -> Result<Tensor> {
            if ph > h || pw > w {
                t.narrow(2, 0, h)?.narrow(3, 0, w)
            } else {
                Ok(t)
            }
        };
        let [w1, w2, w3]: [Tensor; 3] = warped.try_into().expect("three levels");
        Ok(NetOutput {
            image: crop(out)?,
            flows: warping.flows,
            warped: [w1, w2, w3],
            warped_full: crop(warped_full)?,
        })
    }

    /// Multiply-adds of one forward pass at `width × height` (convolutions, deformable
    /// sampling and the offset branches; element-wise work not counted).
    pub fn macs(encoding: Encoding, width: usize, height: usize) -> u64 {
        let u2 = UNSHUFFLE * UNSHUFFLE;
        let (ev, rsc) = (u2 * encoding.channels(), 3 * u2);
        let w = WarpingEncoder::macs_per_pixel(ev, rsc);
        let s = SynthesisEncoder::macs_per_pixel(ev, rsc);
        let f = FusionDecoder::macs_per_pixel(UNSHUFFLE);
        let (pw, ph) = (
            width.div_ceil(MULTIPLE) * MULTIPLE,
            height.div_ceil(MULTIPLE) * MULTIPLE,
        );
        (0..3)
            .map(|l| {
                let div = UNSHUFFLE << l;
                let px = ((pw / div) * (ph / div)) as u64;
                (w[l] + s[l] + f[l]) * px
            })
            .sum()
    }
}

/// Backward warp with the part that left the image filled from the unwarped tensor.
fn fill_warp(x: &Tensor, flow: &Tensor) -> Result<(Tensor, Tensor)> {
    let (wx, valid) = backward_warp(x, flow)?;
    let fill = x.broadcast_mul(&valid.affine(-1.0, 1.0)?)?;
    Ok(((wx + fill)?, valid))
}
