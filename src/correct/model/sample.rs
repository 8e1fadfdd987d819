//! Bilinear sampling of a feature map at per-pixel, per-tap positions: the one custom candle op
//! the network needs (candle has neither `grid_sample` nor a deformable convolution). Forward
//! and backward are written out (a composition of `index_select`s and broadcast products cost
//! 7× a convolution and gigabytes of temporaries on a 970×625 frame):
//!
//! - forward: `out[n, p, k·C + c] = m[n, p, k] · bilinear(x[n, ·, ·, c], p + base_k + Δ[n, p, k])`
//!   — im2col columns for a deformable convolution ([`super::dcn`]) with K taps, or a backward
//!   warp ([`super::warp`]) with one tap at the pixel itself;
//! - backward: gradients for the input (scatter of the bilinear weights), the offsets (the
//!   bilinear interpolant's slope along x and y) and the masks (the unmasked sample).
//!
//! Corners outside the image read zero (DCNv2's convention). Works in f32 and f64 (the
//! gradient tests run in f64 against finite differences).
use candle_core::{CpuStorage, CustomOp3, DType, Layout, Result, Shape, Tensor};
use num_traits::Float;
use rayon::prelude::*;

/// Taps of a k×k kernel around each pixel (k odd; 1 for a warp).
#[derive(Clone, Copy, Debug)]
pub struct DeformSample {
    pub kernel: usize,
}

/// Sizes of one application.
#[derive(Clone, Copy)]
struct Dims {
    n: usize,
    h: usize,
    w: usize,
    c: usize,
    k: usize,
    kernel: usize,
}

impl Dims {
    /// Where tap `tap` of pixel (x, y) samples, with its offsets in `off` at point `q`.
    #[inline(always)]
    fn position<T: Float>(
        &self,
        off: &[T],
        x: usize,
        y: usize,
        tap: usize,
        q: usize,
    ) -> (f64, f64) {
        let pad = (self.kernel / 2) as f64;
        let (bx, by) = (
            (tap % self.kernel) as f64 - pad,
            (tap / self.kernel) as f64 - pad,
        );
        (
            x as f64 + bx + off[2 * q].to_f64().unwrap_or(f64::NAN),
            y as f64 + by + off[2 * q + 1].to_f64().unwrap_or(f64::NAN),
        )
    }
}

/// The four corners of a sample: (flat pixel index or None when outside, weight), and the
/// fractional parts.
#[inline(always)]
fn corners(px: f64, py: f64, h: usize, w: usize) -> ([(Option<usize>, f64); 4], f64, f64) {
    let none = [(None, 0.0); 4];
    if !(px.is_finite() && py.is_finite())
        || px < -2.0
        || py < -2.0
        || px > w as f64 + 1.0
        || py > h as f64 + 1.0
    {
        return (none, 0.0, 0.0);
    }
    let x0 = px.floor();
    let y0 = py.floor();
    let fx = px - x0;
    let fy = py - y0;
    let (x0, y0) = (x0 as i64, y0 as i64);
    let at = |x: i64, y: i64| -> Option<usize> {
        (x >= 0 && y >= 0 && (x as usize) < w && (y as usize) < h)
            .then(|| y as usize * w + x as usize)
    };
    (
        [
            (at(x0, y0), (1.0 - fx) * (1.0 - fy)),
            (at(x0 + 1, y0), fx * (1.0 - fy)),
            (at(x0, y0 + 1), (1.0 - fx) * fy),
            (at(x0 + 1, y0 + 1), fx * fy),
        ],
        fx,
        fy,
    )
}

fn forward<T: Float + Send + Sync>(x: &[T], off: &[T], mask: &[T], d: Dims) -> Vec<T> {
    let Dims { n, h, w, c, k, .. } = d;
    let row = w * k * c;
    let mut out = vec![T::zero(); n * h * row];
    out.par_chunks_mut(row).enumerate().for_each(|(ny, dst)| {
        let (b, y) = (ny / h, ny % h);
        let img = &x[b * h * w * c..(b + 1) * h * w * c];
        for xx in 0..w {
            let p = (b * h + y) * w + xx;
            for tap in 0..k {
                let q = p * k + tap;
                let (px, py) = d.position(off, xx, y, tap, q);
                let m = mask[q];
                let o = &mut dst[(xx * k + tap) * c..(xx * k + tap + 1) * c];
                let (cs, _, _) = corners(px, py, h, w);
                for (idx, wt) in cs {
                    let Some(idx) = idx else { continue };
                    let wt = T::from(wt).unwrap_or(T::zero()) * m;
                    let src = &img[idx * c..(idx + 1) * c];
                    for (o, s) in o.iter_mut().zip(src) {
                        *o = *o + wt * *s;
                    }
                }
            }
        }
    });
    out
}

/// Gradients of (x, offsets, mask) from the gradient of the output.
fn backward<T: Float + Send + Sync>(
    x: &[T],
    off: &[T],
    mask: &[T],
    g: &[T],
    d: Dims,
) -> (Vec<T>, Vec<T>, Vec<T>) {
    let Dims { n, h, w, c, k, .. } = d;
    let plane = h * w * c;
    // Offsets and masks: independent per sample point, parallel over rows.
    let mut g_off = vec![T::zero(); n * h * w * k * 2];
    let mut g_mask = vec![T::zero(); n * h * w * k];
    g_off
        .par_chunks_mut(w * k * 2)
        .zip(g_mask.par_chunks_mut(w * k))
        .enumerate()
        .for_each(|(ny, (go, gm))| {
            let (b, y) = (ny / h, ny % h);
            let img = &x[b * plane..(b + 1) * plane];
            for xx in 0..w {
                let p = (b * h + y) * w + xx;
                for tap in 0..k {
                    let q = p * k + tap;
                    let (px, py) = d.position(off, xx, y, tap, q);
                    let (cs, fx, fy) = corners(px, py, h, w);
                    let gq = &g[q * c..(q + 1) * c];
                    let (mut sv, mut sx, mut sy) = (0f64, 0f64, 0f64);
                    // ∂w/∂px and ∂w/∂py of each corner.
                    let dwx = [-(1.0 - fy), 1.0 - fy, -fy, fy];
                    let dwy = [-(1.0 - fx), -fx, 1.0 - fx, fx];
                    for (ci, (idx, wt)) in cs.iter().enumerate() {
                        let Some(idx) = idx else { continue };
                        let src = &img[idx * c..(idx + 1) * c];
                        let dot: f64 = src
                            .iter()
                            .zip(gq)
                            .map(|(s, g)| (*s * *g).to_f64().unwrap_or(0.0))
                            .sum();
                        sv += wt * dot;
                        sx += dwx[ci] * dot;
                        sy += dwy[ci] * dot;
                    }
                    let m = mask[q].to_f64().unwrap_or(0.0);
                    let local = xx * k + tap;
                    go[2 * local] = T::from(m * sx).unwrap_or(T::zero());
                    go[2 * local + 1] = T::from(m * sy).unwrap_or(T::zero());
                    gm[local] = T::from(sv).unwrap_or(T::zero());
                }
            }
        });
    // The input: a scatter; each image is its own target, so images run in parallel, and
    // within an image, bands of channels do.
    let mut g_x = vec![T::zero(); n * plane];
    let bands = c.clamp(1, 8);
    let band = c.div_ceil(bands);
    g_x.par_chunks_mut(plane).enumerate().for_each(|(b, gx)| {
        // Channel bands write disjoint entries: split by band with one pass each.
        let parts: Vec<Vec<T>> = (0..bands)
            .into_par_iter()
            .map(|bi| {
                let (c0, c1) = (bi * band, ((bi + 1) * band).min(c));
                let mut acc = vec![T::zero(); h * w * (c1.saturating_sub(c0))];
                if c1 <= c0 {
                    return acc;
                }
                let cw = c1 - c0;
                for y in 0..h {
                    for xx in 0..w {
                        let p = (b * h + y) * w + xx;
                        for tap in 0..k {
                            let q = p * k + tap;
                            let (px, py) = d.position(off, xx, y, tap, q);
                            let m = mask[q];
                            let (cs, _, _) = corners(px, py, h, w);
                            let gq = &g[q * c + c0..q * c + c1];
                            for (idx, wt) in cs {
                                let Some(idx) = idx else { continue };
                                let wt = T::from(wt).unwrap_or(T::zero()) * m;
                                let dst = &mut acc[idx * cw..(idx + 1) * cw];
                                for (o, gv) in dst.iter_mut().zip(gq) {
                                    *o = *o + wt * *gv;
                                }
                            }
                        }
                    }
                }
                acc
            })
            .collect();
        for (bi, part) in parts.iter().enumerate() {
            let (c0, c1) = (bi * band, ((bi + 1) * band).min(c));
            if c1 <= c0 {
                continue;
            }
            let cw = c1 - c0;
            for px in 0..h * w {
                gx[px * c + c0..px * c + c1].copy_from_slice(&part[px * cw..(px + 1) * cw]);
            }
        }
    });
    (g_x, g_off, g_mask)
}

impl DeformSample {
    fn dims(&self, x: &[usize], off: &[usize], mask: &[usize]) -> Result<Dims> {
        let k = self.kernel * self.kernel;
        let [n, h, w, c] = *x else {
            candle_core::bail!("deform sample: input {x:?} is not (N, H, W, C)")
        };
        if self.kernel.is_multiple_of(2) || off != [n, h, w, k, 2] || mask != [n, h, w, k] {
            candle_core::bail!(
                "deform sample: offsets {off:?} and mask {mask:?} for input {x:?} and {k} taps"
            );
        }
        Ok(Dims {
            n,
            h,
            w,
            c,
            k,
            kernel: self.kernel,
        })
    }
}

fn slice<'a, T: candle_core::WithDType>(s: &'a CpuStorage, l: &Layout) -> Result<&'a [T]> {
    let (a, b) = l
        .contiguous_offsets()
        .ok_or_else(|| candle_core::Error::Msg("deform sample: input not contiguous".into()))?;
    Ok(&s.as_slice::<T>()?[a..b])
}

impl CustomOp3 for DeformSample {
    fn name(&self) -> &'static str {
        "deform-sample"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        s3: &CpuStorage,
        l3: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let d = self.dims(l1.dims(), l2.dims(), l3.dims())?;
        let shape = Shape::from((d.n, d.h * d.w, d.k * d.c));
        match s1 {
            CpuStorage::F32(_) => {
                let out = forward(slice::<f32>(s1, l1)?, slice(s2, l2)?, slice(s3, l3)?, d);
                Ok((CpuStorage::F32(out), shape))
            }
            CpuStorage::F64(_) => {
                let out = forward(slice::<f64>(s1, l1)?, slice(s2, l2)?, slice(s3, l3)?, d);
                Ok((CpuStorage::F64(out), shape))
            }
            _ => candle_core::bail!("deform sample: f32 or f64 only"),
        }
    }

    fn bwd(
        &self,
        x: &Tensor,
        off: &Tensor,
        mask: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let d = self.dims(x.dims(), off.dims(), mask.dims())?;
        fn run<T: Float + Send + Sync + candle_core::WithDType>(
            x: &Tensor,
            off: &Tensor,
            mask: &Tensor,
            grad: &Tensor,
            d: Dims,
        ) -> Result<(Tensor, Tensor, Tensor)> {
            let v = |t: &Tensor| t.flatten_all()?.to_vec1::<T>();
            let (gx, go, gm) = backward(&v(x)?, &v(off)?, &v(mask)?, &v(grad)?, d);
            let dev = x.device();
            Ok((
                Tensor::from_vec(gx, x.shape(), dev)?,
                Tensor::from_vec(go, off.shape(), dev)?,
                Tensor::from_vec(gm, mask.shape(), dev)?,
            ))
        }
        let (a, b, c) = match x.dtype() {
            DType::F32 => run::<f32>(x, off, mask, grad, d)?,
            DType::F64 => run::<f64>(x, off, mask, grad, d)?,
            other => candle_core::bail!("deform sample: {other:?} unsupported"),
        };
        Ok((Some(a), Some(b), Some(c)))
    }
}

/// Samples `x` (N, H, W, C) at each pixel's `kernel²` taps moved by `offset`
/// (N, H, W, K, 2; x then y, in pixels), weighted by `mask` (N, H, W, K): (N, H·W, K·C).
pub fn deform_sample(x: &Tensor, offset: &Tensor, mask: &Tensor, kernel: usize) -> Result<Tensor> {
    x.contiguous()?.apply_op3(
        &offset.contiguous()?,
        &mask.contiguous()?,
        DeformSample { kernel },
    )
}

/// The share of each one-tap sample's bilinear weight inside the image, (N, 1, H, W), for
/// offsets (N, H, W, 1, 2): 1 inside, falling to 0 past the border. No gradient.
pub fn inside_share(offset: &Tensor) -> Result<Tensor> {
    let (n, h, w, k, two) = offset.dims5()?;
    if k != 1 || two != 2 {
        candle_core::bail!("inside_share: offsets {:?}", offset.dims());
    }
    let o = offset
        .flatten_all()?
        .to_dtype(DType::F64)?
        .to_vec1::<f64>()?;
    let mut share = vec![0f64; n * h * w];
    share.par_chunks_mut(w).enumerate().for_each(|(ny, dst)| {
        let y = ny % h;
        for (xx, s) in dst.iter_mut().enumerate() {
            let q = ny * w + xx;
            let (cs, _, _) = corners(xx as f64 + o[2 * q], y as f64 + o[2 * q + 1], h, w);
            *s = cs.iter().filter(|c| c.0.is_some()).map(|c| c.1).sum();
        }
    });
    Tensor::from_vec(share, (n, 1, h, w), offset.device())?.to_dtype(offset.dtype())
}
