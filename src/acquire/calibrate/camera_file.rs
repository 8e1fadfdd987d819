//! `camera.toml`: a frame camera's intrinsics and lens distortion (OpenCV's model), as
//! `evshutter calibrate-camera` finds them from photos of a chessboard.
//!
//! ```toml
//! format = "evshutter-camera"
//! version = 1
//! created = "2026-12-24 02:03:04"
//! image_width = 640
//! image_height = 480
//! fx = 536.1
//! fy = 536.1
//! cx = 342.4
//! cy = 235.6
//! distortion = [-0.266, -0.039, 0.0018, -0.0003, 0.238]   # OpenCV order k1 k2 p1 p2 k3
//! rms_px = 0.18                  # reprojection error over every corner used
//! views = 13
//! board = "9x6"
//! square_mm = 25.0
//! ```
use std::path::{Path, PathBuf};

use evshutter_calibration::{Camera, CameraMatrix, Distortion};
use serde::{Deserialize, Serialize};

const FORMAT: &str = "evshutter-camera";

/// Why a camera file cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum CameraFileError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: not a camera file: {reason}")]
    Parse { path: PathBuf, reason: String },
    #[error("{path}: {key} = {value}: {expected}")]
    Invalid {
        path: PathBuf,
        key: &'static str,
        value: String,
        expected: String,
    },
}

/// The whole file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CameraFile {
    pub format: String,
    pub version: u32,
    #[serde(default)]
    pub created: String,
    pub image_width: u32,
    pub image_height: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    /// OpenCV order: k1, k2, p1, p2, k3.
    pub distortion: [f64; 5],
    pub rms_px: f64,
    pub views: usize,
    #[serde(default)]
    pub board: String,
    #[serde(default)]
    pub square_mm: f64,
}

impl CameraFile {
    /// A file for `camera` calibrated on images of `size`.
    pub fn new(camera: &Camera, size: (u32, u32), rms_px: f64, views: usize) -> Self {
        let m = camera.matrix;
        Self {
            format: FORMAT.into(),
            version: 1,
            created: evshutter_rig::formats::date::utc_now_string(),
            image_width: size.0,
            image_height: size.1,
            fx: m.fx,
            fy: m.fy,
            cx: m.cx,
            cy: m.cy,
            distortion: camera.distortion.to_array(),
            rms_px,
            views,
            board: String::new(),
            square_mm: 0.0,
        }
    }

    pub fn camera(&self) -> Camera {
        Camera {
            matrix: CameraMatrix {
                fx: self.fx,
                fy: self.fy,
                cx: self.cx,
                cy: self.cy,
            },
            distortion: Distortion::from_array(self.distortion),
        }
    }

    /// Reads and checks a file.
    pub fn load(path: &Path) -> Result<Self, CameraFileError> {
        let text = std::fs::read_to_string(path).map_err(|source| CameraFileError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let file: CameraFile = toml::from_str(&text).map_err(|e| CameraFileError::Parse {
            path: path.to_path_buf(),
            reason: e.message().to_string(),
        })?;
        file.validate(path)?;
        Ok(file)
    }

    /// Writes the file (temporary name, then rename).
    pub fn save(&self, path: &Path) -> Result<(), CameraFileError> {
        self.validate(path)?;
        let io = |source| CameraFileError::Io {
            path: path.to_path_buf(),
            source,
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        let text = toml::to_string(self).map_err(|e| CameraFileError::Parse {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })?;
        let tmp = path.with_extension("toml.tmp");
        std::fs::write(&tmp, text).map_err(io)?;
        std::fs::rename(&tmp, path).map_err(io)
    }

    /// Every value checked; the error names the key.
    pub fn validate(&self, path: &Path) -> Result<(), CameraFileError> {
        let bad = |key: &'static str, value: String, expected: &str| CameraFileError::Invalid {
            path: path.to_path_buf(),
            key,
            value,
            expected: expected.to_string(),
        };
        if self.format != FORMAT {
            return Err(bad(
                "format",
                format!("{:?}", self.format),
                "expected \"evshutter-camera\"",
            ));
        }
        if self.version != 1 {
            return Err(bad(
                "version",
                self.version.to_string(),
                "this reader knows version 1",
            ));
        }
        for (key, v) in [
            ("image_width", self.image_width),
            ("image_height", self.image_height),
        ] {
            if v == 0 {
                return Err(bad(key, "0".into(), "must be positive"));
            }
        }
        for (key, v) in [("fx", self.fx), ("fy", self.fy)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(key, v.to_string(), "a focal length in pixels, > 0"));
            }
        }
        for (key, v, max) in [
            ("cx", self.cx, self.image_width as f64),
            ("cy", self.cy, self.image_height as f64),
        ] {
            if !(v.is_finite() && (0.0..=max).contains(&v)) {
                return Err(bad(
                    key,
                    v.to_string(),
                    "the principal point lies inside the image",
                ));
            }
        }
        if let Some(v) = self.distortion.iter().find(|v| !v.is_finite()) {
            return Err(bad(
                "distortion",
                v.to_string(),
                "coefficients must be finite",
            ));
        }
        if !(self.rms_px.is_finite() && self.rms_px >= 0.0) {
            return Err(bad(
                "rms_px",
                self.rms_px.to_string(),
                "a finite number ≥ 0",
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_and_names_bad_keys() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("camera.toml");
        let cam = Camera {
            matrix: CameraMatrix {
                fx: 536.0,
                fy: 536.0,
                cx: 342.0,
                cy: 235.0,
            },
            distortion: Distortion::from_array([-0.27, -0.04, 0.0, 0.0, 0.24]),
        };
        let f = CameraFile::new(&cam, (640, 480), 0.18, 13);
        f.save(&path).unwrap();
        let back = CameraFile::load(&path).unwrap();
        assert_eq!(back, f);
        assert_eq!(back.camera().distortion.k1, -0.27);
        let text = std::fs::read_to_string(&path)
            .unwrap()
            .replace("fx = 536.0", "fx = -1.0");
        std::fs::write(&path, text).unwrap();
        let e = CameraFile::load(&path).unwrap_err().to_string();
        assert!(e.contains("camera.toml: fx = -1: a focal length"), "{e}");
    }
}
