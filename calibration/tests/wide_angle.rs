//! Chessboards through a strong barrel lens (k1 = −0.4): the lattice check follows the board's
//! curvature, so every view of a wide-angle set is found, and the calibration recovers the lens.

use crate::common::{board_9x6, corners_through, posed_boards, radial_lens, BOARD_POSES};
use evshutter_calibration::{
    calibrate_camera, detect_chessboard, BoardSpec, CalibrationOptions, Camera, DetectorOptions,
    Homography, PlanarView,
};

const W: usize = 1024;
const H: usize = 768;

fn lens() -> Camera {
    radial_lens(1000.0, 512.0, 384.0, -0.4)
}

/// The board at [`BOARD_POSES`], through the lens's camera matrix.
fn views() -> Vec<Homography> {
    posed_boards(lens().matrix.matrix(), &BOARD_POSES)
}

#[test]
fn every_wide_angle_view_is_found_and_the_lens_recovered() {
    let lens = lens();
    let spec = BoardSpec::new(9, 6, 0.025).unwrap();
    let mut planar = Vec::new();
    let mut max_bend = 0.0f64;
    for (k, h) in views().into_iter().enumerate() {
        let s = board_9x6(h, W, H, 0.9);
        let truth = corners_through(&s, &lens);
        // How far the lens moves the corners from the pinhole board (the bend to follow).
        for (t, p) in truth.iter().zip(s.true_corners()) {
            max_bend = max_bend.max((t - p).norm());
        }
        let img = s.render_through(k as u64 + 1, 2, |p| lens.undistort_pixel(p).ok());
        let det = detect_chessboard(&img, &spec, &DetectorOptions::default())
            .unwrap_or_else(|e| panic!("view {k}: {e}"));
        let d: Vec<f64> = det
            .corners
            .iter()
            .zip(&truth)
            .map(|(a, b)| (a - b).norm())
            .collect();
        let worst = d.iter().copied().fold(0.0, f64::max);
        let rms = (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt();
        eprintln!("view {k}: rms {rms:.3} px, worst {worst:.3} px");
        assert!(
            worst < 0.5 && rms < 0.2,
            "view {k}: rms {rms:.3}, worst {worst:.3} px"
        );
        planar.push(PlanarView {
            object: spec.plane_points(),
            image: det.corners,
        });
    }
    assert!(
        max_bend > 30.0,
        "the set is wide-angle: bend {max_bend:.1} px"
    );
    let options = CalibrationOptions {
        fix_aspect_ratio: true,
        estimate_tangential: false,
        estimate_k3: false,
        ..CalibrationOptions::default()
    };
    let cal = calibrate_camera(&planar, (W, H), &options).unwrap();
    let fx = cal.camera.matrix.fx;
    eprintln!(
        "fx {fx:.2}, k1 {:.4}, rms {:.3} px, bend {max_bend:.1} px",
        cal.camera.distortion.k1, cal.rms_px
    );
    assert!((fx / 1000.0 - 1.0).abs() < 0.01, "fx {fx}");
    let k1 = cal.camera.distortion.k1;
    assert!((k1 + 0.4).abs() < 0.02, "k1 {k1}");
}
