//! Image-quality metrics for RS correction, defined exactly as scikit-image defines them, so
//! numbers are comparable with the peers' evaluation scripts (`docs/correction.md` says which).
//!
//! Inputs are [`FloatImage`]s holding values in `[0, data_range]` (usually the display-encoded
//! RGB values of the stored PNGs, clamped to [0, 1]: [`for_metrics`]); all arithmetic is f64.
//! - [`psnr`]: `10·log10(R² / MSE)`, MSE over all pixels and channels.
//! - [`ssim`]: Wang et al. 2004 per channel, averaged; [`SsimWindow::Gaussian`] (σ 1.5, 11 taps,
//!   population covariance — skimage `gaussian_weights=True, use_sample_covariance=False`) or
//!   [`SsimWindow::Uniform7`] (skimage's default 7×7 uniform window, sample covariance).
//! - [`Evaluation`]: per-image rows and their means.
mod psnr;
mod ssim;
mod summary;

pub use psnr::psnr;
pub use ssim::{ssim, ssim_plane, SsimWindow};
pub use summary::{Evaluation, ImageScores};

use crate::image::{FloatImage, Transfer};

/// Two images that cannot be compared.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MetricError {
    #[error("images differ in size: {a:?} vs {b:?} (width, height, channels)")]
    Size {
        a: (usize, usize, usize),
        b: (usize, usize, usize),
    },
    #[error("{which} image has a non-finite value {value} at ({x}, {y}) channel {c}")]
    NonFinite {
        which: &'static str,
        x: usize,
        y: usize,
        c: usize,
        value: f32,
    },
    #[error("data_range {0} must be positive and finite")]
    DataRange(f64),
    #[error("SSIM with a {window}×{window} window needs images at least that large, got {width}x{height}")]
    TooSmall {
        window: usize,
        width: usize,
        height: usize,
    },
}

/// A linear image as the metrics see it: encoded with `transfer` (what the stored files hold)
/// and clamped to [0, 1], as EvUnroll's evaluation clamps its outputs.
pub fn for_metrics(img: &FloatImage, transfer: Transfer) -> FloatImage {
    img.map(|v| transfer.from_linear(v).clamp(0.0, 1.0))
}

fn check_pair(a: &FloatImage, b: &FloatImage, data_range: f64) -> Result<(), MetricError> {
    if a.dims() != b.dims() {
        return Err(MetricError::Size {
            a: a.dims(),
            b: b.dims(),
        });
    }
    if !(data_range > 0.0 && data_range.is_finite()) {
        return Err(MetricError::DataRange(data_range));
    }
    for (which, img) in [("first", a), ("second", b)] {
        if let Some((x, y, c, value)) = img.first_non_finite() {
            return Err(MetricError::NonFinite {
                which,
                x,
                y,
                c,
                value,
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests;
