//! Golden tests on OpenCV's stereo chessboard samples (`shared/data/calibration/
//! opencv_stereo_chessboard`): detection on all 26 images, left-camera intrinsics against
//! OpenCV's own result (`left_intrinsics.yml`), and left→right board homographies.
//!
//! Print everything with
//! `cargo test -p evshutter-calibration --test main opencv_stereo -- --nocapture --test-threads 1`.

use crate::common;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::time::Instant;

use evshutter_calibration::{
    board_pair_homography, calibrate_camera, detect_chessboard_file, BoardDetection, BoardSpec,
    CalibError, CalibrationOptions, CameraCalibration, DetectorOptions, HomographyOptions,
    PlanarView, RansacOptions, SubpixelOptions,
};

/// The 13 views of each camera (there is no view 10).
const VIEWS: [u32; 13] = [1, 2, 3, 4, 5, 6, 7, 8, 9, 11, 12, 13, 14];

/// OpenCV 4.6's result for the left camera, `left_intrinsics.yml` (fixed aspect ratio).
const CV_FX: f64 = 535.915_733_961_632;
const CV_CX: f64 = 342.283_154_733_083_7;
const CV_CY: f64 = 235.570_829_097_881_7;
const CV_DIST: [f64; 5] = [
    -0.266_372_609_096_606_8,
    -0.038_588_898_922_304_65,
    0.001_783_194_704_285_296,
    -0.000_281_221_004_411_154_7,
    0.238_391_530_808_784_9,
];
const CV_RMS: f64 = 0.392_590_989_755_813_6;

fn board() -> BoardSpec {
    BoardSpec::new(9, 6, 0.025).unwrap()
}

fn image_dir(test: &str) -> Option<PathBuf> {
    common::data_dir(test).map(|d| d.join("calibration/opencv_stereo_chessboard"))
}

type Detections = Vec<(String, Result<BoardDetection, CalibError>)>;

/// Detects the board in every image of one camera once per test binary.
fn detections(dir: &Path, side: &'static str) -> &'static Detections {
    static LEFT: OnceLock<Detections> = OnceLock::new();
    static RIGHT: OnceLock<Detections> = OnceLock::new();
    let cell = if side == "left" { &LEFT } else { &RIGHT };
    cell.get_or_init(|| {
        let start = Instant::now();
        let out: Detections = VIEWS
            .iter()
            .map(|i| {
                let name = format!("{side}{i:02}.jpg");
                let det = detect_chessboard_file(&dir.join(&name), &board(), &Default::default());
                (name, det)
            })
            .collect();
        println!(
            "{side}: detected {} of {} boards in {:.2?}",
            out.iter().filter(|(_, d)| d.is_ok()).count(),
            out.len(),
            start.elapsed()
        );
        out
    })
}

fn views_of(dets: &[&BoardDetection]) -> Vec<PlanarView> {
    dets.iter()
        .map(|d| PlanarView {
            object: board().plane_points(),
            image: d.corners.clone(),
        })
        .collect()
}

fn print_calibration(label: &str, cal: &CameraCalibration) {
    let k = &cal.camera.matrix;
    let d = cal.camera.distortion;
    println!(
        "{label}: fx = fy = {:.3} ± {:.3} ({:+.2} % vs OpenCV {CV_FX:.3}), cx {:.3} (OpenCV \
         {CV_CX:.3}), cy {:.3} (OpenCV {CV_CY:.3})",
        k.fx,
        cal.std_dev.map_or(f64::NAN, |sd| sd.matrix.fx),
        100.0 * (k.fx - CV_FX) / CV_FX,
        k.cx,
        k.cy
    );
    println!(
        "{label}: k1 {:.5} k2 {:.5} p1 {:.5} p2 {:.5} k3 {:.5} (OpenCV {:.5} {:.5} {:.5} {:.5} \
         {:.5})",
        d.k1, d.k2, d.p1, d.p2, d.k3, CV_DIST[0], CV_DIST[1], CV_DIST[2], CV_DIST[3], CV_DIST[4]
    );
    let per_view: Vec<String> = cal
        .per_view_rms_px
        .iter()
        .map(|v| format!("{v:.3}"))
        .collect();
    println!(
        "{label}: rms reprojection error over all {} corners {:.4} px (OpenCV {CV_RMS:.4}), \
         max {:.3} px; per view [{}]; start {:?} fx {:.1}; {} LM iterations",
        cal.residuals.per_point.len(),
        cal.rms_px,
        cal.residuals.max,
        per_view.join(", "),
        cal.init_method,
        cal.initial.fx,
        cal.iterations
    );
}

fn fixed_aspect() -> CalibrationOptions {
    CalibrationOptions {
        fix_aspect_ratio: true,
        ..CalibrationOptions::default()
    }
}

#[test]
fn all_left_views_are_found_with_54_corners() {
    let Some(dir) = image_dir("all_left_views_are_found_with_54_corners") else {
        return;
    };
    for (name, det) in detections(&dir, "left") {
        match det {
            Ok(d) => {
                println!(
                    "{name}: {} corners ({} labelled, filled {:?}, unrefined {:?}), order {:?}, \
                     local fit max {:.3} px, board homography rms {:.3} / max {:.3} px",
                    d.corners.len(),
                    d.labelled,
                    d.filled,
                    d.unrefined,
                    d.order,
                    d.local_fit.max,
                    d.board_fit.rms,
                    d.board_fit.max
                );
                assert_eq!(d.corners.len(), 54, "{name}");
                assert!(d.local_fit.max < 1.0, "{name}");
            }
            Err(e) => panic!("{name}: {e}"),
        }
    }
}

#[test]
fn right_views_are_reported() {
    let Some(dir) = image_dir("right_views_are_reported") else {
        return;
    };
    let dets = detections(&dir, "right");
    for (name, det) in dets {
        match det {
            Ok(d) => println!(
                "{name}: {} corners (filled {:?}, unrefined {:?}), order {:?}, local fit max \
                 {:.3} px",
                d.corners.len(),
                d.filled,
                d.unrefined,
                d.order,
                d.local_fit.max
            ),
            Err(e) => println!("{name}: not used: {e}"),
        }
    }
    let found = dets.iter().filter(|(_, d)| d.is_ok()).count();
    println!("right views found: {found} of {}", dets.len());
    assert_eq!(
        found,
        dets.len(),
        "every right view is found (with the 13 left ones: all 26)"
    );
    let ok: Vec<&BoardDetection> = dets.iter().filter_map(|(_, d)| d.as_ref().ok()).collect();
    let cal = calibrate_camera(&views_of(&ok), (640, 480), &fixed_aspect()).unwrap();
    let (k, d) = (cal.camera.matrix, cal.camera.distortion);
    println!(
        "right camera ({found} views): fx = fy = {:.3}, cx {:.3}, cy {:.3}, k1 {:.5} k2 {:.5} p1 \
         {:.5} p2 {:.5} k3 {:.5}, rms {:.4} px",
        k.fx, k.cx, k.cy, d.k1, d.k2, d.p1, d.p2, d.k3, cal.rms_px
    );
    assert!(cal.rms_px <= 0.45, "rms {}", cal.rms_px);
}

#[test]
fn left_intrinsics_agree_with_opencv() {
    let Some(dir) = image_dir("left_intrinsics_agree_with_opencv") else {
        return;
    };
    let dets: Vec<&BoardDetection> = detections(&dir, "left")
        .iter()
        .map(|(_, d)| d.as_ref().unwrap())
        .collect();
    let start = Instant::now();
    let cal = calibrate_camera(&views_of(&dets), (640, 480), &fixed_aspect()).unwrap();
    println!(
        "calibration of {} views in {:.2?}",
        dets.len(),
        start.elapsed()
    );
    print_calibration("default corners", &cal);
    assert_eq!(cal.camera.matrix.fx, cal.camera.matrix.fy);
    assert!(cal.rms_px <= 0.45, "rms {}", cal.rms_px);
    // Our corners fit a camera model better than OpenCV's (0.18 against 0.39 px); the flat
    // cost valley lets fx settle 0.6 % lower than OpenCV's (see the OpenCV-compatible test).
    assert!((cal.camera.matrix.fx - CV_FX).abs() / CV_FX < 0.01);
    assert!((cal.camera.matrix.cx - CV_CX).abs() < 3.0);
    assert!((cal.camera.matrix.cy - CV_CY).abs() < 3.0);
    assert!((cal.camera.distortion.k1 - CV_DIST[0]).abs() < 0.03);
}

#[test]
fn opencv_compatible_corners_reproduce_opencv() {
    let Some(dir) = image_dir("opencv_compatible_corners_reproduce_opencv") else {
        return;
    };
    // OpenCV's calibration sample refines with cornerSubPix on a 23×23 window. That window
    // reaches beyond the squares and moves one corner of left02 by 5 px off the lattice, which
    // our validation would refuse; accept it here as OpenCV did, to compare like with like.
    let options = DetectorOptions {
        subpixel: Some(SubpixelOptions::opencv_compatible()),
        max_fit_residual_px: 6.0,
        ..DetectorOptions::default()
    };
    let start = Instant::now();
    let dets: Vec<BoardDetection> = VIEWS
        .iter()
        .map(|i| detect_chessboard_file(&dir.join(format!("left{i:02}.jpg")), &board(), &options))
        .collect::<Result<_, _>>()
        .unwrap();
    println!(
        "OpenCV-compatible detection of 13 views in {:.2?}",
        start.elapsed()
    );
    let refs: Vec<&BoardDetection> = dets.iter().collect();
    let cal = calibrate_camera(&views_of(&refs), (640, 480), &fixed_aspect()).unwrap();
    print_calibration("OpenCV-compatible corners", &cal);
    let fx_dev = (cal.camera.matrix.fx - CV_FX).abs() / CV_FX;
    assert!(
        fx_dev < 0.005,
        "fx {} is {:.2} % off",
        cal.camera.matrix.fx,
        100.0 * fx_dev
    );
    assert!(cal.rms_px <= 0.45, "rms {}", cal.rms_px);
    assert!((cal.camera.matrix.cx - CV_CX).abs() < 1.0);
    assert!((cal.camera.matrix.cy - CV_CY).abs() < 1.0);
    // The view OpenCV fits worst (1.18 px) is the worst here too.
    let worst = cal
        .per_view_rms_px
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .unwrap()
        .0;
    assert_eq!(VIEWS[worst], 2);
}

#[test]
fn left_to_right_board_homographies() {
    let Some(dir) = image_dir("left_to_right_board_homographies") else {
        return;
    };
    let left = detections(&dir, "left");
    let right = detections(&dir, "right");
    // The two lenses distort differently, so the board-induced homography holds to a few
    // pixels only; RANSAC at 3 px keeps the board's core.
    let options = HomographyOptions {
        ransac: Some(RansacOptions {
            threshold_px: 3.0,
            ..RansacOptions::default()
        }),
        ..HomographyOptions::default()
    };
    let mut computed = 0;
    for ((ln, l), (rn, r)) in left.iter().zip(right) {
        let (Ok(l), Ok(r)) = (l, r) else {
            println!("{ln} → {rn}: skipped (board not found in both)");
            continue;
        };
        let est = board_pair_homography(l, r, &options).unwrap();
        let m = est.homography.matrix();
        assert!(m.iter().all(|v| v.is_finite()));
        assert!(est.inlier_residuals.rms.is_finite() && est.all_residuals.max.is_finite());
        println!(
            "{ln} → {rn}: inliers {}/54, inlier rms {:.3} px max {:.3} px, all rms {:.3} px max \
             {:.3} px, H = [{:.5} {:.5} {:.2}; {:.5} {:.5} {:.2}; {:.3e} {:.3e} {:.3}]",
            est.num_inliers(),
            est.inlier_residuals.rms,
            est.inlier_residuals.max,
            est.all_residuals.rms,
            est.all_residuals.max,
            m[(0, 0)],
            m[(0, 1)],
            m[(0, 2)],
            m[(1, 0)],
            m[(1, 1)],
            m[(1, 2)],
            m[(2, 0)],
            m[(2, 1)],
            m[(2, 2)]
        );
        computed += 1;
    }
    assert!(computed >= 10, "only {computed} pairs");
}
