//! Camera calibration from views of a planar board: Zhang initialisation, then
//! Levenberg–Marquardt on the reprojection error over intrinsics, distortion and every view's
//! pose (what OpenCV's `calibrateCamera` does).
//!
//! The reported error is `rms_px = sqrt(Σᵢ |projᵢ − measᵢ|² / N)` over all N corners of all
//! views, the Euclidean reprojection distance: the number `calibrateCamera` returns and that
//! OpenCV's calibration sample writes as `avg_reprojection_error`. Per-view errors use the same
//! formula over one view's corners.

use nalgebra::{DMatrix, DVector, Point2, Point3, Vector3};

use crate::camera::{project_camera_point, Camera, CameraMatrix, Pose};
use crate::distortion::Distortion;
use crate::error::{CalibError, Result};
use crate::homography_fit::{estimate_homography, HomographyOptions};
use crate::lm::{minimize, LeastSquaresProblem, LmOptions, Termination};
use crate::residual::ResidualReport;
use crate::zhang::{initial_intrinsics, pose_from_homography, InitMethod};

/// One view of a planar board: board-plane points (Z = 0, in the board's length unit) and the
/// pixels where they were detected, in the same order.
#[derive(Clone, Debug)]
pub struct PlanarView {
    /// Board-plane coordinates.
    pub object: Vec<Point2<f64>>,
    /// Measured image coordinates, pixels.
    pub image: Vec<Point2<f64>>,
}

/// What to estimate.
#[derive(Clone, Debug)]
pub struct CalibrationOptions {
    /// Hold `fx = fy` (OpenCV's `CALIB_FIX_ASPECT_RATIO` with ratio 1).
    pub fix_aspect_ratio: bool,
    /// Estimate p1, p2 (otherwise held at zero, `CALIB_ZERO_TANGENT_DIST`).
    pub estimate_tangential: bool,
    /// Estimate k3 (otherwise held at zero, `CALIB_FIX_K3`).
    pub estimate_k3: bool,
    /// Optimiser settings.
    pub lm: LmOptions,
}

impl Default for CalibrationOptions {
    fn default() -> Self {
        Self {
            fix_aspect_ratio: false,
            estimate_tangential: true,
            estimate_k3: true,
            lm: LmOptions {
                max_iterations: 100,
                gradient_tolerance: 1e-10,
                step_tolerance: 1e-10,
                cost_tolerance: 1e-12,
                ..LmOptions::default()
            },
        }
    }
}

/// A calibration result.
#[derive(Clone, Debug)]
pub struct CameraCalibration {
    /// Intrinsics and distortion.
    pub camera: Camera,
    /// Board pose of each view, in input order.
    pub poses: Vec<Pose>,
    /// RMS reprojection error over all points, pixels (OpenCV's `calibrateCamera` value).
    pub rms_px: f64,
    /// RMS reprojection error of each view, pixels.
    pub per_view_rms_px: Vec<f64>,
    /// Per-point reprojection distances over all views (views concatenated in order).
    pub residuals: ResidualReport,
    /// Intrinsics before the nonlinear refinement.
    pub initial: CameraMatrix,
    /// How `initial` was obtained.
    pub init_method: InitMethod,
    /// LM iterations.
    pub iterations: usize,
    /// Why LM stopped.
    pub termination: Termination,
    /// One standard deviation of each intrinsic parameter (held parameters: 0), from the
    /// Jacobian at the solution: `σ² (JᵀJ)⁻¹` with `σ² = Σr² / (residuals − parameters)`, as
    /// OpenCV's `calibrateCameraExtended` reports `stdDeviationsIntrinsics`. Two calibrations
    /// of the same photos whose focal lengths differ by less than about this much are
    /// statistically the same (the corner refiner alone moves fx by that order).
    pub std_dev: Option<Camera>,
}

/// Where each unknown lives in the parameter vector.
#[derive(Clone, Copy, Debug)]
struct Layout {
    fix_aspect: bool,
    tangential: bool,
    k3: bool,
}

impl Layout {
    fn focal_len(&self) -> usize {
        if self.fix_aspect {
            1
        } else {
            2
        }
    }

    /// Number of intrinsic parameters (focal, principal point, distortion).
    fn intrinsic_len(&self) -> usize {
        self.focal_len() + 2 + 2 + 2 * usize::from(self.tangential) + usize::from(self.k3)
    }

    fn pack(&self, k: &CameraMatrix, d: &Distortion, poses: &[Pose]) -> DVector<f64> {
        let mut p = vec![k.fx];
        if !self.fix_aspect {
            p.push(k.fy);
        }
        p.extend([k.cx, k.cy, d.k1, d.k2]);
        if self.tangential {
            p.extend([d.p1, d.p2]);
        }
        if self.k3 {
            p.push(d.k3);
        }
        for pose in poses {
            p.extend(pose.rotation.iter());
            p.extend(pose.translation.iter());
        }
        DVector::from_vec(p)
    }

    fn camera(&self, p: &DVector<f64>) -> (CameraMatrix, Distortion) {
        let fx = p[0];
        let mut i = 1;
        let fy = if self.fix_aspect {
            fx
        } else {
            i += 1;
            p[1]
        };
        let k = CameraMatrix {
            fx,
            fy,
            cx: p[i],
            cy: p[i + 1],
        };
        i += 2;
        let mut d = Distortion {
            k1: p[i],
            k2: p[i + 1],
            ..Distortion::none()
        };
        i += 2;
        if self.tangential {
            d.p1 = p[i];
            d.p2 = p[i + 1];
            i += 2;
        }
        if self.k3 {
            d.k3 = p[i];
        }
        (k, d)
    }

    fn pose(&self, p: &DVector<f64>, view: usize) -> Pose {
        let o = self.intrinsic_len() + 6 * view;
        Pose {
            rotation: Vector3::new(p[o], p[o + 1], p[o + 2]),
            translation: Vector3::new(p[o + 3], p[o + 4], p[o + 5]),
        }
    }
}

struct ReprojectionProblem<'a> {
    views: &'a [PlanarView],
    /// First residual row of each view.
    offsets: Vec<usize>,
    total_points: usize,
    layout: Layout,
}

impl ReprojectionProblem<'_> {
    fn view_residuals(
        &self,
        k: &CameraMatrix,
        d: &Distortion,
        pose: &Pose,
        view: usize,
        out: &mut [f64],
    ) {
        let r = pose.rotation_matrix();
        let v = &self.views[view];
        for (i, (o, m)) in v.object.iter().zip(&v.image).enumerate() {
            let c = r * Point3::new(o.x, o.y, 0.0) + pose.translation;
            match project_camera_point(k, d, &c) {
                Some(p) => {
                    out[2 * i] = p.x - m.x;
                    out[2 * i + 1] = p.y - m.y;
                }
                None => {
                    out[2 * i] = f64::NAN;
                    out[2 * i + 1] = f64::NAN;
                }
            }
        }
    }
}

impl LeastSquaresProblem for ReprojectionProblem<'_> {
    fn num_residuals(&self) -> usize {
        2 * self.total_points
    }

    fn residuals(&self, p: &DVector<f64>, out: &mut DVector<f64>) {
        let (k, d) = self.layout.camera(p);
        let out = out.as_mut_slice();
        for view in 0..self.views.len() {
            let pose = self.layout.pose(p, view);
            let start = self.offsets[view];
            let len = 2 * self.views[view].object.len();
            self.view_residuals(&k, &d, &pose, view, &mut out[start..start + len]);
        }
    }

    /// Central differences, exploiting that a view's pose only moves that view's residuals.
    fn jacobian(&self, p: &DVector<f64>, out: &mut DMatrix<f64>) {
        out.fill(0.0);
        let m = self.num_residuals();
        let ni = self.layout.intrinsic_len();
        let mut q = p.clone();
        let mut plus = DVector::zeros(m);
        let mut minus = DVector::zeros(m);
        for j in 0..ni {
            let h = 1e-6 * p[j].abs().max(1.0);
            q[j] = p[j] + h;
            self.residuals(&q, &mut plus);
            q[j] = p[j] - h;
            self.residuals(&q, &mut minus);
            q[j] = p[j];
            for i in 0..m {
                out[(i, j)] = (plus[i] - minus[i]) / (2.0 * h);
            }
        }
        let (k, d) = self.layout.camera(p);
        let mut block_plus = Vec::new();
        let mut block_minus = Vec::new();
        for view in 0..self.views.len() {
            let start = self.offsets[view];
            let len = 2 * self.views[view].object.len();
            block_plus.resize(len, 0.0);
            block_minus.resize(len, 0.0);
            for local in 0..6 {
                let j = ni + 6 * view + local;
                let h = 1e-6 * p[j].abs().max(1.0);
                q[j] = p[j] + h;
                let pose = self.layout.pose(&q, view);
                self.view_residuals(&k, &d, &pose, view, &mut block_plus);
                q[j] = p[j] - h;
                let pose = self.layout.pose(&q, view);
                self.view_residuals(&k, &d, &pose, view, &mut block_minus);
                q[j] = p[j];
                for i in 0..len {
                    out[(start + i, j)] = (block_plus[i] - block_minus[i]) / (2.0 * h);
                }
            }
        }
    }
}

fn validate_views(views: &[PlanarView]) -> Result<()> {
    if views.is_empty() {
        return Err(CalibError::TooFew {
            what: "calibration views",
            needed: 1,
            got: 0,
        });
    }
    for (i, v) in views.iter().enumerate() {
        if v.object.len() != v.image.len() {
            return Err(CalibError::LengthMismatch {
                what: "calibration view (object vs image points)",
                left: v.object.len(),
                right: v.image.len(),
            }
            .in_view(i));
        }
        if v.object.len() < 4 {
            return Err(CalibError::TooFew {
                what: "points in a calibration view",
                needed: 4,
                got: v.object.len(),
            }
            .in_view(i));
        }
    }
    Ok(())
}

/// Calibrates one camera from views of a planar board.
///
/// `image_size` is `(width, height)` in pixels; it bounds the closed-form principal point.
/// Errors name the view at fault ([`CalibError::InView`]).
pub fn calibrate_camera(
    views: &[PlanarView],
    image_size: (usize, usize),
    options: &CalibrationOptions,
) -> Result<CameraCalibration> {
    validate_views(views)?;
    // Board→image homographies for the closed form. All corners have passed detection checks,
    // so no RANSAC: the lens distortion would make a tight threshold drop the board's rim.
    let hom_opts = HomographyOptions {
        ransac: None,
        ..HomographyOptions::default()
    };
    let homographies = views
        .iter()
        .enumerate()
        .map(|(i, v)| {
            estimate_homography(&v.object, &v.image, &hom_opts)
                .map(|e| e.homography)
                .map_err(|e| e.in_view(i))
        })
        .collect::<Result<Vec<_>>>()?;
    let (initial, init_method) =
        initial_intrinsics(&homographies, image_size, options.fix_aspect_ratio)?;
    let mut initial_k = initial;
    if options.fix_aspect_ratio {
        let f = 0.5 * (initial.fx + initial.fy);
        initial_k.fx = f;
        initial_k.fy = f;
    }
    let poses = homographies
        .iter()
        .enumerate()
        .map(|(i, h)| pose_from_homography(&initial_k, h).map_err(|e| e.in_view(i)))
        .collect::<Result<Vec<_>>>()?;

    let layout = Layout {
        fix_aspect: options.fix_aspect_ratio,
        tangential: options.estimate_tangential,
        k3: options.estimate_k3,
    };
    let mut offsets = Vec::with_capacity(views.len());
    let mut total_points = 0;
    for v in views {
        offsets.push(2 * total_points);
        total_points += v.object.len();
    }
    let problem = ReprojectionProblem {
        views,
        offsets,
        total_points,
        layout,
    };
    let start = layout.pack(&initial_k, &Distortion::none(), &poses);
    let report = minimize(&problem, start, &options.lm)?;
    if let Some((index, &value)) = report
        .params
        .iter()
        .enumerate()
        .find(|(_, v)| !v.is_finite())
    {
        return Err(CalibError::NonFinite {
            what: "calibration parameters",
            index,
            value,
        });
    }
    let (k, d) = layout.camera(&report.params);
    if !(k.fx > 0.0 && k.fy > 0.0) {
        return Err(CalibError::Optimisation {
            reason: format!(
                "focal length became non-positive (fx {}, fy {})",
                k.fx, k.fy
            ),
        });
    }
    let camera = Camera {
        matrix: k,
        distortion: d,
    };
    let poses: Vec<Pose> = (0..views.len())
        .map(|i| layout.pose(&report.params, i))
        .collect();
    let mut distances = Vec::with_capacity(total_points);
    let mut per_view_rms_px = Vec::with_capacity(views.len());
    for (i, (v, pose)) in views.iter().zip(&poses).enumerate() {
        let projected = v
            .object
            .iter()
            .map(|o| camera.project(pose, &Point3::new(o.x, o.y, 0.0)))
            .collect::<Result<Vec<Point2<f64>>>>()
            .map_err(|e| e.in_view(i))?;
        let rep = ResidualReport::between(&projected, &v.image);
        per_view_rms_px.push(rep.rms);
        distances.extend(rep.per_point);
    }
    let residuals = ResidualReport::from_distances(distances);
    let std_dev = parameter_std_dev(&problem, &report.params).map(|sd| {
        let (matrix, distortion) = layout.camera(&sd);
        Camera { matrix, distortion }
    });
    Ok(CameraCalibration {
        camera,
        poses,
        rms_px: residuals.rms,
        per_view_rms_px,
        residuals,
        initial: initial_k,
        init_method,
        iterations: report.iterations,
        termination: report.termination,
        std_dev,
    })
}

/// Standard deviations of all parameters at the least-squares solution `params` (`None`
/// where the normal matrix is singular or there are no spare residuals).
fn parameter_std_dev(
    problem: &ReprojectionProblem<'_>,
    params: &DVector<f64>,
) -> Option<DVector<f64>> {
    let m = problem.num_residuals();
    let n = params.len();
    if m <= n {
        return None;
    }
    let mut r = DVector::zeros(m);
    problem.residuals(params, &mut r);
    let mut jac = DMatrix::zeros(m, n);
    problem.jacobian(params, &mut jac);
    let sigma2 = r.norm_squared() / (m - n) as f64;
    let normal = jac.transpose() * &jac;
    let inverse = normal.cholesky()?.inverse();
    let sd = DVector::from_iterator(
        n,
        (0..n).map(|i| (sigma2 * inverse[(i, i)]).max(0.0).sqrt()),
    );
    sd.iter().all(|v| v.is_finite()).then_some(sd)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    fn board() -> Vec<Point2<f64>> {
        let mut v = Vec::new();
        for r in 0..6 {
            for c in 0..9 {
                v.push(Point2::new(c as f64 * 0.025, r as f64 * 0.025));
            }
        }
        v
    }

    fn truth() -> Camera {
        Camera {
            matrix: CameraMatrix {
                fx: 536.0,
                fy: 536.0,
                cx: 342.0,
                cy: 235.5,
            },
            distortion: Distortion::from_array([-0.27, -0.04, 0.0018, -0.0003, 0.24]),
        }
    }

    fn synthetic_views(noise_px: f64) -> Vec<PlanarView> {
        let cam = truth();
        let mut rng = SplitMix64::new(11);
        let rotations = [
            [0.17, 0.28, 0.01],
            [0.41, 0.65, -1.34],
            [-0.28, 0.19, 0.35],
            [-0.11, 0.24, -0.002],
            [-0.29, 0.43, 1.31],
            [0.41, 0.30, 1.65],
            [0.18, 0.35, 1.87],
            [0.20, -0.42, 0.13],
        ];
        let translations = [
            [-0.075, -0.109, 0.40],
            [-0.059, 0.083, 0.354],
            [-0.040, -0.100, 0.3185],
            [-0.098, -0.067, 0.331],
            [0.058, -0.115, 0.317],
            [0.167, -0.066, 0.336],
            [0.020, -0.072, 0.389],
            [-0.066, -0.081, 0.278],
        ];
        rotations
            .iter()
            .zip(&translations)
            .map(|(r, t)| {
                let pose = Pose {
                    rotation: Vector3::from(*r),
                    translation: Vector3::from(*t),
                };
                let object = board();
                let image = object
                    .iter()
                    .map(|o| {
                        let p = cam.project(&pose, &Point3::new(o.x, o.y, 0.0)).unwrap();
                        let nx = (rng.next_f64() - 0.5) * 2.0 * noise_px;
                        let ny = (rng.next_f64() - 0.5) * 2.0 * noise_px;
                        Point2::new(p.x + nx, p.y + ny)
                    })
                    .collect();
                PlanarView { object, image }
            })
            .collect()
    }

    #[test]
    fn recovers_synthetic_camera_exactly_without_noise() {
        let views = synthetic_views(0.0);
        let opts = CalibrationOptions {
            fix_aspect_ratio: true,
            ..CalibrationOptions::default()
        };
        let cal = calibrate_camera(&views, (640, 480), &opts).unwrap();
        let t = truth();
        assert!(cal.rms_px < 1e-6, "rms {}", cal.rms_px);
        assert!((cal.camera.matrix.fx - t.matrix.fx).abs() < 1e-4, "{cal:?}");
        assert!((cal.camera.matrix.cx - t.matrix.cx).abs() < 1e-4);
        assert!((cal.camera.distortion.k1 - t.distortion.k1).abs() < 1e-6);
        assert_eq!(cal.per_view_rms_px.len(), views.len());
    }

    #[test]
    fn noisy_views_give_noise_level_error() {
        // Uniform noise in ±0.3 px has a 2-D rms of 0.3·sqrt(2/3) ≈ 0.245 px.
        let views = synthetic_views(0.3);
        let cal = calibrate_camera(&views, (640, 480), &CalibrationOptions::default()).unwrap();
        assert!(cal.rms_px < 0.26 && cal.rms_px > 0.15, "rms {}", cal.rms_px);
        assert!((cal.camera.matrix.fx - 536.0).abs() / 536.0 < 0.01);
    }

    #[test]
    fn errors_name_the_view() {
        let mut views = synthetic_views(0.0);
        views[2].image.pop();
        let err = calibrate_camera(&views, (640, 480), &CalibrationOptions::default()).unwrap_err();
        assert!(matches!(err, CalibError::InView { view: 2, .. }), "{err}");
        let err = calibrate_camera(&[], (640, 480), &CalibrationOptions::default()).unwrap_err();
        assert!(matches!(err, CalibError::TooFew { .. }));
        // A view whose corners all lie on one line fixes no homography.
        let mut views = synthetic_views(0.0);
        for (k, p) in views[4].image.iter_mut().enumerate() {
            *p = Point2::new(10.0 + k as f64, 20.0 + 2.0 * k as f64);
        }
        let err = calibrate_camera(&views, (640, 480), &CalibrationOptions::default()).unwrap_err();
        assert!(matches!(err, CalibError::InView { view: 4, .. }), "{err}");
        assert!(err.to_string().contains("collinear"), "{err}");
    }
}
