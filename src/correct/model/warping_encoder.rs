//! The warping encoder: optical flow from the FnF voxel grid alone (the GS → RS displacement of
//! every pixel at its own row's time, with no constant-velocity scaling: FnF already put each
//! row's events between t_ref and that row's time), at three levels (¼, ⅛, 1/16 of the input), and the RS
//! image's features at the same levels, ready to be warped by it.
//!
//! The flow net is a small U-Net (TimeLens' flow net in spirit, sized for a CPU): an encoder
//! over the voxel grid, then coarse to fine a flow head per level whose output refines the
//! upsampled coarser flow (×2 in magnitude, as the pixels halve). Heads start at zero, so the
//! untrained encoder moves nothing.
use candle_core::{Module, Result, Tensor};
use candle_nn::VarBuilder;

use super::conv::Conv3;

use super::layers::{conv3_macs, conv3_zero, up2, ConvAct};

/// Channels of the flow encoder per level (finest first) and of the RS feature encoder.
pub const FLOW_WIDTHS: [usize; 3] = [16, 32, 48];
pub const FEATURE_WIDTHS: [usize; 3] = [16, 24, 32];

#[derive(Debug, Clone)]
pub struct WarpingEncoder {
    enc: [(ConvAct, ConvAct); 3],
    dec2: ConvAct,
    dec1: ConvAct,
    heads: [Conv3; 3],
    features: [ConvAct; 3],
}

/// Flows (x, y displacement in pixels of each level), finest first, and the RS features there.
pub struct WarpingOutput {
    pub flows: [Tensor; 3],
    pub features: [Tensor; 3],
}

impl WarpingEncoder {
    /// `event_channels` and `rs_channels`: channels of the pixel-unshuffled event tensor and
    /// RS image at the finest level.
    pub fn new(event_channels: usize, rs_channels: usize, vb: VarBuilder) -> Result<Self> {
        let [a, b, c] = FLOW_WIDTHS;
        let [fa, fb, fc] = FEATURE_WIDTHS;
        let v = vb.pp("flow");
        let enc = [
            (
                ConvAct::new(event_channels, a, 1, v.pp("enc1a"))?,
                ConvAct::new(a, a, 1, v.pp("enc1b"))?,
            ),
            (
                ConvAct::new(a, b, 2, v.pp("enc2a"))?,
                ConvAct::new(b, b, 1, v.pp("enc2b"))?,
            ),
            (
                ConvAct::new(b, c, 2, v.pp("enc3a"))?,
                ConvAct::new(c, c, 1, v.pp("enc3b"))?,
            ),
        ];
        let f = vb.pp("features");
        Ok(Self {
            enc,
            dec2: ConvAct::new(c + b, b, 1, v.pp("dec2"))?,
            dec1: ConvAct::new(b + a, a, 1, v.pp("dec1"))?,
            heads: [
                conv3_zero(a, 2, v.pp("head1"))?,
                conv3_zero(b, 2, v.pp("head2"))?,
                conv3_zero(c, 2, v.pp("head3"))?,
            ],
            features: [
                ConvAct::new(rs_channels, fa, 1, f.pp("level1"))?,
                ConvAct::new(fa, fb, 2, f.pp("level2"))?,
                ConvAct::new(fb, fc, 2, f.pp("level3"))?,
            ],
        })
    }

    /// `events` and `rs`, both pixel-unshuffled to the finest level.
    pub fn forward(&self, events: &Tensor, rs: &Tensor) -> Result<WarpingOutput> {
        let e1 = self.enc[0].1.forward(&self.enc[0].0.forward(events)?)?;
        let e2 = self.enc[1].1.forward(&self.enc[1].0.forward(&e1)?)?;
        let e3 = self.enc[2].1.forward(&self.enc[2].0.forward(&e2)?)?;
        let flow3 = self.heads[2].forward(&e3)?;
        let d2 = self.dec2.forward(&Tensor::cat(&[&up2(&e3)?, &e2], 1)?)?;
        let flow2 = (self.heads[1].forward(&d2)? + (up2(&flow3)? * 2.0)?)?;
        let d1 = self.dec1.forward(&Tensor::cat(&[&up2(&d2)?, &e1], 1)?)?;
        let flow1 = (self.heads[0].forward(&d1)? + (up2(&flow2)? * 2.0)?)?;
        let g1 = self.features[0].forward(rs)?;
        let g2 = self.features[1].forward(&g1)?;
        let g3 = self.features[2].forward(&g2)?;
        Ok(WarpingOutput {
            flows: [flow1, flow2, flow3],
            features: [g1, g2, g3],
        })
    }

    /// Multiply-adds per pixel of each level (finest first).
    pub fn macs_per_pixel(event_channels: usize, rs_channels: usize) -> [u64; 3] {
        let [a, b, c] = FLOW_WIDTHS;
        let [fa, fb, fc] = FEATURE_WIDTHS;
        [
            conv3_macs(event_channels, a)
                + conv3_macs(a, a)
                + conv3_macs(b + a, a)
                + conv3_macs(a, 2)
                + conv3_macs(rs_channels, fa),
            conv3_macs(a, b)
                + conv3_macs(b, b)
                + conv3_macs(c + b, b)
                + conv3_macs(b, 2)
                + conv3_macs(fa, fb),
            conv3_macs(b, c) + conv3_macs(c, c) + conv3_macs(c, 2) + conv3_macs(fb, fc),
        ]
    }
}
