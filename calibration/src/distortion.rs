//! Lens distortion in OpenCV's five-coefficient model (k1, k2, p1, p2, k3).
//!
//! The same model and coefficient order as OpenCV's `calibrateCamera`, so results can be compared
//! with (and handed to) OpenCV-based tools directly. The model acts on normalised image
//! coordinates `(x, y) = (X/Z, Y/Z)`:
//!
//! ```text
//! r² = x² + y²,  radial = 1 + k1·r² + k2·r⁴ + k3·r⁶
//! x_d = x·radial + 2·p1·x·y + p2·(r² + 2x²)
//! y_d = y·radial + p1·(r² + 2y²) + 2·p2·x·y
//! ```
//!
//! Removing distortion has no closed form; [`Distortion::undistort`] solves it by Newton's method.

use nalgebra::{Matrix2, Point2, Vector2};

use crate::error::{CalibError, Result};

/// OpenCV distortion coefficients, in OpenCV's order.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Distortion {
    /// Radial, r².
    pub k1: f64,
    /// Radial, r⁴.
    pub k2: f64,
    /// Tangential (decentring), first.
    pub p1: f64,
    /// Tangential (decentring), second.
    pub p2: f64,
    /// Radial, r⁶.
    pub k3: f64,
}

impl Distortion {
    /// No distortion.
    pub fn none() -> Self {
        Self::default()
    }

    /// The coefficients as OpenCV lists them: `[k1, k2, p1, p2, k3]`.
    pub fn to_array(&self) -> [f64; 5] {
        [self.k1, self.k2, self.p1, self.p2, self.k3]
    }

    /// Builds from OpenCV's order `[k1, k2, p1, p2, k3]`.
    pub fn from_array(c: [f64; 5]) -> Self {
        Self {
            k1: c[0],
            k2: c[1],
            p1: c[2],
            p2: c[3],
            k3: c[4],
        }
    }

    /// Applies the distortion to an ideal normalised point.
    pub fn distort(&self, p: Point2<f64>) -> Point2<f64> {
        let (x, y) = (p.x, p.y);
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        Point2::new(
            x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x),
            y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y,
        )
    }

    /// Jacobian of [`Self::distort`] with respect to the ideal point.
    fn distort_jacobian(&self, p: Point2<f64>) -> Matrix2<f64> {
        let (x, y) = (p.x, p.y);
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        // d(radial)/d(r²)
        let dr = self.k1 + r2 * (2.0 * self.k2 + 3.0 * r2 * self.k3);
        let dxdx = radial + 2.0 * x * x * dr + 2.0 * self.p1 * y + 6.0 * self.p2 * x;
        let dxdy = 2.0 * x * y * dr + 2.0 * self.p1 * x + 2.0 * self.p2 * y;
        let dydx = 2.0 * x * y * dr + 2.0 * self.p1 * x + 2.0 * self.p2 * y;
        let dydy = radial + 2.0 * y * y * dr + 6.0 * self.p1 * y + 2.0 * self.p2 * x;
        Matrix2::new(dxdx, dxdy, dydx, dydy)
    }

    /// Removes the distortion from a distorted normalised point (Newton, ≤ 30 steps).
    ///
    /// Fails when Newton does not converge to 1e-12, which happens only far outside the region
    /// where the polynomial is monotone (i.e. outside the calibrated field of view).
    pub fn undistort(&self, distorted: Point2<f64>) -> Result<Point2<f64>> {
        let mut p = distorted;
        for _ in 0..30 {
            let f = self.distort(p) - distorted;
            if f.norm() < 1e-12 {
                return Ok(p);
            }
            let j = self.distort_jacobian(p);
            let Some(ji) = j.try_inverse() else { break };
            let step: Vector2<f64> = ji * f;
            p -= step;
            if !(p.x.is_finite() && p.y.is_finite()) {
                break;
            }
        }
        let residual = (self.distort(p) - distorted).norm();
        if residual < 1e-9 {
            return Ok(p);
        }
        Err(CalibError::Optimisation {
            reason: format!(
                "undistortion of ({}, {}) did not converge (residual {residual:e}); the point is \
                 outside the range where the distortion model is invertible",
                distorted.x, distorted.y
            ),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn opencv_left() -> Distortion {
        Distortion::from_array([-0.26637, -0.03859, 0.00178, -0.00028, 0.23839])
    }

    #[test]
    fn zero_distortion_is_identity() {
        let p = Point2::new(0.3, -0.2);
        assert_eq!(Distortion::none().distort(p), p);
    }

    #[test]
    fn undistort_inverts_distort() {
        let d = opencv_left();
        for &(x, y) in &[(0.0, 0.0), (0.3, -0.2), (-0.5, 0.4), (0.6, 0.45)] {
            let p = Point2::new(x, y);
            let back = d.undistort(d.distort(p)).unwrap();
            assert!((back - p).norm() < 1e-10, "{p:?} -> {back:?}");
        }
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let d = opencv_left();
        let p = Point2::new(0.31, -0.27);
        let j = d.distort_jacobian(p);
        let h = 1e-7;
        let dx =
            (d.distort(p + Vector2::new(h, 0.0)) - d.distort(p - Vector2::new(h, 0.0))) / (2.0 * h);
        let dy =
            (d.distort(p + Vector2::new(0.0, h)) - d.distort(p - Vector2::new(0.0, h))) / (2.0 * h);
        assert!((j[(0, 0)] - dx.x).abs() < 1e-7 && (j[(1, 0)] - dx.y).abs() < 1e-7);
        assert!((j[(0, 1)] - dy.x).abs() < 1e-7 && (j[(1, 1)] - dy.y).abs() < 1e-7);
    }

    #[test]
    fn array_order_is_opencv_order() {
        let d = opencv_left();
        assert_eq!(d.to_array()[2], 0.00178);
        assert_eq!(Distortion::from_array(d.to_array()), d);
    }
}
