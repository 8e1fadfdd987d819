//! Chessboard detection on rendered boards (known truth) and on images that hold no board.

use crate::common;

use crate::common::BoardScene;
use evshutter_calibration::{
    detect_chessboard, detect_chessboard_f32, detect_chessboard_u8, BoardSpec, CalibError,
    DetectorOptions, GrayImage, Homography, OrderSource,
};
use nalgebra::{Matrix3, Point2};

fn spec() -> BoardSpec {
    BoardSpec::new(9, 6, 0.025).unwrap()
}

/// A 640×480 frame-camera view: board squares about 40 px, mild perspective.
fn frame_scene() -> BoardScene {
    BoardScene {
        cols: 9,
        rows: 6,
        board_to_image: Homography::from_matrix(Matrix3::new(
            38.0, 6.0, 110.0, -4.0, 37.0, 95.0, 4e-3, 2e-3, 1.0,
        ))
        .unwrap(),
        width: 640,
        height: 480,
        dark: 35.0,
        light: 215.0,
        background: 120.0,
        blur_sigma: 0.9,
        noise_sigma: 2.0,
    }
}

/// A 346×260 event-sensor reconstruction: small squares, lower contrast, more noise.
fn event_scene() -> BoardScene {
    BoardScene {
        cols: 9,
        rows: 6,
        board_to_image: Homography::from_matrix(Matrix3::new(
            22.0, 2.0, 55.0, -1.5, 21.0, 48.0, 1e-3, 1.5e-3, 1.0,
        ))
        .unwrap(),
        width: 346,
        height: 260,
        dark: 70.0,
        light: 190.0,
        background: 128.0,
        blur_sigma: 1.2,
        noise_sigma: 8.0,
    }
}

fn errors(found: &[Point2<f64>], truth: &[Point2<f64>]) -> (f64, f64) {
    let d: Vec<f64> = found
        .iter()
        .zip(truth)
        .map(|(a, b)| (a - b).norm())
        .collect();
    let rms = (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt();
    (rms, d.iter().copied().fold(0.0, f64::max))
}

#[test]
fn frame_board_corners_are_sub_pixel_and_in_board_order() {
    let scene = frame_scene();
    let img = scene.render(1);
    let det = detect_chessboard(&img, &spec(), &DetectorOptions::default()).unwrap();
    let (rms, max) = errors(&det.corners, &scene.true_corners());
    println!(
        "640×480 synthetic: {} corners, error rms {rms:.3} px max {max:.3} px, order {:?}, local \
         fit max {:.3} px",
        det.corners.len(),
        det.order,
        det.local_fit.max
    );
    assert_eq!(det.corners.len(), 54);
    assert_eq!(det.order, OrderSource::SquareColour);
    assert!(rms < 0.1 && max < 0.25, "rms {rms} max {max}");
}

#[test]
fn event_sized_board_is_found() {
    let scene = event_scene();
    let img = scene.render(2);
    let det = detect_chessboard(&img, &spec(), &DetectorOptions::default()).unwrap();
    let (rms, max) = errors(&det.corners, &scene.true_corners());
    println!("346×260 synthetic: error rms {rms:.3} px max {max:.3} px");
    // Noise-limited: σ = 8 grey levels against a contrast of 120.
    assert!(rms < 0.25 && max < 0.6, "rms {rms} max {max}");
}

#[test]
fn order_follows_the_board_not_the_image() {
    // The same board turned by 180° in the image: corner 0 must stay the same physical corner.
    let mut scene = frame_scene();
    let turn = Matrix3::new(-1.0, 0.0, 639.0, 0.0, -1.0, 479.0, 0.0, 0.0, 1.0);
    scene.board_to_image = Homography::from_matrix(turn * scene.board_to_image.matrix()).unwrap();
    let img = scene.render(3);
    let det = detect_chessboard(&img, &spec(), &DetectorOptions::default()).unwrap();
    let (rms, _) = errors(&det.corners, &scene.true_corners());
    assert!(
        rms < 0.1,
        "corners not in board order after a half turn (rms {rms})"
    );
}

#[test]
fn raw_buffers_are_accepted() {
    let scene = frame_scene();
    let img = scene.render(4);
    let (w, h) = (img.width(), img.height());
    let u8_det =
        detect_chessboard_u8(w, h, img.data(), &spec(), &DetectorOptions::default()).unwrap();
    // An f32 image in an arbitrary range (e.g. log intensity) gives the same board.
    let floats: Vec<f32> = img
        .data()
        .iter()
        .map(|&v| f32::from(v) / 40.0 - 2.0)
        .collect();
    let f32_det =
        detect_chessboard_f32(w, h, &floats, &spec(), &DetectorOptions::default()).unwrap();
    let (rms, _) = errors(&u8_det.corners, &f32_det.corners);
    assert!(rms < 0.05, "u8 vs f32 rms {rms}");
}

#[test]
fn all_black_image_is_flat() {
    let err = detect_chessboard_u8(
        640,
        480,
        &vec![0u8; 640 * 480],
        &spec(),
        &DetectorOptions::default(),
    )
    .unwrap_err();
    println!("all black: {err}");
    assert!(matches!(err, CalibError::FlatImage { .. }), "{err}");
    let err = detect_chessboard_f32(64, 48, &vec![0.0f32; 64 * 48], &spec(), &Default::default())
        .unwrap_err();
    assert!(matches!(err, CalibError::FlatImage { .. }), "{err}");
}

#[test]
fn image_without_board_is_not_found() {
    // Smooth random blobs: contrast but no chessboard.
    let mut rng = common::Rng::new(9);
    let (w, h) = (320, 240);
    let noise: Vec<f64> = (0..w * h).map(|_| 255.0 * rng.unit()).collect();
    let smooth = common::blur(&noise, w, h, 4.0);
    let (lo, hi) = smooth
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
    let bytes: Vec<u8> = smooth
        .iter()
        .map(|v| ((v - lo) / (hi - lo) * 255.0) as u8)
        .collect();
    let img = GrayImage::from_u8(w, h, &bytes, "blobs").unwrap();
    let err = detect_chessboard(&img, &spec(), &DetectorOptions::default()).unwrap_err();
    println!("no board: {err}");
    assert!(matches!(err, CalibError::BoardNotFound { .. }), "{err}");
    assert!(err.to_string().contains("blobs"));
}

#[test]
fn wrong_board_size_is_refused() {
    let img = frame_scene().render(5);
    // A larger board than the one in the image cannot be found...
    let err = detect_chessboard(
        &img,
        &BoardSpec::new(10, 7, 0.025).unwrap(),
        &DetectorOptions::default(),
    )
    .unwrap_err();
    println!("10×7 asked, 9×6 shown: {err}");
    assert!(matches!(err, CalibError::BoardNotFound { .. }), "{err}");
    // ...and a smaller one is ambiguous: it fits in several places.
    let err = detect_chessboard(
        &img,
        &BoardSpec::new(7, 5, 0.025).unwrap(),
        &DetectorOptions::default(),
    )
    .unwrap_err();
    println!("7×5 asked, 9×6 shown: {err}");
    assert!(matches!(err, CalibError::BadTopology { .. }), "{err}");
}

#[test]
fn buffer_size_mismatch_is_refused() {
    let err =
        detect_chessboard_u8(640, 480, &[0u8; 100], &spec(), &Default::default()).unwrap_err();
    assert!(matches!(err, CalibError::BufferSize { .. }), "{err}");
}
