//! Squeeze-and-excitation (Hu et al. 2018): global average pool → C→C/r → ReLU → C/r→C →
//! sigmoid → per-channel scale. The fusion decoder uses it to turn down the channels of the
//! source (warped or synthesised) that a region of the scene should not trust.
use candle_core::{Module, Result, Tensor};
use candle_nn::{linear, Linear, VarBuilder};

#[derive(Debug, Clone)]
pub struct SqueezeExcite {
    squeeze: Linear,
    excite: Linear,
}

impl SqueezeExcite {
    /// `reduction` r: the bottleneck has `max(channels / r, 4)` units.
    pub fn new(channels: usize, reduction: usize, vb: VarBuilder) -> Result<Self> {
        let hidden = (channels / reduction).max(4);
        Ok(Self {
            squeeze: linear(channels, hidden, vb.pp("squeeze"))?,
            excite: linear(hidden, channels, vb.pp("excite"))?,
        })
    }
}

impl Module for SqueezeExcite {
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let (n, c, _, _) = x.dims4()?;
        let pooled = x.mean((2, 3))?; // (N, C)
        let s = self.squeeze.forward(&pooled)?.relu()?;
        let s = candle_nn::ops::sigmoid(&self.excite.forward(&s)?)?;
        x.broadcast_mul(&s.reshape((n, c, 1, 1))?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{DType, Device};

    #[test]
    fn scales_each_channel_by_a_factor_in_0_1() {
        let dev = Device::Cpu;
        let vm = candle_nn::VarMap::new();
        let se = SqueezeExcite::new(8, 2, VarBuilder::from_varmap(&vm, DType::F32, &dev)).unwrap();
        let x = Tensor::rand(0.5f32, 1.5, (2, 8, 5, 4), &dev).unwrap();
        let y = se.forward(&x).unwrap();
        let ratio = (y / &x).unwrap();
        // One factor per (image, channel): constant over the pixels, within (0, 1).
        let r: Vec<Vec<f32>> = ratio
            .flatten_from(2)
            .unwrap()
            .to_dtype(DType::F32)
            .unwrap()
            .reshape((16, 20))
            .unwrap()
            .to_vec2()
            .unwrap();
        for row in r {
            for v in &row {
                assert!((v - row[0]).abs() < 1e-5 && *v > 0.0 && *v < 1.0, "{v}");
            }
        }
    }
}
