//! Differentiable backward warping: `out(p) = x(p + F(p))`, bilinear and sub-pixel, with the
//! share of each sample that fell inside the image as a validity mask. Gradients reach both the
//! warped tensor and the flow (the warping encoder is trained through this).
use candle_core::{Result, Tensor};

use super::sample::{deform_sample, inside_share};

/// Warps `x` (N, C, H, W) backwards by `flow` (N, 2, H, W; channel 0 the x displacement,
/// channel 1 the y displacement, in pixels of this resolution). Returns the warped tensor
/// (N, C, H, W) and its validity (N, 1, H, W): 1 where the sample lay inside, falling to 0 as
/// it leaves (outside reads zero). The validity carries no gradient.
pub fn backward_warp(x: &Tensor, flow: &Tensor) -> Result<(Tensor, Tensor)> {
    let (n, c, h, w) = x.dims4()?;
    if flow.dims4()? != (n, 2, h, w) {
        candle_core::bail!(
            "backward_warp: flow {:?} for a tensor {:?}",
            flow.dims(),
            x.dims()
        );
    }
    let xs = x.permute((0, 2, 3, 1))?;
    let off = flow
        .permute((0, 2, 3, 1))?
        .contiguous()?
        .reshape((n, h, w, 1, 2))?;
    let ones = Tensor::ones((n, h, w, 1), x.dtype(), x.device())?;
    let rows = deform_sample(&xs, &off, &ones, 1)?;
    let warped = rows
        .reshape((n, h, w, c))?
        .permute((0, 3, 1, 2))?
        .contiguous()?;
    let valid = inside_share(&off.detach())?;
    Ok((warped, valid))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::correct::model::testing::check_gradients;
    use candle_core::{Device, Var};

    fn ramp(n: usize, c: usize, h: usize, w: usize) -> Tensor {
        let v: Vec<f64> = (0..n * c * h * w)
            .map(|i| ((i * 37 % 101) as f64 / 101.0).sin())
            .collect();
        Tensor::from_vec(v, (n, c, h, w), &Device::Cpu).unwrap()
    }

    #[test]
    fn integer_shift_moves_pixels() {
        let x = ramp(1, 2, 5, 6);
        let mut f = vec![0f64; 2 * 30];
        f[..30].fill(1.0); // x + 1
        let flow = Tensor::from_vec(f, (1, 2, 5, 6), &Device::Cpu).unwrap();
        let (out, valid) = backward_warp(&x, &flow).unwrap();
        let o: Vec<f64> = out.flatten_all().unwrap().to_vec1().unwrap();
        let xi: Vec<f64> = x.flatten_all().unwrap().to_vec1().unwrap();
        for c in 0..2 {
            for y in 0..5 {
                for xx in 0..5 {
                    let a = o[c * 30 + y * 6 + xx];
                    let b = xi[c * 30 + y * 6 + xx + 1];
                    assert!((a - b).abs() < 1e-12, "c{c} y{y} x{xx}: {a} vs {b}");
                }
                // The last column reads outside: zero, validity zero.
                assert_eq!(o[c * 30 + y * 6 + 5], 0.0);
            }
        }
        let v: Vec<f64> = valid.flatten_all().unwrap().to_vec1().unwrap();
        assert_eq!(v[5], 0.0);
        assert_eq!(v[4], 1.0);
    }

    #[test]
    fn gradients_match_finite_differences() {
        let dev = Device::Cpu;
        let x = Var::from_tensor(&ramp(2, 3, 6, 7)).unwrap();
        let fv: Vec<f64> = (0..2 * 2 * 42)
            .map(|i| 1.3 * ((i * 13 % 17) as f64 / 17.0 - 0.5) + 0.137)
            .collect();
        let flow = Var::from_tensor(&Tensor::from_vec(fv, (2, 2, 6, 7), &dev).unwrap()).unwrap();
        let probe = ramp(2, 3, 6, 7).affine(0.7, 0.2).unwrap();
        check_gradients(&[&x, &flow], &["image", "flow"], 7, 1e-6, |a| {
            backward_warp(&a[0], &a[1])
                .unwrap()
                .0
                .mul(&probe)
                .unwrap()
                .sum_all()
                .unwrap()
        });
    }
}
