//! Camera calibration from a folder of chessboard photos (`evshutter calibrate-camera`): every
//! image is searched for the board, the views where it is found calibrate OpenCV's pinhole
//! model with k1, k2, p1, p2, k3, and a view that cannot be used is reported with the reason.
use std::path::{Path, PathBuf};

use evshutter_calibration::{
    calibrate_camera, detect_chessboard, BoardDetection, BoardSpec, CalibrationOptions, Camera,
    CameraCalibration, DetectorOptions, GrayImage, PlanarView,
};

/// Image files the folder may hold.
const EXTENSIONS: &[&str] = &["png", "jpg", "jpeg", "tif", "tiff", "bmp"];
/// Views needed at least (Zhang's method needs three; more to check the fit).
pub const MIN_VIEWS: usize = 3;

/// Why a folder cannot be calibrated.
#[derive(Debug, thiserror::Error)]
pub enum PhotoCalibrationError {
    #[error("{dir}: {source}")]
    Io {
        dir: PathBuf,
        source: std::io::Error,
    },
    #[error("{dir}: no images (looked for {})", EXTENSIONS.join(", "))]
    NoImages { dir: PathBuf },
    #[error("{dir}: the board was found in {found} of {images} images; at least {MIN_VIEWS} are needed (see the reasons above each)")]
    TooFewViews {
        dir: PathBuf,
        found: usize,
        images: usize,
    },
    #[error("{dir}: calibration failed: {reason}")]
    Calibration { dir: PathBuf, reason: String },
}

/// One image of the folder.
#[derive(Debug)]
pub struct PhotoView {
    pub path: PathBuf,
    /// The board, or why this image is not used.
    pub board: Result<BoardDetection, String>,
    /// Its reprojection rms, px, when it was used.
    pub rms_px: Option<f64>,
}

/// What `calibrate_photos` found.
#[derive(Debug)]
pub struct PhotoCalibration {
    pub views: Vec<PhotoView>,
    /// (width, height) of the images.
    pub image_size: (usize, usize),
    pub calibration: CameraCalibration,
}

/// The image files of `dir`, sorted by name.
pub fn image_files(dir: &Path) -> Result<Vec<PathBuf>, PhotoCalibrationError> {
    let io = |source| PhotoCalibrationError::Io {
        dir: dir.to_path_buf(),
        source,
    };
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(io)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.is_file()
                && p.extension()
                    .and_then(|e| e.to_str())
                    .is_some_and(|e| EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()))
        })
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(PhotoCalibrationError::NoImages {
            dir: dir.to_path_buf(),
        });
    }
    Ok(files)
}

/// Finds the board in every image of `dir` and calibrates on the views where it was found
/// (`fix_aspect`: fx = fy, OpenCV's `CALIB_FIX_ASPECT_RATIO`; `detector`: corner detection and
/// refinement, e.g. `SubpixelOptions::opencv_compatible` to reproduce an OpenCV calibration).
pub fn calibrate_photos(
    dir: &Path,
    board: &BoardSpec,
    fix_aspect: bool,
    detector: &DetectorOptions,
) -> Result<PhotoCalibration, PhotoCalibrationError> {
    let files = image_files(dir)?;
    let mut views = Vec::with_capacity(files.len());
    let mut size: Option<(usize, usize)> = None;
    for path in files {
        let board = GrayImage::load(&path)
            .map_err(|e| e.to_string())
            .and_then(|img| {
                let this = (img.width(), img.height());
                match size {
                    Some(s) if s != this => Err(format!(
                        "{}x{} where the first image is {}x{} (one camera, one size)",
                        this.0, this.1, s.0, s.1
                    )),
                    _ => {
                        size = Some(this);
                        detect_chessboard(&img, board, detector).map_err(|e| e.to_string())
                    }
                }
            });
        views.push(PhotoView {
            path,
            board,
            rms_px: None,
        });
    }
    let used: Vec<usize> = (0..views.len())
        .filter(|&i| views[i].board.is_ok())
        .collect();
    let (Some(image_size), true) = (size, used.len() >= MIN_VIEWS) else {
        return Err(PhotoCalibrationError::TooFewViews {
            dir: dir.to_path_buf(),
            found: used.len(),
            images: views.len(),
        });
    };
    let planar: Vec<PlanarView> = used
        .iter()
        .map(|&i| PlanarView {
            object: board.plane_points(),
            image: views[i].board.as_ref().expect("used").corners.clone(),
        })
        .collect();
    let options = CalibrationOptions {
        fix_aspect_ratio: fix_aspect,
        ..CalibrationOptions::default()
    };
    let calibration = calibrate_camera(&planar, image_size, &options).map_err(|e| {
        PhotoCalibrationError::Calibration {
            dir: dir.to_path_buf(),
            reason: e.to_string(),
        }
    })?;
    for (&i, &rms) in used.iter().zip(&calibration.per_view_rms_px) {
        views[i].rms_px = Some(rms);
    }
    Ok(PhotoCalibration {
        views,
        image_size,
        calibration,
    })
}

/// `img` with the lens distortion of `camera` removed (same K: each output pixel takes the
/// grey value where the lens put it, bilinearly; outside the image it is black).
pub fn undistorted(img: &GrayImage, camera: &Camera) -> Vec<u8> {
    let (w, h) = (img.width(), img.height());
    let data = img.data();
    let at = |x: usize, y: usize| data[y * w + x] as f64;
    let mut out = vec![0u8; w * h];
    for y in 0..h {
        for x in 0..w {
            let p = camera.distort_pixel(nalgebra::Point2::new(x as f64, y as f64));
            if !(p.x >= 0.0 && p.y >= 0.0 && p.x <= (w - 1) as f64 && p.y <= (h - 1) as f64) {
                continue;
            }
            let (x0, y0) = (p.x.floor() as usize, p.y.floor() as usize);
            let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
            let (fx, fy) = (p.x - x0 as f64, p.y - y0 as f64);
            let v = at(x0, y0) * (1.0 - fx) * (1.0 - fy)
                + at(x1, y0) * fx * (1.0 - fy)
                + at(x0, y1) * (1.0 - fx) * fy
                + at(x1, y1) * fx * fy;
            out[y * w + x] = v.round().clamp(0.0, 255.0) as u8;
        }
    }
    out
}
