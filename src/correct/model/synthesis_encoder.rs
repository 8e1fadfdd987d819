//! The synthesis encoder: the RS image and the voxel grid together, through strided
//! convolutions to the three levels. It learns brightness integration (the events say how much each
//! pixel changed between GS and RS), which works where warping cannot: occlusions, appearing
//! content, illumination change.
use candle_core::{Module, Result, Tensor};
use candle_nn::VarBuilder;

use super::layers::{conv3_macs, ConvAct};

pub const WIDTHS: [usize; 3] = [24, 48, 64];

#[derive(Debug, Clone)]
pub struct SynthesisEncoder {
    levels: [(ConvAct, ConvAct); 3],
}

impl SynthesisEncoder {
    pub fn new(event_channels: usize, rs_channels: usize, vb: VarBuilder) -> Result<Self> {
        let [a, b, c] = WIDTHS;
        Ok(Self {
            levels: [
                (
                    ConvAct::new(rs_channels + event_channels, a, 1, vb.pp("level1a"))?,
                    ConvAct::new(a, a, 1, vb.pp("level1b"))?,
                ),
                (
                    ConvAct::new(a, b, 2, vb.pp("level2a"))?,
                    ConvAct::new(b, b, 1, vb.pp("level2b"))?,
                ),
                (
                    ConvAct::new(b, c, 2, vb.pp("level3a"))?,
                    ConvAct::new(c, c, 1, vb.pp("level3b"))?,
                ),
            ],
        })
    }

    /// Features at the three levels from the unshuffled RS image and events.
    pub fn forward(&self, rs: &Tensor, events: &Tensor) -> Result<[Tensor; 3]> {
        let x = Tensor::cat(&[rs, events], 1)?;
        let s1 = self.levels[0].1.forward(&self.levels[0].0.forward(&x)?)?;
        let s2 = self.levels[1].1.forward(&self.levels[1].0.forward(&s1)?)?;
        let s3 = self.levels[2].1.forward(&self.levels[2].0.forward(&s2)?)?;
        Ok([s1, s2, s3])
    }

    pub fn macs_per_pixel(event_channels: usize, rs_channels: usize) -> [u64; 3] {
        let [a, b, c] = WIDTHS;
        [
            conv3_macs(rs_channels + event_channels, a) + conv3_macs(a, a),
            conv3_macs(a, b) + conv3_macs(b, b),
            conv3_macs(b, c) + conv3_macs(c, c),
        ]
    }
}
