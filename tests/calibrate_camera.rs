//! `evshutter calibrate-camera DIR`: intrinsics and distortion from OpenCV's real chessboard
//! photos (shared data), with rejected views and the reason for each, per-view rms, an
//! undistorted preview and a camera.toml that `calibrate SEQ --camera` reads.
use crate::common;

use std::path::Path;

use evshutter::acquire::calibrate::CameraFile;

/// OpenCV's own result for these photos (shared data README): fx = fy = 535.916.
const CV_FX: f64 = 535.916;

#[test]
fn calibrates_from_a_folder_of_photos_and_explains_rejected_views() {
    let Some(data) = common::shared_file("calibration/opencv_stereo_chessboard") else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let photos = tmp.path().join("photos");
    std::fs::create_dir(&photos).unwrap();
    for i in [1, 2, 3, 4, 5, 6, 7, 8, 9, 11, 12, 13, 14] {
        let name = format!("left{i:02}.jpg");
        std::fs::copy(data.join(&name), photos.join(&name)).unwrap();
    }
    // A photo without a board, and one from another camera (another size).
    image::GrayImage::from_pixel(640, 480, image::Luma([128u8]))
        .save(photos.join("zz_blank.png"))
        .unwrap();
    image::GrayImage::from_pixel(320, 240, image::Luma([128u8]))
        .save(photos.join("zz_small.png"))
        .unwrap();
    let out = tmp.path().join("cam/camera.toml");
    // The 9x6 board of 25 mm squares in OpenCV's samples, fx = fy; `extra` flags appended.
    let calibrate = |out: &Path, extra: &[&str]| {
        let mut args = vec![
            "calibrate-camera",
            photos.to_str().unwrap(),
            "--board",
            "9x6",
            "--square",
            "25mm",
            "--fix-aspect",
            "-o",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        common::run_evshutter(&args)
    };
    let text = calibrate(&out, &[]);
    assert!(
        text.contains("views: 15 images, board found in 13"),
        "{text}"
    );
    assert!(text.contains("left01.jpg: used, rms 0."), "{text}");
    assert!(text.contains("zz_blank.png: rejected: "), "{text}");
    assert!(
        text.contains("zz_small.png: rejected: 320x240 where the first image is 640x480"),
        "{text}"
    );
    let cam = CameraFile::load(&out).unwrap();
    assert_eq!((cam.image_width, cam.image_height), (640, 480));
    assert_eq!(cam.fx, cam.fy, "--fix-aspect");
    assert!((cam.fx - CV_FX).abs() / CV_FX < 0.01, "fx {}", cam.fx);
    assert!(
        (cam.distortion[0] + 0.266).abs() < 0.03,
        "k1 {}",
        cam.distortion[0]
    );
    assert!(cam.rms_px < 0.45, "rms {}", cam.rms_px);
    assert_eq!(cam.views, 13);
    let preview = image::open(tmp.path().join("cam/camera_undistorted.png")).unwrap();
    assert_eq!((preview.width(), preview.height()), (640, 480));

    // `--corners opencv` refines corners as OpenCV's sample does and reproduces its focal
    // length to within 0.5 % (the default refiner fits better and lands 0.56 % lower: README).
    let cv_out = tmp.path().join("cam/opencv.toml");
    calibrate(&cv_out, &["--corners", "opencv"]);
    let cv = CameraFile::load(&cv_out).unwrap();
    assert!(
        (cv.fx - CV_FX).abs() / CV_FX < 0.005,
        "fx {} with --corners opencv",
        cv.fx
    );

    // Too few boards: a clear error naming the folder.
    let few = tmp.path().join("few");
    std::fs::create_dir(&few).unwrap();
    std::fs::copy(data.join("left01.jpg"), few.join("left01.jpg")).unwrap();
    let err = common::run_evshutter_failing(&["calibrate-camera", few.to_str().unwrap()]);
    assert!(err.contains("found in 1 of 1 images; at least 3"), "{err}");
}
