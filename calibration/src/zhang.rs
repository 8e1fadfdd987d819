//! Closed-form starting values for calibration from board homographies (Zhang, 2000).
//!
//! Each view of a planar board gives a homography `H = λ·K·[r1 r2 t]`. Because `r1`, `r2` are
//! orthonormal, every view yields two linear constraints on the conic `B = K⁻ᵀK⁻¹`:
//! `h1ᵀBh2 = 0` and `h1ᵀBh1 = h2ᵀBh2`. With zero skew B has five unknowns up to scale (four
//! with `fx = fy`), so two views determine it. The linear solution ignores lens distortion, so it
//! is only a starting point for [`crate::intrinsics`]; when it comes out non-physical (too few or
//! too similar views, strong distortion) the fallback fixes the principal point at the image
//! centre and solves only for the focal length(s), as OpenCV's initialisation does.
//!
//! Image coordinates are first mapped to roughly [-1, 1] by a similarity: the constraint matrix
//! mixes entries of order 1 and of order (image size)², and the eigen solve would otherwise lose
//! most of its precision.

use nalgebra::{DMatrix, Matrix3, Vector3};

use crate::camera::{CameraMatrix, Pose};
use crate::error::{CalibError, Result};
use crate::homography::Homography;

/// Which formula produced the starting intrinsics.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum InitMethod {
    /// Zhang's closed form for `B = K⁻ᵀK⁻¹` (principal point estimated).
    Zhang,
    /// Principal point at the image centre, focal length(s) by least squares.
    CentredPrincipalPoint,
}

/// Similarity taking pixels of a `width × height` image to roughly [-1, 1]².
fn image_normaliser(width: usize, height: usize) -> Matrix3<f64> {
    let s = 2.0 / (width + height) as f64;
    let (cx, cy) = ((width as f64 - 1.0) / 2.0, (height as f64 - 1.0) / 2.0);
    Matrix3::new(s, 0.0, -s * cx, 0.0, s, -s * cy, 0.0, 0.0, 1.0)
}

/// Entries of `v_ij` with `hᵢᵀ B hⱼ = v_ij · (b11, b22, b13, b23, b33)` for zero-skew B.
fn v(hi: &Vector3<f64>, hj: &Vector3<f64>) -> [f64; 5] {
    [
        hi.x * hj.x,
        hi.y * hj.y,
        hi.x * hj.z + hi.z * hj.x,
        hi.y * hj.z + hi.z * hj.y,
        hi.z * hj.z,
    ]
}

/// The two constraint rows of one (normalised-image) homography, each scaled to unit length so
/// that every view counts equally.
fn constraint_rows(h: &Matrix3<f64>) -> [[f64; 5]; 2] {
    let h1: Vector3<f64> = h.column(0).into();
    let h2: Vector3<f64> = h.column(1).into();
    let v12 = v(&h1, &h2);
    let v11 = v(&h1, &h1);
    let v22 = v(&h2, &h2);
    let mut diff = [0.0; 5];
    for k in 0..5 {
        diff[k] = v11[k] - v22[k];
    }
    let unit = |r: [f64; 5]| {
        let n = r.iter().map(|x| x * x).sum::<f64>().sqrt();
        if n > 0.0 {
            r.map(|x| x / n)
        } else {
            r
        }
    };
    [unit(v12), unit(diff)]
}

/// Smallest-eigenvalue eigenvector of `AᵀA` (the least-squares null vector).
fn null_vector(rows: &[Vec<f64>]) -> Vec<f64> {
    let n = rows[0].len();
    let a = DMatrix::from_fn(rows.len(), n, |i, j| rows[i][j]);
    let eig = a.tr_mul(&a).symmetric_eigen();
    let i = eig.eigenvalues.imin();
    eig.eigenvectors.column(i).iter().copied().collect()
}

/// Zhang's closed form on normalised-image homographies.
fn zhang_normalised(hs: &[Matrix3<f64>], fix_aspect: bool) -> Result<CameraMatrix> {
    let mut rows = Vec::new();
    for h in hs {
        for r in constraint_rows(h) {
            rows.push(if fix_aspect {
                vec![r[0] + r[1], r[2], r[3], r[4]]
            } else {
                r.to_vec()
            });
        }
    }
    let b = null_vector(&rows);
    let (mut b11, mut b22, mut b13, mut b23, mut b33) = if fix_aspect {
        (b[0], b[0], b[1], b[2], b[3])
    } else {
        (b[0], b[1], b[2], b[3], b[4])
    };
    if b11 < 0.0 {
        (b11, b22, b13, b23, b33) = (-b11, -b22, -b13, -b23, -b33);
    }
    if !(b11 > 0.0 && b22 > 0.0) {
        return Err(CalibError::IntrinsicsInit {
            reason: format!("conic B is not positive definite (B11 {b11:e}, B22 {b22:e})"),
        });
    }
    let cx = -b13 / b11;
    let cy = -b23 / b22;
    let lambda = b33 - b13 * b13 / b11 - b23 * b23 / b22;
    if lambda.is_nan() || lambda <= 0.0 {
        return Err(CalibError::IntrinsicsInit {
            reason: format!("scale λ = {lambda:e} is not positive"),
        });
    }
    Ok(CameraMatrix {
        fx: (lambda / b11).sqrt(),
        fy: (lambda / b22).sqrt(),
        cx,
        cy,
    })
}

/// Focal length(s) with the principal point fixed at the origin of the normalised image.
fn centred_normalised(hs: &[Matrix3<f64>], fix_aspect: bool) -> Result<CameraMatrix> {
    // With cx = cy = 0, B = diag(a, b, 1) with a = 1/fx², b = 1/fy²: each constraint row of
    // (b11, b22, b13, b23, b33) reduces to  r0·a + r1·b = −r4.
    let mut ata = nalgebra::Matrix2::<f64>::zeros();
    let mut atb = nalgebra::Vector2::<f64>::zeros();
    for h in hs {
        for r in constraint_rows(h) {
            let row = if fix_aspect {
                nalgebra::Vector2::new(r[0] + r[1], 0.0)
            } else {
                nalgebra::Vector2::new(r[0], r[1])
            };
            ata += row * row.transpose();
            atb += row * -r[4];
        }
    }
    let (a, b) = if fix_aspect {
        let a = atb.x / ata[(0, 0)];
        (a, a)
    } else {
        let sol =
            ata.try_inverse()
                .map(|inv| inv * atb)
                .ok_or_else(|| CalibError::IntrinsicsInit {
                    reason: "focal-length system is singular".into(),
                })?;
        (sol.x, sol.y)
    };
    if !(a > 0.0 && b > 0.0) {
        return Err(CalibError::IntrinsicsInit {
            reason: format!("1/fx² = {a:e}, 1/fy² = {b:e} are not both positive"),
        });
    }
    Ok(CameraMatrix {
        fx: 1.0 / a.sqrt(),
        fy: 1.0 / b.sqrt(),
        cx: 0.0,
        cy: 0.0,
    })
}

/// Starting intrinsics from board→image homographies.
///
/// Tries Zhang's closed form and accepts it when it is physical and puts the principal point
/// inside the image; otherwise falls back to a centred principal point.
pub fn initial_intrinsics(
    homographies: &[Homography],
    image_size: (usize, usize),
    fix_aspect_ratio: bool,
) -> Result<(CameraMatrix, InitMethod)> {
    if homographies.is_empty() {
        return Err(CalibError::TooFew {
            what: "calibration views",
            needed: 1,
            got: 0,
        });
    }
    let (w, h) = image_size;
    let t = image_normaliser(w, h);
    let t_inv = t.try_inverse().expect("similarity");
    let hs: Vec<Matrix3<f64>> = homographies.iter().map(|hm| t * hm.matrix()).collect();
    let to_pixels = |k: CameraMatrix| {
        let m = t_inv * k.matrix();
        CameraMatrix {
            fx: m[(0, 0)],
            fy: m[(1, 1)],
            cx: m[(0, 2)],
            cy: m[(1, 2)],
        }
    };
    if hs.len() >= 2 {
        if let Ok(k) = zhang_normalised(&hs, fix_aspect_ratio) {
            let k = to_pixels(k);
            let inside = k.cx > 0.0 && k.cx < w as f64 && k.cy > 0.0 && k.cy < h as f64;
            if inside && k.fx.is_finite() && k.fy.is_finite() {
                return Ok((k, InitMethod::Zhang));
            }
        }
    }
    let k = to_pixels(centred_normalised(&hs, fix_aspect_ratio)?);
    Ok((k, InitMethod::CentredPrincipalPoint))
}

/// Board pose from its homography and K: `[r1 r2 t] ∝ K⁻¹H`, made a proper rotation by SVD and
/// placed in front of the camera.
pub fn pose_from_homography(k: &CameraMatrix, h: &Homography) -> Result<Pose> {
    let a = k.inverse_matrix() * h.matrix();
    let a1: Vector3<f64> = a.column(0).into();
    let a2: Vector3<f64> = a.column(1).into();
    let a3: Vector3<f64> = a.column(2).into();
    let norm = 0.5 * (a1.norm() + a2.norm());
    if !(norm > 0.0 && norm.is_finite()) {
        return Err(CalibError::IntrinsicsInit {
            reason: format!("K⁻¹H has degenerate columns (mean norm {norm:e})"),
        });
    }
    let mut lambda = 1.0 / norm;
    if a3.z * lambda < 0.0 {
        lambda = -lambda;
    }
    let r1 = a1 * lambda;
    let r2 = a2 * lambda;
    let t = a3 * lambda;
    let r3 = r1.cross(&r2);
    let q = Matrix3::from_columns(&[r1, r2, r3]);
    let svd = q.svd(true, true);
    let (u, vt) = (svd.u.expect("u"), svd.v_t.expect("v_t"));
    let mut r = u * vt;
    if r.determinant() < 0.0 {
        let mut u2 = u;
        u2.column_mut(2).neg_mut();
        r = u2 * vt;
    }
    let rot = nalgebra::Rotation3::from_matrix_unchecked(r);
    Ok(Pose {
        rotation: rot.scaled_axis(),
        translation: t,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::Camera;
    use crate::distortion::Distortion;
    use crate::homography::fit_dlt;
    use nalgebra::{Point2, Point3};

    pub(crate) fn synthetic_views() -> (CameraMatrix, Vec<Pose>) {
        let k = CameraMatrix {
            fx: 540.0,
            fy: 540.0,
            cx: 330.0,
            cy: 245.0,
        };
        let poses = vec![
            Pose {
                rotation: Vector3::new(0.3, -0.2, 0.05),
                translation: Vector3::new(-0.1, -0.07, 0.5),
            },
            Pose {
                rotation: Vector3::new(-0.25, 0.35, 0.2),
                translation: Vector3::new(-0.08, -0.05, 0.45),
            },
            Pose {
                rotation: Vector3::new(0.1, 0.4, -0.3),
                translation: Vector3::new(-0.12, -0.06, 0.55),
            },
        ];
        (k, poses)
    }

    fn board() -> Vec<Point2<f64>> {
        let mut v = Vec::new();
        for r in 0..6 {
            for c in 0..9 {
                v.push(Point2::new(c as f64 * 0.025, r as f64 * 0.025));
            }
        }
        v
    }

    fn homographies(k: CameraMatrix, poses: &[Pose]) -> Vec<Homography> {
        let cam = Camera {
            matrix: k,
            distortion: Distortion::none(),
        };
        poses
            .iter()
            .map(|pose| {
                let img: Vec<_> = board()
                    .iter()
                    .map(|p| cam.project(pose, &Point3::new(p.x, p.y, 0.0)).unwrap())
                    .collect();
                fit_dlt(&board(), &img).unwrap()
            })
            .collect()
    }

    #[test]
    fn zhang_recovers_exact_intrinsics() {
        let (k, poses) = synthetic_views();
        let hs = homographies(k, &poses);
        for fix in [true, false] {
            let (got, method) = initial_intrinsics(&hs, (640, 480), fix).unwrap();
            assert_eq!(method, InitMethod::Zhang);
            assert!((got.fx - k.fx).abs() < 1e-6, "{got:?}");
            assert!((got.fy - k.fy).abs() < 1e-6, "{got:?}");
            assert!((got.cx - k.cx).abs() < 1e-6, "{got:?}");
            assert!((got.cy - k.cy).abs() < 1e-6, "{got:?}");
        }
    }

    #[test]
    fn single_view_falls_back_to_centred_principal_point() {
        let (k, poses) = synthetic_views();
        let hs = homographies(k, &poses[..1]);
        let (got, method) = initial_intrinsics(&hs, (640, 480), true).unwrap();
        assert_eq!(method, InitMethod::CentredPrincipalPoint);
        assert!((got.cx - 319.5).abs() < 1e-9);
        assert!((got.fx - k.fx).abs() / k.fx < 0.1, "{got:?}");
    }

    #[test]
    fn pose_is_recovered_from_homography() {
        let (k, poses) = synthetic_views();
        let hs = homographies(k, &poses);
        for (h, truth) in hs.iter().zip(&poses) {
            let pose = pose_from_homography(&k, h).unwrap();
            assert!((pose.rotation - truth.rotation).norm() < 1e-9);
            assert!((pose.translation - truth.translation).norm() < 1e-9);
        }
    }
}
