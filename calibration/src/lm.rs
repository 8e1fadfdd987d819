//! A small dense Levenberg–Marquardt solver for nonlinear least squares.
//!
//! Homography refinement (8 parameters) and camera calibration (a few tens of parameters,
//! about a thousand residuals) are both small and dense, so the normal equations are formed and
//! solved by Cholesky directly. Owning the ~150 lines avoids tying the crate to a second nalgebra
//! version (the `levenberg-marquardt` crate is on nalgebra 0.34; this crate shares 0.35 with
//! `calib-targets`).
//!
//! Damping follows Marquardt: `(JᵀJ + λ·diag(JᵀJ)) δ = −Jᵀr`, which makes the step invariant to
//! the scale of each parameter (focal lengths in hundreds of pixels next to distortion
//! coefficients below one).

use nalgebra::{DMatrix, DVector};

use crate::error::{CalibError, Result};

/// A least-squares problem `min ½‖r(p)‖²`.
pub trait LeastSquaresProblem {
    /// Number of residuals `r(p)` has.
    fn num_residuals(&self) -> usize;

    /// Writes `r(p)` into `out` (length [`Self::num_residuals`]). Non-finite entries mark `p` as
    /// infeasible; the solver then rejects the step that led there.
    fn residuals(&self, params: &DVector<f64>, out: &mut DVector<f64>);

    /// Writes the Jacobian `∂r/∂p` into `out` (residuals × parameters).
    ///
    /// The default uses central differences with step `1e-6·max(|pⱼ|, 1)`; override it when an
    /// analytic Jacobian is cheap.
    fn jacobian(&self, params: &DVector<f64>, out: &mut DMatrix<f64>) {
        let m = self.num_residuals();
        let mut plus = DVector::zeros(m);
        let mut minus = DVector::zeros(m);
        let mut p = params.clone();
        for j in 0..params.len() {
            let h = 1e-6 * params[j].abs().max(1.0);
            p[j] = params[j] + h;
            self.residuals(&p, &mut plus);
            p[j] = params[j] - h;
            self.residuals(&p, &mut minus);
            p[j] = params[j];
            let mut col = out.column_mut(j);
            for i in 0..m {
                col[i] = (plus[i] - minus[i]) / (2.0 * h);
            }
        }
    }
}

/// Stopping rules and damping start.
#[derive(Clone, Debug)]
pub struct LmOptions {
    /// Most accepted-or-rejected iterations.
    pub max_iterations: usize,
    /// Initial λ.
    pub initial_damping: f64,
    /// Stop when the largest gradient entry `|Jᵀr|` falls below this.
    pub gradient_tolerance: f64,
    /// Stop when `‖δ‖ < step_tolerance·(‖p‖ + step_tolerance)`.
    pub step_tolerance: f64,
    /// Stop when an accepted step lowers the cost by less than this fraction.
    pub cost_tolerance: f64,
}

impl Default for LmOptions {
    fn default() -> Self {
        Self {
            max_iterations: 200,
            initial_damping: 1e-3,
            gradient_tolerance: 1e-12,
            step_tolerance: 1e-12,
            cost_tolerance: 1e-14,
        }
    }
}

/// Why the solver stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Termination {
    /// The gradient vanished.
    Gradient,
    /// Steps became negligible.
    Step,
    /// The cost stopped decreasing.
    Cost,
    /// No step could lower the cost even with very strong damping.
    DampingLimit,
    /// The iteration budget ran out.
    MaxIterations,
}

/// The solver's result.
#[derive(Clone, Debug)]
pub struct LmReport {
    /// The final parameters.
    pub params: DVector<f64>,
    /// `½‖r‖²` at the start.
    pub initial_cost: f64,
    /// `½‖r‖²` at the end.
    pub cost: f64,
    /// Iterations run.
    pub iterations: usize,
    /// Residual evaluations (excluding those inside numeric Jacobians).
    pub evaluations: usize,
    /// Why it stopped.
    pub termination: Termination,
}

fn half_sq_norm(r: &DVector<f64>) -> f64 {
    0.5 * r.norm_squared()
}

/// Minimises `½‖r(p)‖²` from `initial`.
///
/// Fails only when the starting point itself is infeasible (non-finite parameters or residuals);
/// otherwise it returns the best point reached, which never has a larger cost than the start.
pub fn minimize<P: LeastSquaresProblem>(
    problem: &P,
    initial: DVector<f64>,
    options: &LmOptions,
) -> Result<LmReport> {
    if let Some((index, &value)) = initial.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(CalibError::NonFinite {
            what: "Levenberg–Marquardt initial parameters",
            index,
            value,
        });
    }
    let m = problem.num_residuals();
    let n = initial.len();
    let mut params = initial;
    let mut r = DVector::zeros(m);
    problem.residuals(&params, &mut r);
    let mut evaluations = 1;
    if let Some((index, value)) = r.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(CalibError::Optimisation {
            reason: format!("residual {index} is not finite ({value}) at the starting point"),
        });
    }
    let initial_cost = half_sq_norm(&r);
    let mut cost = initial_cost;
    let mut jac = DMatrix::zeros(m, n);
    let mut candidate = DVector::zeros(m);
    let mut lambda = options.initial_damping;
    let mut termination = Termination::MaxIterations;
    let mut iterations = 0;
    let mut need_jacobian = true;
    let mut jtj = DMatrix::zeros(n, n);
    let mut gradient = DVector::zeros(n);

    while iterations < options.max_iterations {
        iterations += 1;
        if need_jacobian {
            problem.jacobian(&params, &mut jac);
            jtj = jac.tr_mul(&jac);
            gradient = jac.tr_mul(&r);
            need_jacobian = false;
            if gradient.amax() < options.gradient_tolerance || cost == 0.0 {
                termination = Termination::Gradient;
                break;
            }
        }
        let diag_floor = 1e-12 * jtj.diagonal().amax().max(f64::MIN_POSITIVE);
        let mut damped = jtj.clone();
        for i in 0..n {
            damped[(i, i)] += lambda * jtj[(i, i)].max(diag_floor);
        }
        let step = match damped.cholesky() {
            Some(chol) => -chol.solve(&gradient),
            None => {
                lambda *= 10.0;
                if lambda > 1e16 {
                    termination = Termination::DampingLimit;
                    break;
                }
                continue;
            }
        };
        if step.norm() < options.step_tolerance * (params.norm() + options.step_tolerance) {
            termination = Termination::Step;
            break;
        }
        let trial = &params + &step;
        problem.residuals(&trial, &mut candidate);
        evaluations += 1;
        let trial_cost = half_sq_norm(&candidate);
        if trial_cost.is_finite() && trial_cost < cost {
            let reduction = (cost - trial_cost) / cost;
            params = trial;
            std::mem::swap(&mut r, &mut candidate);
            cost = trial_cost;
            lambda = (lambda / 10.0).max(1e-15);
            need_jacobian = true;
            if reduction < options.cost_tolerance {
                termination = Termination::Cost;
                break;
            }
        } else {
            lambda *= 10.0;
            if lambda > 1e16 {
                termination = Termination::DampingLimit;
                break;
            }
        }
    }
    Ok(LmReport {
        params,
        initial_cost,
        cost,
        iterations,
        evaluations,
        termination,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rosenbrock as least squares: r = (10(y − x²), 1 − x).
    struct Rosenbrock;

    impl LeastSquaresProblem for Rosenbrock {
        fn num_residuals(&self) -> usize {
            2
        }
        fn residuals(&self, p: &DVector<f64>, out: &mut DVector<f64>) {
            out[0] = 10.0 * (p[1] - p[0] * p[0]);
            out[1] = 1.0 - p[0];
        }
    }

    /// Exponential fit y = a·exp(b·t) with an analytic Jacobian.
    struct ExpFit {
        t: Vec<f64>,
        y: Vec<f64>,
    }

    impl LeastSquaresProblem for ExpFit {
        fn num_residuals(&self) -> usize {
            self.t.len()
        }
        fn residuals(&self, p: &DVector<f64>, out: &mut DVector<f64>) {
            for (i, (&t, &y)) in self.t.iter().zip(&self.y).enumerate() {
                out[i] = p[0] * (p[1] * t).exp() - y;
            }
        }
        fn jacobian(&self, p: &DVector<f64>, out: &mut DMatrix<f64>) {
            for (i, &t) in self.t.iter().enumerate() {
                out[(i, 0)] = (p[1] * t).exp();
                out[(i, 1)] = p[0] * t * (p[1] * t).exp();
            }
        }
    }

    #[test]
    fn solves_rosenbrock_with_numeric_jacobian() {
        let rep = minimize(
            &Rosenbrock,
            DVector::from_vec(vec![-1.2, 1.0]),
            &LmOptions::default(),
        )
        .unwrap();
        assert!((rep.params[0] - 1.0).abs() < 1e-8, "{rep:?}");
        assert!((rep.params[1] - 1.0).abs() < 1e-8, "{rep:?}");
        assert!(rep.cost < 1e-20);
    }

    #[test]
    fn fits_exponential_with_analytic_jacobian() {
        let t: Vec<f64> = (0..20).map(|i| i as f64 * 0.1).collect();
        let y = t.iter().map(|&t| 2.5 * (-1.3 * t).exp()).collect();
        let rep = minimize(
            &ExpFit { t, y },
            DVector::from_vec(vec![1.0, 0.0]),
            &LmOptions::default(),
        )
        .unwrap();
        assert!((rep.params[0] - 2.5).abs() < 1e-9);
        assert!((rep.params[1] + 1.3).abs() < 1e-9);
    }

    #[test]
    fn non_finite_start_is_an_error() {
        let err = minimize(
            &Rosenbrock,
            DVector::from_vec(vec![f64::NAN, 1.0]),
            &LmOptions::default(),
        )
        .unwrap_err();
        assert!(matches!(err, CalibError::NonFinite { index: 0, .. }));
    }
}
