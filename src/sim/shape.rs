//! Alpha masks of moving objects, anti-aliased analytically from a signed distance.

/// The outline of an object in its local frame (origin at its centre, reference pixels).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    /// Covers the whole plane: a second textured plane moving over the background.
    Full,
    /// An axis-aligned rectangle of half sizes `half_w` × `half_h`.
    Rect { half_w: f64, half_h: f64 },
    /// An ellipse with radii `rx`, `ry`.
    Ellipse { rx: f64, ry: f64 },
}

impl Shape {
    /// The fraction of a pixel covered, for the pixel whose centre maps to local `(u, v)` with
    /// `px` local units per pixel: a box filter across the edge (`½ − distance/px`, clamped),
    /// exact for a straight edge crossing the pixel.
    #[inline]
    pub fn coverage(&self, u: f64, v: f64, px: f64) -> f32 {
        let sd = match *self {
            Shape::Full => return 1.0,
            Shape::Rect { half_w, half_h } => (u.abs() - half_w).max(v.abs() - half_h),
            Shape::Ellipse { rx, ry } => {
                let g = (u / rx) * (u / rx) + (v / ry) * (v / ry) - 1.0;
                let grad = 2.0 * ((u / (rx * rx)).powi(2) + (v / (ry * ry)).powi(2)).sqrt();
                if grad > 0.0 {
                    g / grad
                } else if g < 0.0 {
                    f64::NEG_INFINITY
                } else {
                    f64::INFINITY
                }
            }
        };
        let c = 0.5 - sd / px;
        if c >= 1.0 {
            1.0
        } else if c > 0.0 {
            c as f32
        } else {
            // Also a NaN distance (a non-finite mapping): not covered.
            0.0
        }
    }

    /// Half extents of the local bounding box; `None` for [`Shape::Full`].
    pub fn half_extent(&self) -> Option<(f64, f64)> {
        match *self {
            Shape::Full => None,
            Shape::Rect { half_w, half_h } => Some((half_w, half_h)),
            Shape::Ellipse { rx, ry } => Some((rx, ry)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coverage_ramps_over_one_pixel() {
        let r = Shape::Rect {
            half_w: 10.0,
            half_h: 5.0,
        };
        assert_eq!(r.coverage(0.0, 0.0, 1.0), 1.0);
        assert_eq!(r.coverage(10.0, 0.0, 1.0), 0.5);
        assert_eq!(r.coverage(10.25, 0.0, 1.0), 0.25);
        assert_eq!(r.coverage(12.0, 0.0, 1.0), 0.0);
        let e = Shape::Ellipse { rx: 8.0, ry: 4.0 };
        assert_eq!(e.coverage(0.0, 0.0, 1.0), 1.0);
        assert!((e.coverage(0.0, 4.0, 1.0) - 0.5).abs() < 1e-6);
        assert!((e.coverage(8.0, 0.0, 2.0) - 0.5).abs() < 1e-6);
        assert_eq!(e.coverage(f64::NAN, 0.0, 1.0), 0.0);
    }
}
