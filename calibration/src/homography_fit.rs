//! The full homography estimate: RANSAC (optional) → DLT on inliers → Levenberg–Marquardt on the
//! reprojection error, with a residual report.
//!
//! The DLT minimises an algebraic error, which weights points unevenly under perspective; LM then
//! minimises the geometric transfer error `Σ |H·srcᵢ − dstᵢ|²` in destination pixels, which is
//! the quantity a user of the event→frame map cares about. LM runs in Hartley-normalised
//! coordinates (same minimiser, better conditioning) with the largest entry of the normalised
//! matrix held fixed to remove the scale freedom, leaving eight parameters.

use nalgebra::{DMatrix, DVector, Matrix3, Point2};

use crate::error::{CalibError, Result};
use crate::homography::{
    check_pairs, fit_dlt, singular_ratio, Homography, Normaliser, NORMALISED_SINGULAR_LIMIT,
};
use crate::lm::{minimize, LeastSquaresProblem, LmOptions, Termination};
use crate::ransac::{ransac_homography, RansacOptions};
use crate::residual::ResidualReport;

/// How to estimate a homography.
#[derive(Clone, Debug)]
pub struct HomographyOptions {
    /// Robust stage; `None` trusts every pair (plain DLT + LM).
    pub ransac: Option<RansacOptions>,
    /// Run Levenberg–Marquardt on the inliers after the DLT.
    pub refine: bool,
    /// LM settings.
    pub lm: LmOptions,
}

impl Default for HomographyOptions {
    fn default() -> Self {
        Self {
            ransac: Some(RansacOptions::default()),
            refine: true,
            lm: LmOptions {
                max_iterations: 50,
                ..LmOptions::default()
            },
        }
    }
}

/// Summary of the LM stage.
#[derive(Clone, Debug)]
pub struct RefineSummary {
    /// Inlier rms transfer error before LM (after the DLT), pixels.
    pub rms_before_px: f64,
    /// Iterations LM ran.
    pub iterations: usize,
    /// Why it stopped.
    pub termination: Termination,
}

/// A fitted homography with its evidence.
#[derive(Clone, Debug)]
pub struct HomographyEstimate {
    /// The map `src → dst`.
    pub homography: Homography,
    /// Which pairs were used (all `true` without RANSAC).
    pub inliers: Vec<bool>,
    /// Transfer residuals over the inliers (pixels, destination image).
    pub inlier_residuals: ResidualReport,
    /// Transfer residuals over all pairs, outliers included.
    pub all_residuals: ResidualReport,
    /// RANSAC samples drawn (0 without RANSAC).
    pub ransac_iterations: usize,
    /// LM summary (`None` when refinement was off).
    pub refinement: Option<RefineSummary>,
}

impl HomographyEstimate {
    /// Number of inliers.
    pub fn num_inliers(&self) -> usize {
        self.inliers.iter().filter(|&&b| b).count()
    }
}

/// LM problem: 8 free entries of the normalised homography, residuals in normalised units.
struct TransferProblem<'a> {
    src: &'a [Point2<f64>],
    dst: &'a [Point2<f64>],
    /// Index (row-major) of the entry held fixed, and its value.
    fixed: usize,
    fixed_value: f64,
}

impl TransferProblem<'_> {
    fn entries(&self, p: &DVector<f64>) -> [f64; 9] {
        let mut h = [0.0; 9];
        let mut k = 0;
        for (i, e) in h.iter_mut().enumerate() {
            if i == self.fixed {
                *e = self.fixed_value;
            } else {
                *e = p[k];
                k += 1;
            }
        }
        h
    }

    fn matrix(&self, p: &DVector<f64>) -> Matrix3<f64> {
        Matrix3::from_row_slice(&self.entries(p))
    }
}

impl LeastSquaresProblem for TransferProblem<'_> {
    fn num_residuals(&self) -> usize {
        2 * self.src.len()
    }

    fn residuals(&self, p: &DVector<f64>, out: &mut DVector<f64>) {
        let h = self.entries(p);
        for (i, (s, d)) in self.src.iter().zip(self.dst).enumerate() {
            let u = h[0] * s.x + h[1] * s.y + h[2];
            let v = h[3] * s.x + h[4] * s.y + h[5];
            let w = h[6] * s.x + h[7] * s.y + h[8];
            if w.abs() < 1e-12 {
                out[2 * i] = f64::NAN;
                out[2 * i + 1] = f64::NAN;
            } else {
                out[2 * i] = u / w - d.x;
                out[2 * i + 1] = v / w - d.y;
            }
        }
    }

    fn jacobian(&self, p: &DVector<f64>, out: &mut DMatrix<f64>) {
        let h = self.entries(p);
        for (i, s) in self.src.iter().enumerate() {
            let u = h[0] * s.x + h[1] * s.y + h[2];
            let v = h[3] * s.x + h[4] * s.y + h[5];
            let w = h[6] * s.x + h[7] * s.y + h[8];
            let iw = 1.0 / w;
            let basis = [s.x, s.y, 1.0];
            let mut full_x = [0.0; 9];
            let mut full_y = [0.0; 9];
            for k in 0..3 {
                full_x[k] = basis[k] * iw;
                full_y[3 + k] = basis[k] * iw;
                full_x[6 + k] = -u * iw * iw * basis[k];
                full_y[6 + k] = -v * iw * iw * basis[k];
            }
            let mut col = 0;
            for k in 0..9 {
                if k == self.fixed {
                    continue;
                }
                out[(2 * i, col)] = full_x[k];
                out[(2 * i + 1, col)] = full_y[k];
                col += 1;
            }
        }
    }
}

/// Refines `initial` by LM on the forward transfer error over the given pairs.
pub fn refine_homography(
    initial: &Homography,
    src: &[Point2<f64>],
    dst: &[Point2<f64>],
    options: &LmOptions,
) -> Result<(Homography, RefineSummary)> {
    check_pairs("homography refinement", src, dst)?;
    if src.len() < 4 {
        return Err(CalibError::TooFew {
            what: "homography point pairs",
            needed: 4,
            got: src.len(),
        });
    }
    let rms_before_px = initial.transfer_residuals(src, dst)?.rms;
    let ns = Normaliser::of("homography refinement (source)", src)?;
    let nd = Normaliser::of("homography refinement (destination)", dst)?;
    let s: Vec<Point2<f64>> = src.iter().map(|p| ns.apply(p)).collect();
    let d: Vec<Point2<f64>> = dst.iter().map(|p| nd.apply(p)).collect();
    let hn = nd.matrix * initial.matrix() * ns.inverse_matrix();
    let hn = hn / hn.norm();
    let row_major: Vec<f64> = hn.transpose().iter().copied().collect();
    let (fixed, fixed_value) = row_major
        .iter()
        .copied()
        .enumerate()
        .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
        .expect("nine entries");
    let problem = TransferProblem {
        src: &s,
        dst: &d,
        fixed,
        fixed_value,
    };
    let start: Vec<f64> = row_major
        .iter()
        .enumerate()
        .filter(|(i, _)| *i != fixed)
        .map(|(_, &v)| v)
        .collect();
    let report = minimize(&problem, DVector::from_vec(start), options)?;
    let refined_norm = problem.matrix(&report.params);
    let ratio = singular_ratio(&(refined_norm / refined_norm.norm()));
    if ratio.is_nan() || ratio < NORMALISED_SINGULAR_LIMIT {
        return Err(CalibError::SingularHomography {
            ratio,
            limit: NORMALISED_SINGULAR_LIMIT,
        });
    }
    let h = Homography::from_matrix(nd.inverse_matrix() * refined_norm * ns.matrix)?;
    Ok((
        h,
        RefineSummary {
            rms_before_px,
            iterations: report.iterations,
            termination: report.termination,
        },
    ))
}

fn select(points: &[Point2<f64>], keep: &[bool]) -> Vec<Point2<f64>> {
    points
        .iter()
        .zip(keep)
        .filter(|(_, &k)| k)
        .map(|(p, _)| *p)
        .collect()
}

/// Estimates the homography `src → dst`: RANSAC (if configured), DLT on the inliers, LM (if
/// configured), then residuals over inliers and over all pairs.
pub fn estimate_homography(
    src: &[Point2<f64>],
    dst: &[Point2<f64>],
    options: &HomographyOptions,
) -> Result<HomographyEstimate> {
    check_pairs("homography estimate", src, dst)?;
    let (mut h, mut inliers, ransac_iterations) = match &options.ransac {
        Some(r) => {
            let res = ransac_homography(src, dst, r)?;
            (res.homography, res.inliers, res.iterations)
        }
        None => (fit_dlt(src, dst)?, vec![true; src.len()], 0),
    };
    let mut refinement = None;
    if options.refine {
        // Refine, then re-check the inlier set once under the better model.
        for _ in 0..2 {
            let s = select(src, &inliers);
            let d = select(dst, &inliers);
            let (refined, summary) = refine_homography(&h, &s, &d, &options.lm)?;
            h = refined;
            refinement = Some(summary);
            let Some(r) = &options.ransac else { break };
            let all = h.transfer_residuals(src, dst)?;
            let next: Vec<bool> = all.per_point.iter().map(|&e| e < r.threshold_px).collect();
            if next == inliers || next.iter().filter(|&&b| b).count() < 4 {
                break;
            }
            inliers = next;
        }
    }
    let all_residuals = h.transfer_residuals(src, dst)?;
    let inlier_residuals = ResidualReport::from_distances(
        all_residuals
            .per_point
            .iter()
            .zip(&inliers)
            .filter(|(_, &k)| k)
            .map(|(&e, _)| e)
            .collect(),
    );
    Ok(HomographyEstimate {
        homography: h,
        inliers,
        inlier_residuals,
        all_residuals,
        ransac_iterations,
        refinement,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    fn truth() -> Homography {
        Homography::from_matrix(Matrix3::new(
            1.05, 0.08, 12.0, -0.03, 0.97, 7.5, 1.5e-4, -0.8e-4, 1.0,
        ))
        .unwrap()
    }

    fn noisy_pairs(sigma: f64, seed: u64) -> (Vec<Point2<f64>>, Vec<Point2<f64>>) {
        let h = truth();
        let mut rng = SplitMix64::new(seed);
        let mut src = Vec::new();
        let mut dst = Vec::new();
        for j in 0..8 {
            for i in 0..10 {
                let p = Point2::new(20.0 + 30.0 * i as f64, 15.0 + 28.0 * j as f64);
                let q = h.map(p).unwrap();
                // Box–Muller normal noise.
                let (u1, u2) = (rng.next_f64().max(1e-12), rng.next_f64());
                let r = (-2.0 * u1.ln()).sqrt();
                let t = std::f64::consts::TAU * u2;
                src.push(p);
                dst.push(Point2::new(
                    q.x + sigma * r * t.cos(),
                    q.y + sigma * r * t.sin(),
                ));
            }
        }
        (src, dst)
    }

    #[test]
    fn lm_does_not_worsen_and_reaches_noise_floor() {
        let (src, dst) = noisy_pairs(0.5, 3);
        let est = estimate_homography(&src, &dst, &HomographyOptions::default()).unwrap();
        let summary = est.refinement.as_ref().unwrap();
        assert!(est.inlier_residuals.rms <= summary.rms_before_px + 1e-12);
        // The rms of 2-D noise with σ = 0.5 is about 0.7 px; the fit absorbs a little of it.
        assert!(est.inlier_residuals.rms < 0.8, "{:?}", est.inlier_residuals);
        assert_eq!(est.num_inliers(), src.len());
    }

    #[test]
    fn lm_improves_a_perturbed_start() {
        let (src, dst) = noisy_pairs(0.0, 1);
        let mut m = *truth().matrix();
        m[(0, 2)] += 3.0;
        m[(2, 0)] += 1e-4;
        let start = Homography::from_matrix(m).unwrap();
        let (h, _) = refine_homography(&start, &src, &dst, &LmOptions::default()).unwrap();
        let rep = h.transfer_residuals(&src, &dst).unwrap();
        assert!(rep.max < 1e-8, "{rep:?}");
    }

    #[test]
    fn without_ransac_every_pair_is_used() {
        let (src, dst) = noisy_pairs(0.1, 9);
        let opts = HomographyOptions {
            ransac: None,
            ..HomographyOptions::default()
        };
        let est = estimate_homography(&src, &dst, &opts).unwrap();
        assert!(est.inliers.iter().all(|&b| b));
        assert_eq!(est.ransac_iterations, 0);
    }
}
