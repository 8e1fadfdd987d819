//! Plane-to-plane homographies: the workspace's one homography type, point mapping both ways,
//! and the normalised DLT.
//!
//! In the beamsplitter rig the event sensor and the frame camera look through one lens axis, so a
//! single homography maps event pixels into the frame. The direct linear transform (DLT) gives
//! it in closed form from four or more correspondences; Hartley's normalisation (centroid at the
//! origin, mean distance √2) is what makes that closed form numerically usable with pixel
//! coordinates in the hundreds. Robust fitting and nonlinear refinement build on this module in
//! [`crate::ransac`] and [`crate::homography_fit`].
//!
//! nalgebra's SVD is thin (an 8×9 system yields only eight right singular vectors), so the null
//! vector is taken as the eigenvector of the smallest eigenvalue of the 9×9 matrix AᵀA.

use nalgebra::{Matrix3, Point2, SMatrix, SymmetricEigen, Vector3};

use crate::error::{check_finite_points, CalibError, Result};
use crate::residual::ResidualReport;

/// Singular-value ratio under which a homography (scaled to unit Frobenius norm) counts as
/// singular. Loose because pixel-coordinate homographies with large translations are legitimately
/// ill-conditioned; the DLT applies the tighter [`NORMALISED_SINGULAR_LIMIT`] in normalised
/// coordinates, where a healthy homography has singular values of order one.
const SINGULAR_LIMIT: f64 = 1e-14;

/// Singular-value ratio limit for the homography between Hartley-normalised point sets.
pub(crate) const NORMALISED_SINGULAR_LIMIT: f64 = 1e-8;

/// Smallest over largest variance of a normalised point set below which it counts as collinear.
/// A ratio of 1e-6 is a spread of 0.1 % across the line: such a set does not fix a homography.
const COLLINEAR_LIMIT: f64 = 1e-6;

/// A plane-to-plane projective map: `(x, y) ↦ H·(x, y, 1)ᵀ`, dehomogenised. The one homography
/// type of the workspace: calibration fits it, the root crate's event → frame alignment maps
/// events through it, and its simulator moves cameras and objects, renders textured planes and
/// resamples frames onto an event sensor with it.
///
/// It is one `Copy` 3×3 matrix, made either way:
/// - checked: [`Homography::from_matrix`] refuses non-finite and (near) singular matrices and
///   rescales to `h[(2,2)] = 1` (what the fits return);
/// - as given: [`Homography::new`], [`Homography::from_row_major`] and the elementary maps
///   ([`translation`](Self::translation), [`rotation`](Self::rotation), [`scale`](Self::scale),
///   [`perspective`](Self::perspective)) and their products ([`then_after`](Self::then_after))
///   keep every entry and the overall sign. A homography and its negation are the same map of
///   the plane, but the sign of `w` tells which side of a plane's horizon a point is on, which
///   the simulator relies on ([`apply_in_front`](Self::apply_in_front),
///   [`oriented_at`](Self::oriented_at)).
///
/// Files store it as 9 numbers, row-major ([`to_row_major`](Self::to_row_major)); the hot
/// loops use the allocation-free `#[inline]` [`apply`](Self::apply),
/// [`apply_in_front`](Self::apply_in_front) and [`project`](Self::project).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Homography(Matrix3<f64>);

impl Homography {
    /// The identity map.
    #[rustfmt::skip]
    pub const IDENTITY: Self = Self(Matrix3::new(
        1.0, 0.0, 0.0,
        0.0, 1.0, 0.0,
        0.0, 0.0, 1.0,
    ));

    /// The identity map.
    pub fn identity() -> Self {
        Self::IDENTITY
    }

    /// The matrix as given: no check, no rescaling.
    pub const fn new(m: Matrix3<f64>) -> Self {
        Self(m)
    }

    /// From 9 numbers, row-major (`h[0..3]` is the first row), as files store it; as given.
    pub fn from_row_major(h: [f64; 9]) -> Self {
        Self(Matrix3::from_row_slice(&h))
    }

    /// The 9 entries, row-major, as files store them.
    pub fn to_row_major(&self) -> [f64; 9] {
        let m = &self.0;
        std::array::from_fn(|i| m[(i / 3, i % 3)])
    }

    /// Translation by `(tx, ty)`.
    #[rustfmt::skip]
    pub fn translation(tx: f64, ty: f64) -> Self {
        Self(Matrix3::new(
            1.0, 0.0, tx,
            0.0, 1.0, ty,
            0.0, 0.0, 1.0,
        ))
    }

    /// Rotation by `theta` radians (counter-clockwise in a y-up frame, clockwise on screen).
    #[rustfmt::skip]
    pub fn rotation(theta: f64) -> Self {
        let (s, c) = theta.sin_cos();
        Self(Matrix3::new(
            c, -s, 0.0,
            s, c, 0.0,
            0.0, 0.0, 1.0,
        ))
    }

    /// Uniform scaling by `s` about the origin.
    #[rustfmt::skip]
    pub fn scale(s: f64) -> Self {
        Self(Matrix3::new(
            s, 0.0, 0.0,
            0.0, s, 0.0,
            0.0, 0.0, 1.0,
        ))
    }

    /// The pure projective part `[[1,0,0],[0,1,0],[px,py,1]]`: a plane tilted about the
    /// origin's axes (`px`, `py` in 1/length units).
    #[rustfmt::skip]
    pub fn perspective(px: f64, py: f64) -> Self {
        Self(Matrix3::new(
            1.0, 0.0, 0.0,
            0.0, 1.0, 0.0,
            px, py, 1.0,
        ))
    }

    /// Wraps a matrix, refusing NaN/infinite entries and (near) singular matrices.
    ///
    /// The matrix is rescaled (a homography is defined up to scale) so that `h[(2,2)] = 1` when
    /// that entry is not tiny, and to unit Frobenius norm otherwise.
    pub fn from_matrix(m: Matrix3<f64>) -> Result<Self> {
        for (index, &value) in m.iter().enumerate() {
            if !value.is_finite() {
                return Err(CalibError::NonFinite {
                    what: "homography matrix (column-major)",
                    index,
                    value,
                });
            }
        }
        let norm = m.norm();
        if norm == 0.0 {
            return Err(CalibError::SingularHomography {
                ratio: 0.0,
                limit: SINGULAR_LIMIT,
            });
        }
        let unit = m / norm;
        let ratio = singular_ratio(&unit);
        if ratio < SINGULAR_LIMIT {
            return Err(CalibError::SingularHomography {
                ratio,
                limit: SINGULAR_LIMIT,
            });
        }
        Ok(Self(canonical_scale(unit)))
    }

    /// The matrix (scaled so that `h[(2,2)] = 1` where possible when made by
    /// [`from_matrix`](Self::from_matrix)).
    pub fn matrix(&self) -> &Matrix3<f64> {
        &self.0
    }

    /// The map `other` followed by `self` (`self · other`), entries as they come.
    pub fn then_after(&self, other: &Homography) -> Homography {
        Self(self.0 * other.0)
    }

    /// The inverse map, `None` when singular or not finite. It is the adjugate scaled by
    /// `sign(det) / max|entry|`: a positive multiple of the true inverse (so `w` keeps its
    /// sign) whose entries stay in range whatever the determinant.
    pub fn inverse(&self) -> Option<Homography> {
        let m = &self.0;
        let c00 = m[(1, 1)] * m[(2, 2)] - m[(1, 2)] * m[(2, 1)];
        let c01 = m[(1, 2)] * m[(2, 0)] - m[(1, 0)] * m[(2, 2)];
        let c02 = m[(1, 0)] * m[(2, 1)] - m[(1, 1)] * m[(2, 0)];
        let det = m[(0, 0)] * c00 + m[(0, 1)] * c01 + m[(0, 2)] * c02;
        #[rustfmt::skip]
        let adj = Matrix3::new(
            c00,
            m[(0, 2)] * m[(2, 1)] - m[(0, 1)] * m[(2, 2)],
            m[(0, 1)] * m[(1, 2)] - m[(0, 2)] * m[(1, 1)],
            c01,
            m[(0, 0)] * m[(2, 2)] - m[(0, 2)] * m[(2, 0)],
            m[(0, 2)] * m[(1, 0)] - m[(0, 0)] * m[(1, 2)],
            c02,
            m[(0, 1)] * m[(2, 0)] - m[(0, 0)] * m[(2, 1)],
            m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)],
        );
        let max = adj.iter().fold(0.0f64, |a, &v| a.max(v.abs()));
        if !det.is_finite() || det == 0.0 || !max.is_finite() || max == 0.0 {
            return None;
        }
        // adj/det is the inverse; divide by max·sign(det) instead (same map, bounded entries).
        let k = det.signum() / max;
        Some(Self(adj.map(|v| v * k)))
    }

    /// Maps one point (sub-pixel). Fails if it lands on the line at infinity.
    pub fn map(&self, p: Point2<f64>) -> Result<Point2<f64>> {
        apply(&self.0, p, 0)
    }

    /// Maps one point through the inverse homography.
    pub fn map_inverse(&self, p: Point2<f64>) -> Result<Point2<f64>> {
        apply(&self.inverse_or_error()?.0, p, 0)
    }

    /// Maps a list of points; the error names the first point that goes to infinity.
    pub fn map_points(&self, points: &[Point2<f64>]) -> Result<Vec<Point2<f64>>> {
        map_all(&self.0, points)
    }

    /// Maps a list of points through the inverse homography.
    pub fn map_points_inverse(&self, points: &[Point2<f64>]) -> Result<Vec<Point2<f64>>> {
        map_all(&self.inverse_or_error()?.0, points)
    }

    fn inverse_or_error(&self) -> Result<Homography> {
        self.inverse().ok_or(CalibError::SingularHomography {
            ratio: 0.0,
            limit: SINGULAR_LIMIT,
        })
    }

    /// `(u, v, w)`: the mapped point `(u, v)` and its projective denominator `w`, unchecked
    /// (`w = 0` gives infinities, NaN input NaN).
    #[inline]
    pub fn project(&self, x: f64, y: f64) -> (f64, f64, f64) {
        let m = &self.0;
        let w = m[(2, 0)] * x + m[(2, 1)] * y + m[(2, 2)];
        let u = (m[(0, 0)] * x + m[(0, 1)] * y + m[(0, 2)]) / w;
        let v = (m[(1, 0)] * x + m[(1, 1)] * y + m[(1, 2)]) / w;
        (u, v, w)
    }

    /// The mapped point, unchecked: for hot loops whose map is known to stay finite over their
    /// domain (checked once, as the event → frame alignment does over the sensor).
    #[inline]
    pub fn apply(&self, x: f64, y: f64) -> (f64, f64) {
        let (u, v, _) = self.project(x, y);
        (u, v)
    }

    /// The mapped point when it lies in front (`w > 0`); `None` when it maps to infinity or
    /// behind the plane (`w ≤ 0` or NaN).
    #[inline]
    pub fn apply_in_front(&self, x: f64, y: f64) -> Option<(f64, f64)> {
        let m = &self.0;
        let w = m[(2, 0)] * x + m[(2, 1)] * y + m[(2, 2)];
        if w.is_nan() || w <= 0.0 {
            return None;
        }
        Some((
            (m[(0, 0)] * x + m[(0, 1)] * y + m[(0, 2)]) / w,
            (m[(1, 0)] * x + m[(1, 1)] * y + m[(1, 2)]) / w,
        ))
    }

    /// The same map with `w > 0` at `(x, y)` (the negated matrix where `w < 0` there).
    pub fn oriented_at(&self, x: f64, y: f64) -> Self {
        let m = &self.0;
        let w = m[(2, 0)] * x + m[(2, 1)] * y + m[(2, 2)];
        if w < 0.0 {
            Self(-self.0)
        } else {
            *self
        }
    }

    /// True when every entry is finite.
    pub fn is_finite(&self) -> bool {
        self.0.iter().all(|v| v.is_finite())
    }

    /// Forward transfer residuals `|H·srcᵢ − dstᵢ|` in destination pixels.
    pub fn transfer_residuals(
        &self,
        src: &[Point2<f64>],
        dst: &[Point2<f64>],
    ) -> Result<ResidualReport> {
        check_pairs("homography residuals", src, dst)?;
        let mapped = self.map_points(src)?;
        Ok(ResidualReport::between(&mapped, dst))
    }
}

/// Rescales so that `m[(2,2)] = 1` unless that entry is tiny relative to the matrix.
fn canonical_scale(m: Matrix3<f64>) -> Matrix3<f64> {
    let h33 = m[(2, 2)];
    if h33.abs() > 1e-8 * m.norm() {
        m / h33
    } else {
        m / m.norm()
    }
}

/// Smallest over largest singular value.
pub(crate) fn singular_ratio(m: &Matrix3<f64>) -> f64 {
    let s = m.singular_values();
    let max = s.max();
    if max > 0.0 {
        s.min() / max
    } else {
        0.0
    }
}

/// Applies `m` to a point, refusing results at (or numerically near) infinity.
pub(crate) fn apply(m: &Matrix3<f64>, p: Point2<f64>, index: usize) -> Result<Point2<f64>> {
    let v = m * Vector3::new(p.x, p.y, 1.0);
    let scale = m.row(2).abs().sum() * (p.x.abs() + p.y.abs() + 1.0);
    if v.z.is_nan() || v.z.abs() <= 1e-12 * scale || !v.x.is_finite() || !v.y.is_finite() {
        return Err(CalibError::PointAtInfinity {
            index,
            x: p.x,
            y: p.y,
            w: v.z,
        });
    }
    Ok(Point2::new(v.x / v.z, v.y / v.z))
}

fn map_all(m: &Matrix3<f64>, points: &[Point2<f64>]) -> Result<Vec<Point2<f64>>> {
    points
        .iter()
        .enumerate()
        .map(|(i, &p)| apply(m, p, i))
        .collect()
}

/// Checks two correspondence lists: same length, finite coordinates.
pub(crate) fn check_pairs(
    what: &'static str,
    src: &[Point2<f64>],
    dst: &[Point2<f64>],
) -> Result<()> {
    if src.len() != dst.len() {
        return Err(CalibError::LengthMismatch {
            what,
            left: src.len(),
            right: dst.len(),
        });
    }
    check_finite_points("source points", src)?;
    check_finite_points("destination points", dst)
}

/// A Hartley normalising similarity: `T·p` has its centroid at the origin and mean distance √2.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Normaliser {
    /// The similarity as a matrix.
    pub matrix: Matrix3<f64>,
}

impl Normaliser {
    /// Builds the normaliser of a point set; fails if all points coincide.
    pub fn of(what: &'static str, points: &[Point2<f64>]) -> Result<Self> {
        let n = points.len() as f64;
        let (sx, sy) = points
            .iter()
            .fold((0.0, 0.0), |(sx, sy), p| (sx + p.x, sy + p.y));
        let (cx, cy) = (sx / n, sy / n);
        let mean_dist = points
            .iter()
            .map(|p| ((p.x - cx).powi(2) + (p.y - cy).powi(2)).sqrt())
            .sum::<f64>()
            / n;
        let magnitude = cx.abs().max(cy.abs()).max(1.0);
        if mean_dist.is_nan() || mean_dist <= 1e-12 * magnitude {
            return Err(CalibError::Degenerate {
                what,
                reason: format!("all {} points coincide at ({cx}, {cy})", points.len()),
            });
        }
        let scale = std::f64::consts::SQRT_2 / mean_dist;
        #[rustfmt::skip]
        let matrix = Matrix3::new(
            scale, 0.0, -scale * cx,
            0.0, scale, -scale * cy,
            0.0, 0.0, 1.0,
        );
        Ok(Self { matrix })
    }

    /// Applies the similarity to a point.
    pub fn apply(&self, p: &Point2<f64>) -> Point2<f64> {
        let m = &self.matrix;
        Point2::new(m[(0, 0)] * p.x + m[(0, 2)], m[(1, 1)] * p.y + m[(1, 2)])
    }

    /// The inverse similarity.
    pub fn inverse_matrix(&self) -> Matrix3<f64> {
        let m = &self.matrix;
        let s = m[(0, 0)];
        #[rustfmt::skip]
        let inv = Matrix3::new(
            1.0 / s, 0.0, -m[(0, 2)] / s,
            0.0, 1.0 / s, -m[(1, 2)] / s,
            0.0, 0.0, 1.0,
        );
        inv
    }
}

/// Fails with [`CalibError::Degenerate`] when a (normalised) point set lies on a line.
pub(crate) fn check_not_collinear(
    what: &'static str,
    side: &str,
    normalised: &[Point2<f64>],
) -> Result<()> {
    let n = normalised.len() as f64;
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in normalised {
        sxx += p.x * p.x;
        sxy += p.x * p.y;
        syy += p.y * p.y;
    }
    let (sxx, sxy, syy) = (sxx / n, sxy / n, syy / n);
    let half_trace = 0.5 * (sxx + syy);
    let disc = (0.25 * (sxx - syy).powi(2) + sxy * sxy).sqrt();
    let (hi, lo) = (half_trace + disc, half_trace - disc);
    let ratio = if hi > 0.0 { lo.max(0.0) / hi } else { 0.0 };
    if ratio < COLLINEAR_LIMIT {
        return Err(CalibError::Degenerate {
            what,
            reason: format!(
                "{side} points are collinear (variance ratio {ratio:.3e} < {COLLINEAR_LIMIT:e})"
            ),
        });
    }
    Ok(())
}

/// Homography from point correspondences by the Hartley-normalised DLT (least squares for n > 4).
///
/// Refuses fewer than four pairs, mismatched or non-finite lists, coincident or collinear point
/// sets, a solution that is not unique, and a (near) singular result.
pub fn fit_dlt(src: &[Point2<f64>], dst: &[Point2<f64>]) -> Result<Homography> {
    check_pairs("homography DLT", src, dst)?;
    if src.len() < 4 {
        return Err(CalibError::TooFew {
            what: "homography point pairs",
            needed: 4,
            got: src.len(),
        });
    }
    let ns = Normaliser::of("homography DLT (source)", src)?;
    let nd = Normaliser::of("homography DLT (destination)", dst)?;
    let s: Vec<Point2<f64>> = src.iter().map(|p| ns.apply(p)).collect();
    let d: Vec<Point2<f64>> = dst.iter().map(|p| nd.apply(p)).collect();
    check_not_collinear("homography DLT", "source", &s)?;
    check_not_collinear("homography DLT", "destination", &d)?;
    let h_norm = dlt_normalised(&s, &d)?;
    Homography::from_matrix(nd.inverse_matrix() * h_norm * ns.matrix)
}

/// DLT on already-normalised correspondences; returns the normalised homography.
pub(crate) fn dlt_normalised(s: &[Point2<f64>], d: &[Point2<f64>]) -> Result<Matrix3<f64>> {
    let mut ata = SMatrix::<f64, 9, 9>::zeros();
    for (p, q) in s.iter().zip(d) {
        let (x, y, u, v) = (p.x, p.y, q.x, q.y);
        let r1 = [-x, -y, -1.0, 0.0, 0.0, 0.0, u * x, u * y, u];
        let r2 = [0.0, 0.0, 0.0, -x, -y, -1.0, v * x, v * y, v];
        for i in 0..9 {
            for j in i..9 {
                ata[(i, j)] += r1[i] * r1[j] + r2[i] * r2[j];
            }
        }
    }
    for i in 0..9 {
        for j in 0..i {
            ata[(i, j)] = ata[(j, i)];
        }
    }
    let eig = SymmetricEigen::new(ata);
    let mut order: Vec<usize> = (0..9).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let largest = eig.eigenvalues[order[8]];
    let second = eig.eigenvalues[order[1]];
    if second.is_nan() || second <= 1e-13 * largest {
        return Err(CalibError::Degenerate {
            what: "homography DLT",
            reason: format!(
                "solution is not unique (second-smallest eigenvalue {:.3e} of AᵀA vs largest \
                 {largest:.3e})",
                second
            ),
        });
    }
    let h = eig.eigenvectors.column(order[0]);
    let m = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]);
    let ratio = singular_ratio(&m);
    if ratio.is_nan() || ratio < NORMALISED_SINGULAR_LIMIT {
        return Err(CalibError::SingularHomography {
            ratio,
            limit: NORMALISED_SINGULAR_LIMIT,
        });
    }
    Ok(m)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_h() -> Homography {
        Homography::from_matrix(Matrix3::new(
            1.2, 0.1, 30.0, -0.05, 0.9, 12.0, 2e-4, -1e-4, 1.0,
        ))
        .unwrap()
    }

    fn grid() -> Vec<Point2<f64>> {
        let mut v = Vec::new();
        for j in 0..5 {
            for i in 0..6 {
                v.push(Point2::new(40.0 * i as f64 + 10.0, 35.0 * j as f64 + 5.0));
            }
        }
        v
    }

    #[test]
    fn map_and_inverse_round_trip() {
        let h = sample_h();
        let p = Point2::new(123.4, 56.7);
        let q = h.map(p).unwrap();
        let back = h.map_inverse(q).unwrap();
        assert!((back - p).norm() < 1e-9);
        let back2 = h.inverse().unwrap().map(q).unwrap();
        assert!((back2 - p).norm() < 1e-9);
    }

    #[test]
    fn compose_and_invert() {
        let h = Homography::translation(3.0, -2.0)
            .then_after(&Homography::rotation(0.3))
            .then_after(&Homography::scale(1.7))
            .then_after(&Homography::perspective(1e-3, -2e-3));
        let inv = h.inverse().unwrap();
        for &(x, y) in &[(0.0, 0.0), (10.0, -5.0), (100.0, 50.0)] {
            let (u, v) = h.apply_in_front(x, y).unwrap();
            let (bx, by) = inv.oriented_at(u, v).apply_in_front(u, v).unwrap();
            assert!(
                (bx - x).abs() < 1e-9 && (by - y).abs() < 1e-9,
                "{x},{y} → {bx},{by}"
            );
            assert_eq!(h.apply(x, y), (u, v));
        }
        assert!(Homography::new(Matrix3::zeros()).inverse().is_none());
        // Behind the plane.
        assert!(Homography::perspective(-1.0, 0.0)
            .apply_in_front(2.0, 0.0)
            .is_none());
        let (u, v, w) = Homography::perspective(-1.0, 0.0).project(2.0, 0.0);
        assert_eq!((u, v, w), (-2.0, -0.0, -1.0));
        // The inverse keeps the sign of w: a negated map's inverse is the negated inverse.
        let neg = Homography::new(-h.matrix());
        assert_eq!(neg.inverse().unwrap().matrix(), &-inv.matrix());
        assert_eq!(neg.oriented_at(1.0, 1.0), h);
        // A singular map made as given has no inverse to map through.
        let flat = Homography::new(Matrix3::new(1.0, 2.0, 3.0, 2.0, 4.0, 6.0, 0.0, 0.0, 1.0));
        assert!(matches!(
            flat.map_inverse(Point2::new(1.0, 1.0)),
            Err(CalibError::SingularHomography { .. })
        ));
    }

    #[test]
    fn row_major_round_trip_keeps_entries_and_sign() {
        let r = [1.5, -0.25, 30.0, 0.5, 2.0, -7.0, 1e-4, -2e-4, -1.0];
        let h = Homography::from_row_major(r);
        assert_eq!(h.to_row_major(), r);
        assert_eq!(h.matrix()[(0, 2)], 30.0);
        assert_eq!(h.matrix()[(2, 0)], 1e-4);
        assert_eq!(Homography::IDENTITY, Homography::identity());
        assert_eq!(
            Homography::IDENTITY.to_row_major(),
            [1., 0., 0., 0., 1., 0., 0., 0., 1.]
        );
        // from_matrix rescales to h33 = 1 (and so flips this sign).
        let c = Homography::from_matrix(*h.matrix()).unwrap();
        assert_eq!(c.matrix()[(2, 2)], 1.0);
        assert!((c.matrix()[(0, 0)] + 1.5).abs() < 1e-12);
    }

    #[test]
    fn dlt_recovers_exact_homography() {
        let h = sample_h();
        let src = grid();
        let dst = h.map_points(&src).unwrap();
        let fit = fit_dlt(&src, &dst).unwrap();
        let rep = fit.transfer_residuals(&src, &dst).unwrap();
        assert!(rep.max < 1e-8, "{rep:?}");
        assert!((fit.matrix() - h.matrix()).norm() < 1e-8);
    }

    #[test]
    fn minimal_four_points_work() {
        let h = sample_h();
        let src = [
            Point2::new(0.0, 0.0),
            Point2::new(100.0, 0.0),
            Point2::new(100.0, 80.0),
            Point2::new(0.0, 80.0),
        ];
        let dst = h.map_points(&src).unwrap();
        let fit = fit_dlt(&src, &dst).unwrap();
        assert!(fit.transfer_residuals(&src, &dst).unwrap().max < 1e-8);
    }

    #[test]
    fn too_few_points_is_an_error() {
        let src = [Point2::new(0.0, 0.0); 3];
        let err = fit_dlt(&src, &src).unwrap_err();
        assert!(
            matches!(
                err,
                CalibError::TooFew {
                    got: 3,
                    needed: 4,
                    ..
                }
            ),
            "{err}"
        );
    }

    #[test]
    fn collinear_points_are_degenerate() {
        let src: Vec<_> = (0..10)
            .map(|i| Point2::new(i as f64, 2.0 * i as f64 + 1.0))
            .collect();
        let dst: Vec<_> = (0..10)
            .map(|i| Point2::new(i as f64, (i * i) as f64))
            .collect();
        let err = fit_dlt(&src, &dst).unwrap_err();
        assert!(matches!(err, CalibError::Degenerate { .. }), "{err}");
        assert!(err.to_string().contains("collinear"), "{err}");
    }

    #[test]
    fn three_of_four_collinear_is_refused() {
        let src = [
            Point2::new(0.0, 0.0),
            Point2::new(1.0, 1.0),
            Point2::new(2.0, 2.0),
            Point2::new(0.0, 5.0),
        ];
        let dst = [
            Point2::new(0.0, 0.0),
            Point2::new(1.0, 0.0),
            Point2::new(1.0, 1.0),
            Point2::new(0.0, 1.0),
        ];
        assert!(fit_dlt(&src, &dst).is_err());
    }

    #[test]
    fn nan_input_is_refused() {
        let mut src = grid();
        let dst = src.clone();
        src[3].y = f64::NAN;
        let err = fit_dlt(&src, &dst).unwrap_err();
        assert!(
            matches!(err, CalibError::NonFinite { index: 3, .. }),
            "{err}"
        );
    }

    #[test]
    fn singular_matrix_is_refused() {
        let m = Matrix3::new(1.0, 2.0, 3.0, 2.0, 4.0, 6.0, 0.0, 0.0, 1.0);
        assert!(matches!(
            Homography::from_matrix(m),
            Err(CalibError::SingularHomography { .. })
        ));
        let mut m = Matrix3::identity();
        m[(1, 1)] = f64::INFINITY;
        assert!(matches!(
            Homography::from_matrix(m),
            Err(CalibError::NonFinite { .. })
        ));
    }

    #[test]
    fn point_on_horizon_is_an_error_not_nan() {
        let m = Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0);
        let h = Homography::from_matrix(m).unwrap();
        let err = h.map(Point2::new(-1.0, 3.0)).unwrap_err();
        assert!(matches!(err, CalibError::PointAtInfinity { .. }), "{err}");
    }
}
