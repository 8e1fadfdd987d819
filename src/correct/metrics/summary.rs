//! Per-image scores and their means.
use serde::Serialize;

use super::{psnr, ssim, MetricError, SsimWindow};
use crate::image::FloatImage;

/// The scores of one output against its ground truth.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ImageScores {
    pub name: String,
    pub psnr_db: f64,
    /// Gaussian window, σ 1.5, population covariance.
    pub ssim: f64,
    /// skimage's default (7×7 uniform, sample covariance), for comparison with EvUnroll.
    pub ssim_uniform7: f64,
}

impl ImageScores {
    /// Scores `output` against `truth`, both already in metric space ([`super::for_metrics`]).
    pub fn compute(
        name: impl Into<String>,
        output: &FloatImage,
        truth: &FloatImage,
        data_range: f64,
    ) -> Result<Self, MetricError> {
        Ok(Self {
            name: name.into(),
            psnr_db: psnr(output, truth, data_range)?,
            ssim: ssim(output, truth, data_range, SsimWindow::GAUSSIAN)?,
            ssim_uniform7: ssim(output, truth, data_range, SsimWindow::Uniform7)?,
        })
    }
}

/// Scores of a set of images and their means.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Evaluation {
    pub images: Vec<ImageScores>,
}

impl Evaluation {
    pub fn push(&mut self, scores: ImageScores) {
        self.images.push(scores);
    }

    /// Mean PSNR over images. An identical pair scores +∞ and makes the mean +∞, which is the
    /// honest answer; callers that want a finite figure cap PSNR themselves.
    pub fn mean_psnr_db(&self) -> Option<f64> {
        self.mean(|s| s.psnr_db)
    }
    pub fn mean_ssim(&self) -> Option<f64> {
        self.mean(|s| s.ssim)
    }
    pub fn mean_ssim_uniform7(&self) -> Option<f64> {
        self.mean(|s| s.ssim_uniform7)
    }

    fn mean(&self, f: impl Fn(&ImageScores) -> f64) -> Option<f64> {
        (!self.images.is_empty())
            .then(|| self.images.iter().map(f).sum::<f64>() / self.images.len() as f64)
    }
}
