//! RANSAC for homographies, with a fixed-seed generator so that every run gives the same answer.
//!
//! Corner detectors occasionally label a corner one square off, and event-derived images give
//! noisier corners still; a single such outlier drags a least-squares DLT by pixels. RANSAC draws
//! minimal 4-point samples, keeps the model with the lowest truncated (MSAC) cost, and then refits
//! on its inliers until the inlier set stops changing. Reproducibility matters more than speed
//! here (calibration results get committed and compared), hence the seeded SplitMix64 generator
//! (`rng.rs`) instead of an OS-seeded one.

use nalgebra::Point2;

use crate::error::{CalibError, Result};
use crate::homography::{
    apply, check_not_collinear, check_pairs, dlt_normalised, fit_dlt, Homography, Normaliser,
};
use crate::rng::SplitMix64;

/// RANSAC settings.
#[derive(Clone, Debug)]
pub struct RansacOptions {
    /// A pair is an inlier when `|H·src − dst|` is below this many destination pixels.
    pub threshold_px: f64,
    /// Upper bound on minimal samples drawn.
    pub max_iterations: usize,
    /// Stop sampling once a model is this likely to have been found (adaptive count).
    pub confidence: f64,
    /// The result must have at least this many inliers (never fewer than 4).
    pub min_inliers: usize,
    /// Seed of the sample generator.
    pub seed: u64,
}

impl Default for RansacOptions {
    fn default() -> Self {
        Self {
            threshold_px: 2.0,
            max_iterations: 2000,
            confidence: 0.999,
            min_inliers: 8,
            seed: 0x5eed_cab1_b4a7_e001,
        }
    }
}

/// The consensus found by [`ransac_homography`].
#[derive(Clone, Debug)]
pub struct RansacResult {
    /// DLT homography refitted on all inliers.
    pub homography: Homography,
    /// `inliers[i]` tells whether pair `i` agrees with the model.
    pub inliers: Vec<bool>,
    /// Number of `true` entries in `inliers`.
    pub num_inliers: usize,
    /// Minimal samples drawn.
    pub iterations: usize,
}

/// Twice the signed area of a triangle, relative to its squared longest side: zero when the
/// three points are collinear, whatever their scale.
fn triangle_flatness(a: &Point2<f64>, b: &Point2<f64>, c: &Point2<f64>) -> f64 {
    let ab = b - a;
    let ac = c - a;
    let bc = c - b;
    let longest = ab
        .norm_squared()
        .max(ac.norm_squared())
        .max(bc.norm_squared());
    if longest == 0.0 {
        return 0.0;
    }
    (ab.x * ac.y - ab.y * ac.x).abs() / longest
}

/// True when any three of four (normalised) points are nearly collinear: such samples give
/// degenerate homographies and are skipped rather than scored.
fn sample_is_degenerate(p: &[Point2<f64>; 4]) -> bool {
    const FLAT: f64 = 1e-3;
    let triples = [(0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3)];
    triples
        .iter()
        .any(|&(i, j, k)| triangle_flatness(&p[i], &p[j], &p[k]) < FLAT)
}

/// Squared transfer errors of all pairs under `h` (infinite where a point maps to infinity).
fn squared_errors(h: &Homography, src: &[Point2<f64>], dst: &[Point2<f64>], out: &mut [f64]) {
    for (i, (s, d)) in src.iter().zip(dst).enumerate() {
        out[i] = match apply(h.matrix(), *s, i) {
            Ok(p) => (p - d).norm_squared(),
            Err(_) => f64::INFINITY,
        };
    }
}

/// Number of samples needed to draw one all-inlier sample with `confidence`, given the current
/// inlier fraction.
fn needed_iterations(inlier_fraction: f64, confidence: f64, cap: usize) -> usize {
    let all_good = inlier_fraction.powi(4);
    if all_good >= 1.0 - 1e-12 {
        return 1;
    }
    if all_good <= 0.0 {
        return cap;
    }
    let k = (1.0 - confidence).ln() / (1.0 - all_good).ln();
    if k.is_finite() {
        (k.ceil() as usize).clamp(1, cap)
    } else {
        cap
    }
}

/// Robust homography `src → dst`.
///
/// Fails with [`CalibError::TooFew`] for fewer than four pairs, [`CalibError::Degenerate`] when
/// the whole set is collinear or coincident, and [`CalibError::RansacFailed`] when no model
/// gathers `min_inliers` inliers.
pub fn ransac_homography(
    src: &[Point2<f64>],
    dst: &[Point2<f64>],
    options: &RansacOptions,
) -> Result<RansacResult> {
    check_pairs("RANSAC homography", src, dst)?;
    let n = src.len();
    if n < 4 {
        return Err(CalibError::TooFew {
            what: "homography point pairs",
            needed: 4,
            got: n,
        });
    }
    if !(options.threshold_px > 0.0 && options.threshold_px.is_finite()) {
        return Err(CalibError::NonFinite {
            what: "RANSAC threshold",
            index: 0,
            value: options.threshold_px,
        });
    }
    let needed = options.min_inliers.max(4).min(n);
    // Fail early, with the DLT's message, when the whole set cannot fix a homography at all.
    let ns = Normaliser::of("RANSAC homography (source)", src)?;
    let nd = Normaliser::of("RANSAC homography (destination)", dst)?;
    let s: Vec<Point2<f64>> = src.iter().map(|p| ns.apply(p)).collect();
    let d: Vec<Point2<f64>> = dst.iter().map(|p| nd.apply(p)).collect();
    check_not_collinear("RANSAC homography", "source", &s)?;
    check_not_collinear("RANSAC homography", "destination", &d)?;

    let t2 = options.threshold_px * options.threshold_px;
    let mut rng = SplitMix64::new(options.seed);
    let mut errors = vec![0.0; n];
    let mut best: Option<(f64, usize, Homography)> = None;
    let mut budget = options.max_iterations.max(1);
    let mut iterations = 0;
    while iterations < budget {
        iterations += 1;
        let mut idx = [0usize; 4];
        let mut k = 0;
        while k < 4 {
            let c = rng.below(n);
            if !idx[..k].contains(&c) {
                idx[k] = c;
                k += 1;
            }
        }
        let sample_s = idx.map(|i| s[i]);
        let sample_d = idx.map(|i| d[i]);
        if sample_is_degenerate(&sample_s) || sample_is_degenerate(&sample_d) {
            continue;
        }
        let Ok(h_norm) = dlt_normalised(&sample_s, &sample_d) else {
            continue;
        };
        let Ok(h) = Homography::from_matrix(nd.inverse_matrix() * h_norm * ns.matrix) else {
            continue;
        };
        squared_errors(&h, src, dst, &mut errors);
        let mut cost = 0.0;
        let mut count = 0;
        for &e in &errors {
            if e < t2 {
                cost += e;
                count += 1;
            } else {
                cost += t2;
            }
        }
        if best.as_ref().is_none_or(|(c, _, _)| cost < *c) {
            best = Some((cost, count, h));
            budget = needed_iterations(count as f64 / n as f64, options.confidence, budget);
        }
    }

    let Some((_, _, mut h)) = best else {
        return Err(CalibError::RansacFailed {
            inliers: 0,
            total: n,
            needed,
            threshold_px: options.threshold_px,
        });
    };
    // Refit on the inliers until the set is stable (a few rounds at most).
    let mut inliers = vec![false; n];
    for _ in 0..5 {
        squared_errors(&h, src, dst, &mut errors);
        let next: Vec<bool> = errors.iter().map(|&e| e < t2).collect();
        let count = next.iter().filter(|&&b| b).count();
        if next == inliers || count < 4 {
            inliers = next;
            break;
        }
        inliers = next;
        let (is, id): (Vec<_>, Vec<_>) = src
            .iter()
            .zip(dst)
            .zip(&inliers)
            .filter(|(_, &keep)| keep)
            .map(|((a, b), _)| (*a, *b))
            .unzip();
        match fit_dlt(&is, &id) {
            Ok(refit) => h = refit,
            Err(_) => break,
        }
    }
    let num_inliers = inliers.iter().filter(|&&b| b).count();
    if num_inliers < needed {
        return Err(CalibError::RansacFailed {
            inliers: num_inliers,
            total: n,
            needed,
            threshold_px: options.threshold_px,
        });
    }
    Ok(RansacResult {
        homography: h,
        inliers,
        num_inliers,
        iterations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix3;

    #[test]
    fn generator_is_deterministic_and_in_range() {
        let mut a = SplitMix64::new(7);
        let mut b = SplitMix64::new(7);
        for _ in 0..100 {
            let x = a.below(13);
            assert_eq!(x, b.below(13));
            assert!(x < 13);
            let u = a.next_f64();
            assert_eq!(u, b.next_f64());
            assert!((0.0..1.0).contains(&u));
        }
    }

    /// The same stream as `evshutter_rig::rng` (whose test pins the same reference values).
    #[test]
    fn generator_golden_values() {
        let mut r = SplitMix64::new(1_234_567);
        assert_eq!(r.next_u64(), 6_457_827_717_110_365_317);
        assert_eq!(r.next_u64(), 3_203_168_211_198_807_973);
        assert_eq!(SplitMix64::new(0).next_u64(), 0xE220_A839_7B1D_CDAF);
    }

    #[test]
    fn iteration_count_shrinks_with_inlier_fraction() {
        assert_eq!(needed_iterations(1.0, 0.999, 1000), 1);
        let half = needed_iterations(0.5, 0.999, 10_000);
        let most = needed_iterations(0.9, 0.999, 10_000);
        assert!(most < half, "{most} {half}");
        assert_eq!(needed_iterations(0.0, 0.999, 500), 500);
    }

    #[test]
    fn outliers_are_flagged() {
        let h = Homography::from_matrix(Matrix3::new(
            0.9, -0.1, 20.0, 0.05, 1.1, -10.0, 1e-4, 2e-4, 1.0,
        ))
        .unwrap();
        let mut src = Vec::new();
        for j in 0..6 {
            for i in 0..9 {
                src.push(Point2::new(30.0 * i as f64, 30.0 * j as f64));
            }
        }
        let mut dst = h.map_points(&src).unwrap();
        for k in (0..dst.len()).step_by(5) {
            dst[k].x += 25.0 + k as f64;
        }
        let res = ransac_homography(&src, &dst, &RansacOptions::default()).unwrap();
        for (k, &inl) in res.inliers.iter().enumerate() {
            assert_eq!(inl, k % 5 != 0, "pair {k}");
        }
        let clean: Vec<_> = (0..src.len()).filter(|k| k % 5 != 0).collect();
        for k in clean {
            let p = res.homography.map(src[k]).unwrap();
            assert!((p - dst[k]).norm() < 1e-6);
        }
    }

    #[test]
    fn same_seed_same_answer() {
        let src: Vec<_> = (0..30)
            .map(|i| Point2::new((i % 6) as f64 * 10.0, (i / 6) as f64 * 12.0))
            .collect();
        let mut dst = src.clone();
        dst[4].x += 40.0;
        let a = ransac_homography(&src, &dst, &RansacOptions::default()).unwrap();
        let b = ransac_homography(&src, &dst, &RansacOptions::default()).unwrap();
        assert_eq!(a.inliers, b.inliers);
        assert_eq!(a.homography, b.homography);
    }
}
