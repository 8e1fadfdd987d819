//! `calibration/calibration.toml`: what `evshutter calibrate` found, stored in the sequence.
//!
//! ```toml
//! format = "evshutter-calibration"
//! version = 1
//! created = "2026-12-15 01:02:03"
//!
//! [event_to_frame]              # maps event pixel (x, y) to frame pixel: p_f ~ H · (x, y, 1)
//! homography = [h00, h01, h02, h10, h11, h12, h20, h21, h22]   # row-major, h22 = 1
//! event_width = 640
//! event_height = 480
//! frame_width = 970
//! frame_height = 625
//! views = 12                     # frames whose board was found in both sensors
//! points = 648                   # corner pairs used
//! rms_px = 0.08                  # transfer residuals in the frame, inliers
//! max_px = 0.31
//!
//! [time]                         # event time ≈ frame-clock time + offset + drift·(t − reference)
//! method = "triggers"            # "triggers" (strobe edges on the event clock) or "activity"
//! offset_us = 1234.5             # at reference_us (frame clock, µs)
//! reference_us = 5000000
//! drift_ppm = 3.2
//! residual_rms_us = 0.4
//! samples = 250
//!
//!
//! [frame_camera]                 # with `calibrate --camera camera.toml`: its whole content
//! ```
//!
//! The tables are optional. Readers check every value and name the key that is wrong.
use std::path::{Path, PathBuf};

use evshutter_calibration::Homography;
use serde::{Deserialize, Serialize};

use super::CameraFileError;
use crate::acquire::errors::Origin;

/// Where the file lives inside a sequence folder.
pub const CALIBRATION_FILE: &str = "calibration/calibration.toml";

const FORMAT: &str = "evshutter-calibration";

/// Why a calibration file cannot be read, written or used. A bad value names the file (where
/// it was read from one), the key and the value.
#[derive(Debug, thiserror::Error)]
pub enum CalibrationFileError {
    /// Reading, writing or renaming failed.
    /// An operation on a named file or folder (`creating`, `reading`, `writing`, `removing`, …).
    #[error(transparent)]
    Io(#[from] crate::file_io::FileIoError),
    /// Not TOML, or keys of the wrong type.
    #[error("{}: not a calibration file", path.display())]
    Parse {
        path: PathBuf,
        #[source]
        source: toml::de::Error,
    },
    /// The calibration could not be written as TOML.
    #[error("encoding the calibration")]
    Encode(#[source] toml::ser::Error),
    /// A value outside what it can mean.
    #[error("{at}{key}{}: {problem}", value.as_ref().map_or(String::new(), |v| format!(" = {v}")))]
    Invalid {
        at: Origin,
        key: String,
        value: Option<String>,
        problem: String,
    },
    /// The `[frame_camera]` table is not a valid camera file.
    #[error(transparent)]
    FrameCamera(#[from] CameraFileError),
}

impl CalibrationFileError {
    fn invalid(key: impl Into<String>, value: Option<String>, problem: impl Into<String>) -> Self {
        Self::Invalid {
            at: Origin::none(),
            key: key.into(),
            value,
            problem: problem.into(),
        }
    }

    /// This error, naming the file `path` if it is about one of its values.
    fn in_file(mut self, path: &Path) -> Self {
        if let Self::Invalid { at, .. } = &mut self {
            *at = Origin::file(path);
        }
        self
    }
}

/// The whole file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CalibrationFile {
    pub format: String,
    pub version: u32,
    #[serde(default)]
    pub created: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub event_to_frame: Option<EventToFrameCalibration>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time: Option<TimeCalibration>,
    /// The frame camera's intrinsics and distortion (`calibrate --camera camera.toml`), as
    /// `calibrate-camera` found them; the homography above is in the frame's own (distorted)
    /// pixels either way.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frame_camera: Option<super::CameraFile>,
}

/// The homography between the sensors and how well it fits.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EventToFrameCalibration {
    /// Row-major 3×3, event pixel → frame pixel.
    pub homography: Vec<f64>,
    pub event_width: u32,
    pub event_height: u32,
    pub frame_width: u32,
    pub frame_height: u32,
    pub views: usize,
    pub points: usize,
    pub rms_px: f64,
    pub max_px: f64,
}

/// The clock relation between the frame camera and the event camera.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TimeCalibration {
    pub method: String,
    pub offset_us: f64,
    pub reference_us: i64,
    pub drift_ppm: f64,
    #[serde(default)]
    pub residual_rms_us: f64,
    #[serde(default)]
    pub samples: usize,
}

impl EventToFrameCalibration {
    /// The homography, entries as stored. Panics unless `homography` has 9 numbers (which
    /// [`CalibrationFile::load`] checks).
    pub fn to_homography(&self) -> Homography {
        let h: [f64; 9] = self.homography[..]
            .try_into()
            .expect("event_to_frame.homography has 9 numbers");
        Homography::from_row_major(h)
    }

    /// Maps an event pixel into frame coordinates (sub-pixel); for a few points (many points:
    /// [`to_homography`](Self::to_homography) once, then [`Homography::apply`]).
    pub fn map(&self, x: f64, y: f64) -> (f64, f64) {
        self.to_homography().apply(x, y)
    }
}

impl CalibrationFile {
    pub fn new(
        event_to_frame: Option<EventToFrameCalibration>,
        time: Option<TimeCalibration>,
    ) -> Self {
        Self {
            format: FORMAT.into(),
            version: 1,
            created: evshutter_rig::formats::date::utc_now_string(),
            event_to_frame,
            time,
            frame_camera: None,
        }
    }

    /// Reads and checks a file.
    pub fn load(path: &Path) -> Result<Self, CalibrationFileError> {
        let text = std::fs::read_to_string(path)
            .map_err(crate::file_io::FileIoError::at("reading", path))?;
        let file: CalibrationFile =
            toml::from_str(&text).map_err(|source| CalibrationFileError::Parse {
                path: path.to_path_buf(),
                source,
            })?;
        file.validate().map_err(|e| e.in_file(path))?;
        Ok(file)
    }

    /// Writes the file (temporary file, then rename, so a crash never leaves half a file).
    pub fn save(&self, path: &Path) -> Result<(), CalibrationFileError> {
        self.validate().map_err(|e| e.in_file(path))?;
        let io = crate::file_io::FileIoError::at;
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(io("creating", dir))?;
        }
        let text = toml::to_string(self).map_err(CalibrationFileError::Encode)?;
        let tmp = path.with_extension("toml.tmp");
        std::fs::write(&tmp, text).map_err(io("writing", &tmp))?;
        std::fs::rename(&tmp, path).map_err(io("renaming to", path))?;
        Ok(())
    }

    /// The checks `load` applies; each error names the key and value.
    pub fn validate(&self) -> Result<(), CalibrationFileError> {
        if self.format != FORMAT {
            return Err(CalibrationFileError::invalid(
                "format",
                Some(format!("{:?}", self.format)),
                format!("expected {FORMAT:?}"),
            ));
        }
        if self.version != 1 {
            return Err(CalibrationFileError::invalid(
                "version",
                Some(self.version.to_string()),
                "this reader knows version 1",
            ));
        }
        if let Some(e) = &self.event_to_frame {
            if e.homography.len() != 9 {
                return Err(CalibrationFileError::invalid(
                    "event_to_frame.homography",
                    None,
                    format!("{} numbers, expected 9 (row-major 3×3)", e.homography.len()),
                ));
            }
            if let Some((i, v)) = e
                .homography
                .iter()
                .enumerate()
                .find(|(_, v)| !v.is_finite())
            {
                return Err(CalibrationFileError::invalid(
                    format!("event_to_frame.homography[{i}]"),
                    Some(v.to_string()),
                    "not finite",
                ));
            }
            let det = e.to_homography().matrix().determinant();
            let scale: f64 = e.homography.iter().map(|v| v * v).sum::<f64>().sqrt();
            if det.abs() <= 1e-12 * scale.powi(3) {
                return Err(CalibrationFileError::invalid(
                    "event_to_frame.homography",
                    None,
                    format!("singular (determinant {det:e})"),
                ));
            }
            for (key, v) in [
                ("event_width", e.event_width),
                ("event_height", e.event_height),
                ("frame_width", e.frame_width),
                ("frame_height", e.frame_height),
            ] {
                if v == 0 {
                    return Err(CalibrationFileError::invalid(
                        format!("event_to_frame.{key}"),
                        Some("0".into()),
                        "must be positive",
                    ));
                }
            }
            for (key, v) in [("rms_px", e.rms_px), ("max_px", e.max_px)] {
                if !(v.is_finite() && v >= 0.0) {
                    return Err(CalibrationFileError::invalid(
                        format!("event_to_frame.{key}"),
                        Some(v.to_string()),
                        "must be a finite number ≥ 0",
                    ));
                }
            }
        }
        if let Some(c) = &self.frame_camera {
            c.validate(Path::new("[frame_camera]"))?;
        }
        if let Some(t) = &self.time {
            if t.method != "triggers" && t.method != "activity" {
                return Err(CalibrationFileError::invalid(
                    "time.method",
                    Some(format!("{:?}", t.method)),
                    "expected \"triggers\" or \"activity\"",
                ));
            }
            for (key, v) in [
                ("offset_us", t.offset_us),
                ("drift_ppm", t.drift_ppm),
                ("residual_rms_us", t.residual_rms_us),
            ] {
                if !v.is_finite() {
                    return Err(CalibrationFileError::invalid(
                        format!("time.{key}"),
                        Some(v.to_string()),
                        "not finite",
                    ));
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> CalibrationFile {
        CalibrationFile::new(
            Some(EventToFrameCalibration {
                homography: vec![1.5, 0.01, 3.0, -0.02, 1.49, -7.0, 1e-5, 2e-5, 1.0],
                event_width: 640,
                event_height: 480,
                frame_width: 970,
                frame_height: 625,
                views: 3,
                points: 162,
                rms_px: 0.05,
                max_px: 0.2,
            }),
            Some(TimeCalibration {
                method: "triggers".into(),
                offset_us: 12.5,
                reference_us: 1_000_000,
                drift_ppm: 2.0,
                residual_rms_us: 0.3,
                samples: 10,
            }),
        )
    }

    #[test]
    fn round_trips_and_maps() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(CALIBRATION_FILE);
        let f = sample();
        f.save(&path).unwrap();
        assert_eq!(CalibrationFile::load(&path).unwrap(), f);
        let e = f.event_to_frame.unwrap();
        let (x, y) = e.map(10.0, 20.0);
        let w = 1e-5 * 10.0 + 2e-5 * 20.0 + 1.0;
        assert!((x - (15.0 + 0.2 + 3.0) / w).abs() < 1e-12);
        assert!((y - (-0.2 + 29.8 - 7.0) / w).abs() < 1e-12);
    }

    #[test]
    fn bad_values_name_the_key() {
        let mut f = sample();
        f.event_to_frame.as_mut().unwrap().homography[4] = f64::NAN;
        assert!(f
            .validate()
            .unwrap_err()
            .to_string()
            .contains("homography[4]"));
        let mut f = sample();
        f.event_to_frame.as_mut().unwrap().homography = vec![0.0; 9];
        assert!(f.validate().unwrap_err().to_string().contains("singular"));
        let mut f = sample();
        f.time.as_mut().unwrap().method = "guess".into();
        assert!(f
            .validate()
            .unwrap_err()
            .to_string()
            .contains("time.method"));
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.toml");
        std::fs::write(&path, "format = \"evshutter-calibration\"\nversion = 2\n").unwrap();
        let e = format!("{:#}", CalibrationFile::load(&path).unwrap_err());
        assert!(e.contains("c.toml") && e.contains("version = 2"), "{e}");
    }

    #[test]
    fn a_bad_value_in_a_file_names_the_file_key_and_value() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("calibration.toml");
        let mut f = sample();
        f.time.as_mut().unwrap().method = "guess".into();
        std::fs::write(&path, toml::to_string(&f).unwrap()).unwrap();
        let e = CalibrationFile::load(&path).unwrap_err().to_string();
        assert_eq!(
            e,
            format!(
                "{}: time.method = \"guess\": expected \"triggers\" or \"activity\"",
                path.display()
            )
        );
        // Checked in memory, the same problem has no file to name.
        let e = f.validate().unwrap_err().to_string();
        assert!(e.starts_with("time.method = \"guess\""), "{e}");
        // Not TOML: the file, and the parser's reason below it.
        std::fs::write(&path, "format = ").unwrap();
        let e = CalibrationFile::load(&path).unwrap_err();
        assert_eq!(
            e.to_string(),
            format!("{}: not a calibration file", path.display())
        );
        assert!(std::error::Error::source(&e).is_some());
    }
}
