//! The plain building blocks: 3×3 convolutions with LeakyReLU(0.1) (TimeLens' and EvUnroll's
//! activation), and ×2 nearest upsampling (differentiable in candle; bilinear is not).
use candle_core::{Module, Result, Tensor};
use candle_nn::VarBuilder;

use super::conv::Conv3;

/// LeakyReLU slope.
pub const SLOPE: f64 = 0.1;

/// A 3×3 convolution, "same" padding, stride 1 or 2.
pub fn conv3(cin: usize, cout: usize, stride: usize, vb: VarBuilder) -> Result<Conv3> {
    Conv3::new(cin, cout, stride, vb)
}

/// A 3×3 convolution that starts at zero output (flow heads: the untrained network does not
/// move anything).
pub fn conv3_zero(cin: usize, cout: usize, vb: VarBuilder) -> Result<Conv3> {
    Conv3::zero(cin, cout, vb)
}

/// conv3 followed by LeakyReLU.
#[derive(Debug, Clone)]
pub struct ConvAct(Conv3);

impl ConvAct {
    pub fn new(cin: usize, cout: usize, stride: usize, vb: VarBuilder) -> Result<Self> {
        Ok(Self(conv3(cin, cout, stride, vb)?))
    }
}

impl Module for ConvAct {
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        candle_nn::ops::leaky_relu(&self.0.forward(x)?, SLOPE)
    }
}

/// ×2 nearest-neighbour upsampling.
pub fn up2(x: &Tensor) -> Result<Tensor> {
    let (_, _, h, w) = x.dims4()?;
    x.upsample_nearest2d(2 * h, 2 * w)
}

/// Multiply-adds of a 3×3 convolution per output pixel.
pub const fn conv3_macs(cin: usize, cout: usize) -> u64 {
    (9 * cin * cout) as u64
}
