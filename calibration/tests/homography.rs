//! Homography estimation on synthetic correspondences: exact recovery, noise, outliers, and
//! the degenerate inputs that must fail with a clear error instead of a NaN.

use crate::common::Rng;
use evshutter_calibration::{
    estimate_homography, fit_dlt, ransac_homography, CalibError, Homography, HomographyOptions,
    RansacOptions,
};
use nalgebra::{Matrix3, Point2};

/// An event-to-frame-like map: slight scale, rotation, shear and perspective.
fn truth() -> Homography {
    Homography::from_matrix(Matrix3::new(
        1.82, 0.07, 45.0, -0.05, 1.79, 30.0, 6e-5, -4e-5, 1.0,
    ))
    .unwrap()
}

/// Points spread over a 346×260 event sensor.
fn sensor_points() -> Vec<Point2<f64>> {
    let mut v = Vec::new();
    for j in 0..7 {
        for i in 0..10 {
            v.push(Point2::new(15.0 + 35.0 * i as f64, 10.0 + 40.0 * j as f64));
        }
    }
    v
}

/// Largest distance between `h` and the true map over a dense grid of the sensor.
fn max_mapping_error(h: &Homography) -> f64 {
    let t = truth();
    let mut worst: f64 = 0.0;
    for y in (0..260).step_by(5) {
        for x in (0..346).step_by(5) {
            let p = Point2::new(x as f64, y as f64);
            worst = worst.max((h.map(p).unwrap() - t.map(p).unwrap()).norm());
        }
    }
    worst
}

#[test]
fn exact_correspondences_are_recovered_to_a_tenth_of_a_pixel() {
    let src = sensor_points();
    let dst = truth().map_points(&src).unwrap();
    let est = estimate_homography(&src, &dst, &HomographyOptions::default()).unwrap();
    let err = max_mapping_error(&est.homography);
    println!(
        "noise-free: max mapping error {err:.2e} px, rms {:.2e} px",
        est.inlier_residuals.rms
    );
    assert!(err < 0.1, "max mapping error {err}");
    assert!(
        err < 1e-6,
        "noise-free data should be recovered essentially exactly: {err}"
    );
    // The inverse maps frame pixels back onto the sensor.
    let back = est.homography.map_points_inverse(&dst).unwrap();
    for (b, s) in back.iter().zip(&src) {
        assert!((b - s).norm() < 1e-6);
    }
}

#[test]
fn noisy_correspondences_with_twenty_percent_outliers() {
    let src = sensor_points();
    let clean = truth().map_points(&src).unwrap();
    let mut rng = Rng::new(42);
    let sigma = 0.3;
    let mut dst: Vec<Point2<f64>> = clean
        .iter()
        .map(|p| Point2::new(p.x + sigma * rng.normal(), p.y + sigma * rng.normal()))
        .collect();
    // Every fifth pair (20 %) becomes a gross outlier, 10–60 px off in a random direction.
    let outliers: Vec<usize> = (0..src.len()).filter(|i| i % 5 == 2).collect();
    for &i in &outliers {
        let angle = std::f64::consts::TAU * rng.unit();
        let dist = 10.0 + 50.0 * rng.unit();
        dst[i].x += dist * angle.cos();
        dst[i].y += dist * angle.sin();
    }
    let est = estimate_homography(&src, &dst, &HomographyOptions::default()).unwrap();
    for (i, &inlier) in est.inliers.iter().enumerate() {
        assert_eq!(inlier, !outliers.contains(&i), "pair {i}");
    }
    let err = max_mapping_error(&est.homography);
    let summary = est.refinement.as_ref().unwrap();
    println!(
        "σ = {sigma} px, {} outliers of {}: {} inliers, rms {:.3} px (DLT {:.3}), max {:.3} px, \
         max mapping error over the sensor {err:.3} px, {} RANSAC samples",
        outliers.len(),
        src.len(),
        est.num_inliers(),
        est.inlier_residuals.rms,
        summary.rms_before_px,
        est.inlier_residuals.max,
        est.ransac_iterations
    );
    assert!(est.inlier_residuals.rms < 0.5);
    assert!(err < 0.3, "mapping error {err}");

    // Without noise the outliers alone must not cost accuracy.
    let mut dst_exact = clean.clone();
    for &i in &outliers {
        dst_exact[i].y += 30.0;
    }
    let est = estimate_homography(&src, &dst_exact, &HomographyOptions::default()).unwrap();
    assert_eq!(est.num_inliers(), src.len() - outliers.len());
    let err = max_mapping_error(&est.homography);
    println!("noise-free with 20 % outliers: max mapping error {err:.2e} px");
    assert!(err < 0.1);
}

#[test]
fn plain_least_squares_is_dragged_by_outliers_ransac_is_not() {
    let src = sensor_points();
    let mut dst = truth().map_points(&src).unwrap();
    for p in dst.iter_mut().step_by(5) {
        p.x += 40.0;
    }
    let dlt = fit_dlt(&src, &dst).unwrap();
    let robust = ransac_homography(&src, &dst, &RansacOptions::default()).unwrap();
    let (e_dlt, e_robust) = (
        max_mapping_error(&dlt),
        max_mapping_error(&robust.homography),
    );
    println!("with outliers: DLT error {e_dlt:.2} px, RANSAC error {e_robust:.2e} px");
    assert!(e_dlt > 1.0);
    assert!(e_robust < 0.1);
}

#[test]
fn fewer_than_four_points_is_a_clear_error() {
    let src = &sensor_points()[..3];
    let dst = truth().map_points(src).unwrap();
    for err in [
        fit_dlt(src, &dst).unwrap_err(),
        ransac_homography(src, &dst, &RansacOptions::default()).unwrap_err(),
        estimate_homography(src, &dst, &HomographyOptions::default()).unwrap_err(),
    ] {
        println!("3 points: {err}");
        assert!(
            matches!(
                err,
                CalibError::TooFew {
                    needed: 4,
                    got: 3,
                    ..
                }
            ),
            "{err}"
        );
    }
}

#[test]
fn collinear_and_coincident_points_are_degenerate() {
    let line: Vec<Point2<f64>> = (0..20)
        .map(|i| Point2::new(10.0 + 5.0 * i as f64, 20.0 + 3.0 * i as f64))
        .collect();
    let dst = truth().map_points(&line).unwrap();
    for err in [
        fit_dlt(&line, &dst).unwrap_err(),
        estimate_homography(&line, &dst, &HomographyOptions::default()).unwrap_err(),
    ] {
        println!("collinear: {err}");
        assert!(matches!(err, CalibError::Degenerate { .. }), "{err}");
    }
    let same = vec![Point2::new(5.0, 5.0); 8];
    let err = fit_dlt(&same, &sensor_points()[..8]).unwrap_err();
    println!("coincident: {err}");
    assert!(matches!(err, CalibError::Degenerate { .. }), "{err}");
}

#[test]
fn non_finite_and_mismatched_input_is_refused() {
    let src = sensor_points();
    let mut dst = truth().map_points(&src).unwrap();
    dst[7].x = f64::INFINITY;
    let err = estimate_homography(&src, &dst, &HomographyOptions::default()).unwrap_err();
    assert!(
        matches!(err, CalibError::NonFinite { index: 7, .. }),
        "{err}"
    );
    let err = fit_dlt(&src, &dst[..10]).unwrap_err();
    assert!(matches!(err, CalibError::LengthMismatch { .. }), "{err}");
}

#[test]
fn singular_or_infinite_maps_give_errors_not_nan() {
    // A rank-2 matrix collapses the plane onto a line.
    let err = Homography::from_matrix(Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0))
        .unwrap_err();
    assert!(
        matches!(err, CalibError::SingularHomography { .. }),
        "{err}"
    );
    let h = Homography::from_matrix(Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.01, 0.0, 1.0))
        .unwrap();
    let err = h.map(Point2::new(-100.0, 4.0)).unwrap_err();
    assert!(matches!(err, CalibError::PointAtInfinity { .. }), "{err}");
}

#[test]
fn ransac_is_deterministic() {
    let src = sensor_points();
    let mut dst = truth().map_points(&src).unwrap();
    let mut rng = Rng::new(5);
    for p in dst.iter_mut() {
        p.x += 0.5 * rng.normal();
    }
    for p in dst.iter_mut().step_by(4) {
        p.y -= 25.0;
    }
    let a = estimate_homography(&src, &dst, &HomographyOptions::default()).unwrap();
    let b = estimate_homography(&src, &dst, &HomographyOptions::default()).unwrap();
    assert_eq!(a.homography, b.homography);
    assert_eq!(a.inliers, b.inliers);
}
