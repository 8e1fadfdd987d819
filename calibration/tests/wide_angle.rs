//! Chessboards through a strong barrel lens (k1 = −0.4): the lattice check follows the board's
//! curvature, so every view of a wide-angle set is found, and the calibration recovers the lens.

mod common;

use common::BoardScene;
use evshutter_calibration::{
    calibrate_camera, detect_chessboard, BoardSpec, CalibrationOptions, Camera, CameraMatrix,
    DetectorOptions, Distortion, Homography, PlanarView,
};
use nalgebra::{Matrix3, Point2, Rotation3, Vector3};

const W: usize = 1024;
const H: usize = 768;

fn lens() -> Camera {
    Camera {
        matrix: CameraMatrix {
            fx: 1000.0,
            fy: 1000.0,
            cx: 512.0,
            cy: 384.0,
        },
        distortion: Distortion::from_array([-0.4, 0.0, 0.0, 0.0, 0.0]),
    }
}

/// Eight poses of the board (rotation angles in rad, translation in squares): the board is
/// centred on the optical axis, 12–14 squares away, tilted up to 0.4 rad, so it reaches where
/// the lens bends it by tens of pixels. Each gives the board-unit (one square) to
/// ideal-pinhole homography `K [r1 r2 t]`.
fn views() -> Vec<Homography> {
    let k = lens().matrix.matrix();
    let poses = [
        (0.35, 0.0, 0.0, 0.0, 0.0, 13.0),
        (-0.35, 0.1, 0.05, 0.5, 0.3, 13.0),
        (0.0, 0.4, 0.0, -0.5, 0.0, 13.5),
        (0.1, -0.4, -0.1, 0.3, -0.4, 13.0),
        (0.3, 0.3, 0.1, 0.0, 0.0, 14.0),
        (-0.3, -0.3, 0.0, 0.0, 0.2, 14.0),
        (0.2, -0.2, 0.3, 0.0, 0.0, 12.5),
        (-0.2, 0.25, -0.2, 0.2, 0.2, 13.0),
    ];
    // Board corners at 1..=9 × 1..=6: centre the 10 × 7 squares on the axis.
    let centre = Matrix3::new(1.0, 0.0, -5.0, 0.0, 1.0, -3.5, 0.0, 0.0, 1.0);
    poses
        .iter()
        .map(|&(rx, ry, rz, tx, ty, tz)| {
            let r = Rotation3::from_euler_angles(rx, ry, rz);
            let m = r.matrix();
            let rt = Matrix3::from_columns(&[
                m.column(0).into_owned(),
                m.column(1).into_owned(),
                Vector3::new(tx, ty, tz),
            ]);
            Homography::from_matrix(k * rt * centre).unwrap()
        })
        .collect()
}

fn scene(h: Homography) -> BoardScene {
    BoardScene {
        cols: 9,
        rows: 6,
        board_to_image: h,
        width: W,
        height: H,
        dark: 35.0,
        light: 215.0,
        background: 120.0,
        blur_sigma: 0.9,
        noise_sigma: 2.0,
    }
}

#[test]
fn every_wide_angle_view_is_found_and_the_lens_recovered() {
    let lens = lens();
    let spec = BoardSpec::new(9, 6, 0.025).unwrap();
    let mut planar = Vec::new();
    let mut max_bend = 0.0f64;
    for (k, h) in views().into_iter().enumerate() {
        let s = scene(h);
        let truth: Vec<Point2<f64>> = s
            .true_corners()
            .into_iter()
            .map(|p| lens.distort_pixel(p))
            .collect();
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
