//! Both corner refiners recover a known lens at the scale of OpenCV's stereo sample (640×480,
//! fx 536, k1 −0.27, 9×6 board): on the real photos the two give focal lengths 0.6 % apart
//! (docs/calibration.md), and this shows neither refiner is biased on a board that is what it
//! should be (flat, uniformly printed, no JPEG). Each calibration's standard deviation is
//! printed beside it.
use crate::common::{board_9x6, corners_through, posed_boards, radial_lens, BOARD_POSES};
use evshutter_calibration::{
    calibrate_camera, detect_chessboard, BoardSpec, CalibrationOptions, Camera, DetectorOptions,
    GrayImage, Homography, PlanarView, SubpixelOptions,
};
use nalgebra::Point2;
const W: usize = 640;
const H: usize = 480;
fn lens() -> Camera {
    radial_lens(536.0, 342.0, 235.0, -0.27)
}
/// The wide-angle test's eight poses and two more, further out and tilted more.
fn views() -> Vec<Homography> {
    let mut poses = BOARD_POSES.to_vec();
    poses.extend([
        (0.45, 0.1, 0.2, -1.0, 0.5, 15.0),
        (-0.1, 0.45, -0.3, 1.0, -0.5, 15.0),
    ]);
    posed_boards(lens().matrix.matrix(), &poses)
}

#[test]
fn both_refiners_recover_a_known_lens_at_the_opencv_sample_scale() {
    let lens = lens();
    let spec = BoardSpec::new(9, 6, 0.025).unwrap();
    for blur_sigma in [0.8, 1.6] {
        // Rendered once per blur (the expensive part), refined both ways.
        let rendered: Vec<(GrayImage, Vec<Point2<f64>>)> = views()
            .into_iter()
            .enumerate()
            .map(|(k, h)| {
                let s = board_9x6(h, W, H, blur_sigma);
                let truth = corners_through(&s, &lens);
                (
                    s.render_through(k as u64 + 1, 4, |p| lens.undistort_pixel(p).ok()),
                    truth,
                )
            })
            .collect();
        for (name, sub) in [
            ("default", SubpixelOptions::default()),
            ("opencv", SubpixelOptions::opencv_compatible()),
        ] {
            let mut planar = Vec::new();
            let mut err = Vec::new();
            for (k, (img, truth)) in rendered.iter().enumerate() {
                let det = detect_chessboard(
                    img,
                    &spec,
                    &DetectorOptions {
                        subpixel: Some(sub.clone()),
                        ..DetectorOptions::default()
                    },
                )
                .unwrap_or_else(|e| panic!("{name} view {k}: {e}"));
                for (a, b) in det.corners.iter().zip(truth) {
                    err.push((a - b).norm());
                }
                planar.push(PlanarView {
                    object: spec.plane_points(),
                    image: det.corners,
                });
            }
            let rms = (err.iter().map(|x| x * x).sum::<f64>() / err.len() as f64).sqrt();
            let options = CalibrationOptions {
                fix_aspect_ratio: true,
                ..CalibrationOptions::default()
            };
            let cal = calibrate_camera(&planar, (W, H), &options).unwrap();
            eprintln!("blur {blur_sigma} {name}: {} views, corner err rms {rms:.3}, fx {:.2} ({:+.2}%) ± {:.2}, cx {:.2} cy {:.2}, k1 {:.4}, reproj {:.3}",
            planar.len(), cal.camera.matrix.fx, 100.0*(cal.camera.matrix.fx/536.0-1.0), cal.std_dev.unwrap().matrix.fx, cal.camera.matrix.cx, cal.camera.matrix.cy, cal.camera.distortion.k1, cal.rms_px);

            let fx = cal.camera.matrix.fx;
            assert!(
                (fx / 536.0 - 1.0).abs() < 0.002,
                "blur {blur_sigma} {name}: fx {fx}"
            );
            assert!(rms < 0.1, "blur {blur_sigma} {name}: corner error {rms}");
            assert!(
                (cal.camera.distortion.k1 + 0.27).abs() < 0.01,
                "blur {blur_sigma} {name}: k1"
            );
        }
    }
}
