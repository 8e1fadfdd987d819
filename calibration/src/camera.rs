//! The pinhole camera with OpenCV distortion: intrinsic matrix, board pose, projection.
//!
//! Conventions are OpenCV's (camera looks along +Z, x right, y down, pixel centres at integer
//! coordinates, rotation as a Rodrigues vector) so that numbers can be checked against OpenCV
//! output such as `left_intrinsics.yml` line by line.

use nalgebra::{Matrix3, Point2, Point3, Rotation3, Vector3};

use crate::distortion::Distortion;
use crate::error::{CalibError, Result};

/// Intrinsic matrix without skew: `[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraMatrix {
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point x, pixels.
    pub cx: f64,
    /// Principal point y, pixels.
    pub cy: f64,
}

impl CameraMatrix {
    /// The 3×3 matrix K.
    pub fn matrix(&self) -> Matrix3<f64> {
        Matrix3::new(self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0)
    }

    /// K⁻¹.
    pub fn inverse_matrix(&self) -> Matrix3<f64> {
        Matrix3::new(
            1.0 / self.fx,
            0.0,
            -self.cx / self.fx,
            0.0,
            1.0 / self.fy,
            -self.cy / self.fy,
            0.0,
            0.0,
            1.0,
        )
    }

    /// Normalised coordinates → pixels.
    pub fn to_pixel(&self, p: Point2<f64>) -> Point2<f64> {
        Point2::new(self.fx * p.x + self.cx, self.fy * p.y + self.cy)
    }

    /// Pixels → normalised coordinates.
    pub fn to_normalised(&self, p: Point2<f64>) -> Point2<f64> {
        Point2::new((p.x - self.cx) / self.fx, (p.y - self.cy) / self.fy)
    }
}

/// Pose of a board in the camera frame: `X_cam = R·X_board + t`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Rotation as a Rodrigues vector (axis × angle, radians), OpenCV's `rvec`.
    pub rotation: Vector3<f64>,
    /// Translation, in the board's length unit, OpenCV's `tvec`.
    pub translation: Vector3<f64>,
}

impl Pose {
    /// The rotation matrix R.
    pub fn rotation_matrix(&self) -> Rotation3<f64> {
        Rotation3::from_scaled_axis(self.rotation)
    }

    /// Board point → camera frame.
    pub fn transform(&self, p: &Point3<f64>) -> Point3<f64> {
        self.rotation_matrix() * p + self.translation
    }
}

/// A calibrated camera: intrinsics plus distortion.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Intrinsic matrix.
    pub matrix: CameraMatrix,
    /// Lens distortion.
    pub distortion: Distortion,
}

impl Camera {
    /// Projects a board point seen under `pose` to pixels.
    ///
    /// Fails with [`CalibError::BehindCamera`] when the point is not in front of the camera.
    pub fn project(&self, pose: &Pose, p: &Point3<f64>) -> Result<Point2<f64>> {
        let c = pose.transform(p);
        project_camera_point(&self.matrix, &self.distortion, &c).ok_or(CalibError::BehindCamera {
            x: p.x,
            y: p.y,
            z: p.z,
            depth: c.z,
        })
    }

    /// Removes lens distortion from a pixel: where the pixel would be under an ideal pinhole
    /// with the same K.
    pub fn undistort_pixel(&self, p: Point2<f64>) -> Result<Point2<f64>> {
        let n = self.matrix.to_normalised(p);
        Ok(self.matrix.to_pixel(self.distortion.undistort(n)?))
    }

    /// Adds lens distortion to an ideal pinhole pixel.
    pub fn distort_pixel(&self, p: Point2<f64>) -> Point2<f64> {
        let n = self.matrix.to_normalised(p);
        self.matrix.to_pixel(self.distortion.distort(n))
    }
}

/// Projects a point given in camera coordinates; `None` when it is not in front (Z ≤ 0).
pub(crate) fn project_camera_point(
    k: &CameraMatrix,
    d: &Distortion,
    c: &Point3<f64>,
) -> Option<Point2<f64>> {
    if c.z.is_nan() || c.z <= 1e-12 {
        return None;
    }
    let n = Point2::new(c.x / c.z, c.y / c.z);
    Some(k.to_pixel(d.distort(n)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera() -> Camera {
        Camera {
            matrix: CameraMatrix {
                fx: 500.0,
                fy: 510.0,
                cx: 320.0,
                cy: 240.0,
            },
            distortion: Distortion::from_array([-0.2, 0.05, 0.001, -0.002, 0.0]),
        }
    }

    #[test]
    fn matrix_and_inverse_agree() {
        let k = camera().matrix;
        let prod = k.matrix() * k.inverse_matrix();
        assert!((prod - Matrix3::identity()).norm() < 1e-12);
    }

    #[test]
    fn optical_axis_projects_to_principal_point() {
        let pose = Pose {
            rotation: Vector3::zeros(),
            translation: Vector3::new(0.0, 0.0, 2.0),
        };
        let p = camera().project(&pose, &Point3::origin()).unwrap();
        assert!((p - Point2::new(320.0, 240.0)).norm() < 1e-12);
    }

    #[test]
    fn point_behind_is_an_error() {
        let pose = Pose {
            rotation: Vector3::zeros(),
            translation: Vector3::new(0.0, 0.0, -1.0),
        };
        let err = camera().project(&pose, &Point3::origin()).unwrap_err();
        assert!(matches!(err, CalibError::BehindCamera { .. }), "{err}");
    }

    #[test]
    fn undistort_pixel_inverts_distort_pixel() {
        let cam = camera();
        let p = Point2::new(600.0, 50.0);
        let back = cam.undistort_pixel(cam.distort_pixel(p)).unwrap();
        assert!((back - p).norm() < 1e-6);
    }
}
