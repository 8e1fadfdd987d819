//! Residual statistics shared by every fit in the crate.
//!
//! Homographies, board checks and camera calibration all end in a list of per-point pixel
//! distances; one report type means one way of reading them (and one definition of "rms").

use nalgebra::Point2;

/// Per-point Euclidean residuals in pixels with their summary.
///
/// `rms` is `sqrt(Σ dᵢ² / n)` over the points, with `dᵢ` the Euclidean distance between the
/// predicted and the measured point. That is the number OpenCV's `calibrateCamera` returns as its
/// reprojection error.
#[derive(Clone, Debug, PartialEq)]
pub struct ResidualReport {
    /// Distance of each point, in the caller's order.
    pub per_point: Vec<f64>,
    /// Root mean square of `per_point`.
    pub rms: f64,
    /// Mean of `per_point`.
    pub mean: f64,
    /// Largest entry of `per_point`.
    pub max: f64,
    /// Index of the largest entry.
    pub worst: usize,
}

impl ResidualReport {
    /// Summarises a list of distances. An empty list gives zeros.
    pub fn from_distances(per_point: Vec<f64>) -> Self {
        let n = per_point.len();
        if n == 0 {
            return Self {
                per_point,
                rms: 0.0,
                mean: 0.0,
                max: 0.0,
                worst: 0,
            };
        }
        let mut sum = 0.0;
        let mut sum_sq = 0.0;
        let mut max = f64::NEG_INFINITY;
        let mut worst = 0;
        for (i, &d) in per_point.iter().enumerate() {
            sum += d;
            sum_sq += d * d;
            if d > max {
                max = d;
                worst = i;
            }
        }
        Self {
            rms: (sum_sq / n as f64).sqrt(),
            mean: sum / n as f64,
            max,
            worst,
            per_point,
        }
    }

    /// Distances between paired predictions and measurements.
    pub fn between(predicted: &[Point2<f64>], measured: &[Point2<f64>]) -> Self {
        Self::from_distances(
            predicted
                .iter()
                .zip(measured)
                .map(|(p, m)| (p - m).norm())
                .collect(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn summary_of_three_distances() {
        let r = ResidualReport::from_distances(vec![3.0, 4.0, 0.0]);
        assert!((r.rms - (25.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert!((r.mean - 7.0 / 3.0).abs() < 1e-12);
        assert_eq!(r.max, 4.0);
        assert_eq!(r.worst, 1);
    }

    #[test]
    fn empty_report_is_zero() {
        let r = ResidualReport::from_distances(Vec::new());
        assert_eq!((r.rms, r.max), (0.0, 0.0));
    }
}
