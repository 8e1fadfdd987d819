//! 3×3 convolution ("same" padding, stride 1 or 2) as im2col + one matrix product, with the
//! im2col a custom op (forward: contiguous copies of each tap's channels from an NHWC view;
//! backward: the matching gather-sum). candle's own CPU conv2d builds its columns element by
//! element with a strided scatter, which on this network cost twice the matrix products
//! themselves; the weights keep candle's (O, C, 3, 3) layout and names, so weight files are the
//! same either way (a test checks the two agree).
use candle_core::{CpuStorage, CustomOp1, Layout, Result, Shape, Tensor, WithDType};
use candle_nn::{Init, VarBuilder};
use num_traits::Float;
use rayon::prelude::*;

/// Output size along one axis for kernel 3, padding 1.
pub fn out_size(n: usize, stride: usize) -> usize {
    (n + 2 - 3) / stride + 1
}

/// im2col of a 3×3 kernel on an (N, H, W, C) tensor: (N, Ho·Wo, 9·C), tap-major.
#[derive(Clone, Copy, Debug)]
pub struct Im2Col3 {
    pub stride: usize,
}

/// The shapes of an im2col: an (N, H, W, C) input, stride `s`.
#[derive(Clone, Copy, Debug)]
struct Cols {
    n: usize,
    h: usize,
    w: usize,
    c: usize,
    s: usize,
}

impl Cols {
    /// Output height and width.
    fn out(&self) -> (usize, usize) {
        (out_size(self.h, self.s), out_size(self.w, self.s))
    }
}

fn im2col<T: Float + Send + Sync>(x: &[T], cols: Cols) -> Vec<T> {
    let Cols { n, h, w, c, s } = cols;
    let (ho, wo) = cols.out();
    let row = wo * 9 * c;
    let mut out = vec![T::zero(); n * ho * row];
    out.par_chunks_mut(row).enumerate().for_each(|(ny, dst)| {
        let (b, yo) = (ny / ho, ny % ho);
        let img = &x[b * h * w * c..(b + 1) * h * w * c];
        for xo in 0..wo {
            for i in 0..3 {
                let yi = (yo * s + i) as i64 - 1;
                if yi < 0 || yi >= h as i64 {
                    continue;
                }
                for j in 0..3 {
                    let xi = (xo * s + j) as i64 - 1;
                    if xi < 0 || xi >= w as i64 {
                        continue;
                    }
                    let src = (yi as usize * w + xi as usize) * c;
                    let d = (xo * 9 + i * 3 + j) * c;
                    dst[d..d + c].copy_from_slice(&img[src..src + c]);
                }
            }
        }
    });
    out
}

/// The adjoint of [`im2col`]: each input pixel gathers the column entries it was copied to.
fn col2im<T: Float + Send + Sync>(g: &[T], cols: Cols) -> Vec<T> {
    let Cols { n, h, w, c, s } = cols;
    let (ho, wo) = cols.out();
    let mut out = vec![T::zero(); n * h * w * c];
    out.par_chunks_mut(w * c).enumerate().for_each(|(ny, dst)| {
        let (b, yi) = (ny / h, ny % h);
        for i in 0..3 {
            // yo·s + i − 1 = yi
            let t = yi as i64 + 1 - i as i64;
            if t < 0 || t % s as i64 != 0 || (t / s as i64) >= ho as i64 {
                continue;
            }
            let yo = (t / s as i64) as usize;
            for xi in 0..w {
                for j in 0..3 {
                    let u = xi as i64 + 1 - j as i64;
                    if u < 0 || u % s as i64 != 0 || (u / s as i64) >= wo as i64 {
                        continue;
                    }
                    let xo = (u / s as i64) as usize;
                    let src = (((b * ho + yo) * wo + xo) * 9 + i * 3 + j) * c;
                    let d = &mut dst[xi * c..(xi + 1) * c];
                    for (o, v) in d.iter_mut().zip(&g[src..src + c]) {
                        *o = *o + *v;
                    }
                }
            }
        }
    });
    out
}

impl CustomOp1 for Im2Col3 {
    fn name(&self) -> &'static str {
        "im2col3"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> Result<(CpuStorage, Shape)> {
        let [n, h, w, c] = *l.dims() else {
            candle_core::bail!("im2col3: input {:?} is not (N, H, W, C)", l.dims())
        };
        let (a, b) = l
            .contiguous_offsets()
            .ok_or_else(|| candle_core::Error::Msg("im2col3: input not contiguous".into()))?;
        let cols = Cols {
            n,
            h,
            w,
            c,
            s: self.stride,
        };
        let (ho, wo) = cols.out();
        let shape = Shape::from((n, ho * wo, 9 * c));
        match s {
            CpuStorage::F32(v) => Ok((CpuStorage::F32(im2col(&v[a..b], cols)), shape)),
            CpuStorage::F64(v) => Ok((CpuStorage::F64(im2col(&v[a..b], cols)), shape)),
            _ => candle_core::bail!("im2col3: f32 or f64 only"),
        }
    }

    fn bwd(&self, arg: &Tensor, _res: &Tensor, grad: &Tensor) -> Result<Option<Tensor>> {
        let (n, h, w, c) = arg.dims4()?;
        let cols = Cols {
            n,
            h,
            w,
            c,
            s: self.stride,
        };
        let g = grad.contiguous()?;
        // The gradient of the input, shaped like it.
        fn gathered<T: Float + WithDType>(g: &Tensor, cols: Cols, arg: &Tensor) -> Result<Tensor> {
            let v = g.flatten_all()?.to_vec1::<T>()?;
            Tensor::from_vec(col2im(&v, cols), arg.shape(), arg.device())
        }
        let out = match arg.dtype() {
            candle_core::DType::F32 => gathered::<f32>(&g, cols, arg)?,
            candle_core::DType::F64 => gathered::<f64>(&g, cols, arg)?,
            other => candle_core::bail!("im2col3: {other:?} unsupported"),
        };
        Ok(Some(out))
    }
}

/// `x` (N, C, H, W) convolved with `weight` (O, C, 3, 3) and `bias` (O), padding 1.
pub fn conv3x3(
    x: &Tensor,
    weight: &Tensor,
    bias: Option<&Tensor>,
    stride: usize,
) -> Result<Tensor> {
    let (n, c, h, w) = x.dims4()?;
    let (o, wc, kh, kw) = weight.dims4()?;
    if (wc, kh, kw) != (c, 3, 3) {
        candle_core::bail!("conv3x3: weight {:?} for {c} input channels", weight.dims());
    }
    let (ho, wo) = (out_size(h, stride), out_size(w, stride));
    let cols = x
        .permute((0, 2, 3, 1))?
        .contiguous()?
        .apply_op1(Im2Col3 { stride })?
        .reshape((n * ho * wo, 9 * c))?;
    let wm = weight
        .permute((0, 2, 3, 1))?
        .contiguous()?
        .reshape((o, 9 * c))?
        .t()?;
    let mut y = cols.matmul(&wm)?;
    if let Some(b) = bias {
        y = y.broadcast_add(&b.reshape((1, o))?)?;
    }
    y.reshape((n, ho, wo, o))?
        .permute((0, 3, 1, 2))?
        .contiguous()
}

/// A 3×3 convolution layer (weights named `weight` and `bias`, as candle-nn's).
#[derive(Debug, Clone)]
pub struct Conv3 {
    pub weight: Tensor,
    pub bias: Tensor,
    pub stride: usize,
}

impl Conv3 {
    pub fn new(cin: usize, cout: usize, stride: usize, vb: VarBuilder) -> Result<Self> {
        let weight = vb.get_with_hints(
            (cout, cin, 3, 3),
            "weight",
            candle_nn::init::DEFAULT_KAIMING_NORMAL,
        )?;
        let bound = 1.0 / ((9 * cin) as f64).sqrt();
        let bias = vb.get_with_hints(
            cout,
            "bias",
            Init::Uniform {
                lo: -bound,
                up: bound,
            },
        )?;
        Ok(Self {
            weight,
            bias,
            stride,
        })
    }

    /// Starts at zero output.
    pub fn zero(cin: usize, cout: usize, vb: VarBuilder) -> Result<Self> {
        Ok(Self {
            weight: vb.get_with_hints((cout, cin, 3, 3), "weight", Init::Const(0.0))?,
            bias: vb.get_with_hints(cout, "bias", Init::Const(0.0))?,
            stride: 1,
        })
    }
}

impl candle_core::Module for Conv3 {
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        conv3x3(x, &self.weight, Some(&self.bias), self.stride)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::correct::model::testing::check_gradients;
    use candle_core::{Device, Var};

    #[test]
    fn equals_candle_conv2d_with_stride_1_and_2() {
        let dev = Device::Cpu;
        for (stride, h, w) in [(1, 9, 11), (2, 9, 11), (2, 8, 6)] {
            let x = Tensor::rand(-1f32, 1.0, (2, 5, h, w), &dev).unwrap();
            let wt = Tensor::rand(-1f32, 1.0, (4, 5, 3, 3), &dev).unwrap();
            let b = Tensor::rand(-1f32, 1.0, 4, &dev).unwrap();
            let ours = conv3x3(&x, &wt, Some(&b), stride).unwrap();
            let theirs = x
                .conv2d(&wt, 1, stride, 1, 1)
                .unwrap()
                .broadcast_add(&b.reshape((1, 4, 1, 1)).unwrap())
                .unwrap();
            assert_eq!(ours.dims(), theirs.dims());
            let d = (ours - theirs)
                .unwrap()
                .abs()
                .unwrap()
                .flatten_all()
                .unwrap()
                .max(0)
                .unwrap();
            assert!(d.to_scalar::<f32>().unwrap() <= 1e-5, "stride {stride}");
        }
    }

    #[test]
    fn input_and_weight_gradients_match_finite_differences() {
        let dev = Device::Cpu;
        for stride in [1, 2] {
            let x =
                Var::from_tensor(&Tensor::rand(-1f64, 1.0, (1, 3, 6, 7), &dev).unwrap()).unwrap();
            let wt =
                Var::from_tensor(&Tensor::rand(-1f64, 1.0, (2, 3, 3, 3), &dev).unwrap()).unwrap();
            let (ho, wo) = (out_size(6, stride), out_size(7, stride));
            let probe = Tensor::rand(-1f64, 1.0, (1, 2, ho, wo), &dev).unwrap();
            check_gradients(&[&x, &wt], &["input", "weight"], 3, 1e-6, |a| {
                conv3x3(&a[0], &a[1], None, stride)
                    .unwrap()
                    .mul(&probe)
                    .unwrap()
                    .sum_all()
                    .unwrap()
            });
        }
    }
}
