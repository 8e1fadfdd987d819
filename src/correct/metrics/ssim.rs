//! Structural similarity (Wang et al. 2004) as scikit-image's `structural_similarity`.
//!
//! skimage filters the five statistics images (x, y, x², y², xy) with the window (scipy, border
//! mode "reflect"), then crops `(win−1)/2` pixels on every side before averaging the SSIM map.
//! The crop removes exactly the pixels whose window touched the border, so this computes the
//! map on the "valid" region only and never needs a border rule.
use super::{check_pair, MetricError};
use crate::image::FloatImage;

/// The window and covariance convention.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SsimWindow {
    /// Gaussian of this σ truncated at 3.5σ (`radius = int(3.5σ + 0.5)`: 11 taps for σ = 1.5),
    /// population covariance: the Wang et al. reference definition.
    Gaussian { sigma: f64 },
    /// skimage's default: a 7×7 uniform window with sample covariance (× N/(N−1), N = 49).
    Uniform7,
}

impl SsimWindow {
    /// The reference definition, σ = 1.5.
    pub const GAUSSIAN: SsimWindow = SsimWindow::Gaussian { sigma: 1.5 };

    /// 1-D taps (normalised to sum 1) and the covariance factor.
    fn taps(self) -> (Vec<f64>, f64) {
        match self {
            SsimWindow::Gaussian { sigma } => {
                let radius = (3.5 * sigma + 0.5) as i64;
                let g: Vec<f64> = (-radius..=radius)
                    .map(|x| (-(x * x) as f64 / (2.0 * sigma * sigma)).exp())
                    .collect();
                let s: f64 = g.iter().sum();
                (g.into_iter().map(|v| v / s).collect(), 1.0)
            }
            SsimWindow::Uniform7 => {
                let n = 7usize;
                let np = (n * n) as f64;
                (vec![1.0 / n as f64; n], np / (np - 1.0))
            }
        }
    }
}

/// Mean SSIM over channels of two images with values in `[0, data_range]`.
pub fn ssim(
    a: &FloatImage,
    b: &FloatImage,
    data_range: f64,
    window: SsimWindow,
) -> Result<f64, MetricError> {
    check_pair(a, b, data_range)?;
    let (w, h, ch) = a.dims();
    let mut total = 0.0;
    let mut pa = vec![0.0; w * h];
    let mut pb = vec![0.0; w * h];
    for c in 0..ch {
        for (i, (x, y)) in a
            .data()
            .chunks_exact(ch)
            .zip(b.data().chunks_exact(ch))
            .enumerate()
        {
            pa[i] = x[c] as f64;
            pb[i] = y[c] as f64;
        }
        total += ssim_plane(&pa, &pb, w, h, data_range, window)?;
    }
    Ok(total / ch as f64)
}

/// Mean SSIM of one plane (row-major, `width` columns).
pub fn ssim_plane(
    a: &[f64],
    b: &[f64],
    width: usize,
    height: usize,
    data_range: f64,
    window: SsimWindow,
) -> Result<f64, MetricError> {
    assert_eq!(a.len(), width * height, "plane a has the wrong length");
    assert_eq!(b.len(), width * height, "plane b has the wrong length");
    if !(data_range > 0.0 && data_range.is_finite()) {
        return Err(MetricError::DataRange(data_range));
    }
    let (taps, cov_norm) = window.taps();
    let n = taps.len();
    if width < n || height < n {
        return Err(MetricError::TooSmall {
            window: n,
            width,
            height,
        });
    }
    let (ow, oh) = (width - n + 1, height - n + 1);
    // The five statistics, filtered separably (horizontal pass into `tmp`, then vertical).
    let products: [Vec<f64>; 5] = [
        a.to_vec(),
        b.to_vec(),
        a.iter().map(|v| v * v).collect(),
        b.iter().map(|v| v * v).collect(),
        a.iter().zip(b).map(|(x, y)| x * y).collect(),
    ];
    let mut stats = vec![vec![0.0; ow * oh]; 5];
    let mut tmp = vec![0.0; ow * height];
    for (plane, out) in products.iter().zip(stats.iter_mut()) {
        for (src, dst) in plane.chunks_exact(width).zip(tmp.chunks_exact_mut(ow)) {
            for (x, d) in dst.iter_mut().enumerate() {
                *d = taps.iter().zip(&src[x..x + n]).map(|(g, v)| g * v).sum();
            }
        }
        for (y, dst) in out.chunks_exact_mut(ow).enumerate() {
            for (k, &g) in taps.iter().enumerate() {
                let src = &tmp[(y + k) * ow..(y + k + 1) * ow];
                for (d, v) in dst.iter_mut().zip(src) {
                    *d += g * v;
                }
            }
        }
    }
    let c1 = (0.01 * data_range).powi(2);
    let c2 = (0.03 * data_range).powi(2);
    let [mx, my, mxx, myy, mxy] = &stats[..] else {
        unreachable!("five statistics")
    };
    let mut sum = 0.0;
    for ((((&ux, &uy), &xx), &yy), &xy) in mx.iter().zip(my).zip(mxx).zip(myy).zip(mxy) {
        let vx = cov_norm * (xx - ux * ux);
        let vy = cov_norm * (yy - uy * uy);
        let vxy = cov_norm * (xy - ux * uy);
        let num = (2.0 * ux * uy + c1) * (2.0 * vxy + c2);
        let den = (ux * ux + uy * uy + c1) * (vx + vy + c2);
        sum += num / den;
    }
    Ok(sum / (ow * oh) as f64)
}
