//! Modulated deformable convolution (DCNv2, Zhu et al. 2019):
//! `y(p) = Σ_k w_k · x(p + p_k + Δp_k) · m_k + b`, with per-pixel offsets Δp and masks m
//! predicted from a guide tensor by a plain convolution that starts at zero (as EDDMA
//! initialises it), so a new layer is exactly a 3×3 convolution and learns where to look.
//!
//! candle has no deformable convolution: the custom op [`super::sample::DeformSample`] samples
//! the im2col columns (forward and backward for input, offsets and masks written out), and one
//! matrix product applies the weights (candle differentiates that), so gradients reach the
//! input, the offsets, the masks and the weights. Stride 1, dilation 1, "same" padding (zero
//! outside the image).
use candle_core::{Module, Result, Tensor};
use candle_nn::{Init, VarBuilder};

use super::conv::Conv3;

use super::sample::deform_sample;

/// The functional form: `x` (N, C, H, W), `offset` (N, 2K, H, W) with channel 2k the x and
/// 2k+1 the y offset of tap k, `mask` (N, K, H, W), `weight`
/// (O, C, k, k), `bias` (O). Taps are in row-major order over the k×k kernel.
pub fn deform_conv2d(
    x: &Tensor,
    offset: &Tensor,
    mask: &Tensor,
    weight: &Tensor,
    bias: Option<&Tensor>,
) -> Result<Tensor> {
    let (n, c, h, w) = x.dims4()?;
    let (o, wc, kh, kw) = weight.dims4()?;
    if wc != c || kh != kw || kh.is_multiple_of(2) {
        candle_core::bail!(
            "deform_conv2d: weight {:?} for {c} input channels (odd square kernels only)",
            weight.dims()
        );
    }
    let k = kh * kw;
    if offset.dims4()? != (n, 2 * k, h, w) || mask.dims4()? != (n, k, h, w) {
        candle_core::bail!(
            "deform_conv2d: offset {:?} / mask {:?} for input {:?} and {k} taps",
            offset.dims(),
            mask.dims(),
            x.dims()
        );
    }
    // (N, 2K, H, W) → (N, K, 2, H, W) → (N, H, W, K, 2); the input channels last.
    let off = offset.reshape((n, k, 2, h, w))?.permute((0, 3, 4, 1, 2))?;
    let m = mask.permute((0, 2, 3, 1))?;
    let xs = x.permute((0, 2, 3, 1))?;
    let cols = deform_sample(&xs, &off, &m, kh)?; // (N, HW, K·C)
                                                  // weight (O, C, K) → (K·C, O): tap-major, channel-minor like the columns.
    let wm = weight
        .reshape((o, c, k))?
        .permute((0, 2, 1))?
        .contiguous()?
        .reshape((o, k * c))?
        .t()?;
    let mut y = cols.broadcast_matmul(&wm)?; // (N, HW, O)
    if let Some(b) = bias {
        y = y.broadcast_add(&b.reshape((1, 1, o))?)?;
    }
    y.reshape((n, h, w, o))?.permute((0, 3, 1, 2))?.contiguous()
}

/// A modulated deformable 3×3 convolution whose offsets and masks come from a guide tensor.
#[derive(Debug, Clone)]
pub struct ModulatedDeformConv {
    weight: Tensor,
    bias: Tensor,
    /// Predicts 2K offsets and K mask logits; zero-initialised (offsets 0, masks σ(0)·2 = 1).
    offset_mask: Conv3,
    kernel: usize,
}

impl ModulatedDeformConv {
    /// `guide_channels`: channels of the tensor the offsets are predicted from.
    pub fn new(
        in_channels: usize,
        out_channels: usize,
        guide_channels: usize,
        vb: VarBuilder,
    ) -> Result<Self> {
        let kernel = 3;
        let k = kernel * kernel;
        let weight = vb.get_with_hints(
            (out_channels, in_channels, kernel, kernel),
            "weight",
            candle_nn::init::DEFAULT_KAIMING_NORMAL,
        )?;
        let bias = vb.get_with_hints(out_channels, "bias", Init::Const(0.0))?;
        let om = vb.pp("offset_mask");
        let ow = om.get_with_hints(
            (3 * k, guide_channels, kernel, kernel),
            "weight",
            Init::Const(0.0),
        )?;
        let ob = om.get_with_hints(3 * k, "bias", Init::Const(0.0))?;
        let offset_mask = Conv3 {
            weight: ow,
            bias: ob,
            stride: 1,
        };
        Ok(Self {
            weight,
            bias,
            offset_mask,
            kernel,
        })
    }

    pub fn forward(&self, x: &Tensor, guide: &Tensor) -> Result<Tensor> {
        let k = self.kernel * self.kernel;
        let om = self.offset_mask.forward(guide)?;
        let offset = om.narrow(1, 0, 2 * k)?;
        // 2·σ: a zero logit is a unit mask, so the untrained layer is a plain convolution.
        let mask = (candle_nn::ops::sigmoid(&om.narrow(1, 2 * k, k)?)? * 2.0)?;
        deform_conv2d(x, &offset, &mask, &self.weight, Some(&self.bias))
    }

    /// Multiply-adds per output pixel (sampling and the offset branch included).
    pub fn macs_per_pixel(&self, guide_channels: usize) -> u64 {
        let (o, c, kh, kw) = self.weight.dims4().unwrap_or((0, 0, 0, 0));
        let k = (kh * kw) as u64;
        (o as u64 * c as u64 * k) + (3 * k * guide_channels as u64 * k) + 4 * c as u64 * k
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::correct::model::testing::{check_gradients, max_abs_diff};
    use candle_core::{DType, Device, Var};

    fn pseudo(n: usize, seed: u64, scale: f64) -> Vec<f64> {
        let mut s = seed;
        (0..n)
            .map(|_| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((s >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2.0 * scale
            })
            .collect()
    }

    fn t(v: Vec<f64>, shape: (usize, usize, usize, usize)) -> Tensor {
        Tensor::from_vec(v, shape, &Device::Cpu).unwrap()
    }

    #[test]
    fn zero_offsets_and_unit_mask_equal_conv2d() {
        let (n, c, h, w, o) = (2, 5, 9, 11, 4);
        let x = t(pseudo(n * c * h * w, 1, 1.0), (n, c, h, w))
            .to_dtype(DType::F32)
            .unwrap();
        let weight = t(pseudo(o * c * 9, 2, 0.5), (o, c, 3, 3))
            .to_dtype(DType::F32)
            .unwrap();
        let bias = Tensor::from_vec(vec![0.1f32, -0.2, 0.3, 0.0], o, &Device::Cpu).unwrap();
        let offset = Tensor::zeros((n, 18, h, w), DType::F32, &Device::Cpu).unwrap();
        let mask = Tensor::ones((n, 9, h, w), DType::F32, &Device::Cpu).unwrap();
        let d = deform_conv2d(&x, &offset, &mask, &weight, Some(&bias)).unwrap();
        let c2 = x
            .conv2d(&weight, 1, 1, 1, 1)
            .unwrap()
            .broadcast_add(&bias.reshape((1, o, 1, 1)).unwrap())
            .unwrap();
        let err = max_abs_diff(&d, &c2);
        assert!(err <= 1e-5, "max |dcn − conv2d| = {err}");
    }

    #[test]
    fn gradients_match_finite_differences() {
        let (n, c, h, w, o) = (1, 3, 5, 6, 2);
        let k = 9;
        let x = Var::from_tensor(&t(pseudo(n * c * h * w, 3, 1.0), (n, c, h, w))).unwrap();
        // Fractional offsets away from integers, so the bilinear weights are smooth there.
        let off: Vec<f64> = pseudo(n * 2 * k * h * w, 4, 0.8)
            .into_iter()
            .map(|v| v + 0.25)
            .collect();
        let offset = Var::from_tensor(&t(off, (n, 2 * k, h, w))).unwrap();
        let mask = Var::from_tensor(
            &t(pseudo(n * k * h * w, 5, 0.4), (n, k, h, w))
                .affine(1.0, 0.6)
                .unwrap(),
        )
        .unwrap();
        let weight = Var::from_tensor(&t(pseudo(o * c * 9, 6, 0.5), (o, c, 3, 3))).unwrap();
        let probe = t(pseudo(n * o * h * w, 7, 1.0), (n, o, h, w));
        check_gradients(
            &[&x, &offset, &mask, &weight],
            &["input", "offset", "mask", "weight"],
            5,
            1e-5,
            |a| {
                deform_conv2d(&a[0], &a[1], &a[2], &a[3], None)
                    .unwrap()
                    .mul(&probe)
                    .unwrap()
                    .sum_all()
                    .unwrap()
            },
        );
    }

    #[test]
    fn untrained_layer_is_a_plain_convolution() {
        let dev = Device::Cpu;
        let vm = candle_nn::VarMap::new();
        let vb = VarBuilder::from_varmap(&vm, DType::F32, &dev);
        let layer = ModulatedDeformConv::new(4, 3, 6, vb.pp("dcn")).unwrap();
        let x = t(pseudo(4 * 7 * 8, 8, 1.0), (1, 4, 7, 8))
            .to_dtype(DType::F32)
            .unwrap();
        let guide = t(pseudo(6 * 7 * 8, 9, 1.0), (1, 6, 7, 8))
            .to_dtype(DType::F32)
            .unwrap();
        let y = layer.forward(&x, &guide).unwrap();
        let c2 = x.conv2d(&layer.weight, 1, 1, 1, 1).unwrap();
        let err = max_abs_diff(&y, &c2);
        assert!(err <= 1e-5, "{err}");
    }
}
