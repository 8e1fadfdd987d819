//! Plane-to-plane homographies: the type, point mapping both ways, and the normalised DLT.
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

/// A 3×3 projective map of the plane together with its inverse.
///
/// Both directions are stored so that mapping event pixels into the frame and back costs the
/// same. Construction refuses non-finite and singular matrices, so every `Homography` value is
/// invertible.
#[derive(Clone, Debug, PartialEq)]
pub struct Homography {
    forward: Matrix3<f64>,
    inverse: Matrix3<f64>,
}

impl Homography {
    /// The identity map.
    pub fn identity() -> Self {
        Self {
            forward: Matrix3::identity(),
            inverse: Matrix3::identity(),
        }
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
        let forward = canonical_scale(unit);
        let inverse = forward
            .try_inverse()
            .ok_or(CalibError::SingularHomography {
                ratio,
                limit: SINGULAR_LIMIT,
            })?;
        Ok(Self {
            forward,
            inverse: canonical_scale(inverse),
        })
    }

    /// The matrix, scaled so that `h[(2,2)] = 1` where possible.
    pub fn matrix(&self) -> &Matrix3<f64> {
        &self.forward
    }

    /// The matrix of the inverse map.
    pub fn inverse_matrix(&self) -> &Matrix3<f64> {
        &self.inverse
    }

    /// The inverse homography.
    pub fn inverse(&self) -> Homography {
        Self {
            forward: self.inverse,
            inverse: self.forward,
        }
    }

    /// The map `other` followed by `self`.
    pub fn compose(&self, other: &Homography) -> Result<Homography> {
        Homography::from_matrix(self.forward * other.forward)
    }

    /// Maps one point (sub-pixel). Fails if it lands on the line at infinity.
    pub fn map(&self, p: Point2<f64>) -> Result<Point2<f64>> {
        apply(&self.forward, p, 0)
    }

    /// Maps one point through the inverse homography.
    pub fn map_inverse(&self, p: Point2<f64>) -> Result<Point2<f64>> {
        apply(&self.inverse, p, 0)
    }

    /// Maps a list of points; the error names the first point that goes to infinity.
    pub fn map_points(&self, points: &[Point2<f64>]) -> Result<Vec<Point2<f64>>> {
        map_all(&self.forward, points)
    }

    /// Maps a list of points through the inverse homography.
    pub fn map_points_inverse(&self, points: &[Point2<f64>]) -> Result<Vec<Point2<f64>>> {
        map_all(&self.inverse, points)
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
        let back2 = h.inverse().map(q).unwrap();
        assert!((back2 - p).norm() < 1e-9);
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
