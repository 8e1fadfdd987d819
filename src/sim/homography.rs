//! 3×3 homographies in f64: the camera and object motions of a scene, and the pixel → texture
//! mappings the renderer evaluates per row.

/// A plane-to-plane projective map, row-major; `(x, y) ↦ (h·[x, y, 1])` dehomogenised.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Homography(pub [[f64; 3]; 3]);

impl Homography {
    pub const IDENTITY: Self = Self([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);

    pub fn translation(tx: f64, ty: f64) -> Self {
        Self([[1.0, 0.0, tx], [0.0, 1.0, ty], [0.0, 0.0, 1.0]])
    }

    /// Rotation by `theta` radians (counter-clockwise in a y-up frame, clockwise on screen).
    pub fn rotation(theta: f64) -> Self {
        let (s, c) = theta.sin_cos();
        Self([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    }

    pub fn scale(s: f64) -> Self {
        Self([[s, 0.0, 0.0], [0.0, s, 0.0], [0.0, 0.0, 1.0]])
    }

    /// The pure projective part `[[1,0,0],[0,1,0],[px,py,1]]`: a plane tilted about the
    /// origin's axes (`px`, `py` in 1/length units).
    pub fn perspective(px: f64, py: f64) -> Self {
        Self([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [px, py, 1.0]])
    }

    /// `self ∘ other`: applies `other` first.
    pub fn then_after(&self, other: &Self) -> Self {
        let a = &self.0;
        let b = &other.0;
        let mut m = [[0.0; 3]; 3];
        for (i, row) in m.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
            }
        }
        Self(m)
    }

    /// The inverse, scaled so its largest entry has magnitude 1 (a homography is defined up to
    /// scale; this keeps entries in range whatever the determinant). `None` when singular or not
    /// finite.
    pub fn inverse(&self) -> Option<Self> {
        let m = &self.0;
        let c00 = m[1][1] * m[2][2] - m[1][2] * m[2][1];
        let c01 = m[1][2] * m[2][0] - m[1][0] * m[2][2];
        let c02 = m[1][0] * m[2][1] - m[1][1] * m[2][0];
        let det = m[0][0] * c00 + m[0][1] * c01 + m[0][2] * c02;
        let adj = [
            [
                c00,
                m[0][2] * m[2][1] - m[0][1] * m[2][2],
                m[0][1] * m[1][2] - m[0][2] * m[1][1],
            ],
            [
                c01,
                m[0][0] * m[2][2] - m[0][2] * m[2][0],
                m[0][2] * m[1][0] - m[0][0] * m[1][2],
            ],
            [
                c02,
                m[0][1] * m[2][0] - m[0][0] * m[2][1],
                m[0][0] * m[1][1] - m[0][1] * m[1][0],
            ],
        ];
        let max = adj.iter().flatten().fold(0.0f64, |a, &v| a.max(v.abs()));
        if !det.is_finite() || det == 0.0 || !max.is_finite() || max == 0.0 {
            return None;
        }
        // adj/det is the inverse; divide by max·sign(det) instead (same map, bounded entries).
        let k = det.signum() / max;
        let mut inv = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                inv[i][j] = adj[i][j] * k;
            }
        }
        Some(Self(inv))
    }

    /// Maps a point; `None` when it maps to infinity or behind the plane (w ≤ 0).
    #[inline]
    pub fn apply(&self, x: f64, y: f64) -> Option<(f64, f64)> {
        let m = &self.0;
        let w = m[2][0] * x + m[2][1] * y + m[2][2];
        if w.is_nan() || w <= 0.0 {
            return None;
        }
        Some((
            (m[0][0] * x + m[0][1] * y + m[0][2]) / w,
            (m[1][0] * x + m[1][1] * y + m[1][2]) / w,
        ))
    }

    /// The same map with `w > 0` at `(x, y)` (a homography and its negation are the same map;
    /// the renderer relies on the sign to tell the visible half-plane from the horizon).
    pub fn oriented_at(&self, x: f64, y: f64) -> Self {
        let m = &self.0;
        let w = m[2][0] * x + m[2][1] * y + m[2][2];
        if w < 0.0 {
            let mut n = self.0;
            n.iter_mut().flatten().for_each(|v| *v = -*v);
            Self(n)
        } else {
            *self
        }
    }

    pub fn is_finite(&self) -> bool {
        self.0.iter().flatten().all(|v| v.is_finite())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compose_and_invert() {
        let h = Homography::translation(3.0, -2.0)
            .then_after(&Homography::rotation(0.3))
            .then_after(&Homography::scale(1.7))
            .then_after(&Homography::perspective(1e-3, -2e-3));
        let inv = h.inverse().unwrap();
        for &(x, y) in &[(0.0, 0.0), (10.0, -5.0), (100.0, 50.0)] {
            let (u, v) = h.apply(x, y).unwrap();
            let (bx, by) = inv.oriented_at(u, v).apply(u, v).unwrap();
            assert!(
                (bx - x).abs() < 1e-9 && (by - y).abs() < 1e-9,
                "{x},{y} → {bx},{by}"
            );
        }
        assert!(Homography([[0.0; 3]; 3]).inverse().is_none());
        // Behind the plane.
        assert!(Homography::perspective(-1.0, 0.0).apply(2.0, 0.0).is_none());
    }
}
