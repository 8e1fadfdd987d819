//! Checks that a board window is a real, consistent chessboard lattice.
//!
//! Three tests, from local to global: rows and columns step monotonically; every corner lies on
//! the lattice of its 3×3 neighbourhood (a leave-one-out homography — over so small a patch lens
//! distortion is nearly projective, so this holds to well under a pixel on a good board); and a
//! single RANSAC homography from the ideal board takes in every corner. The last cannot be held
//! to a pixel — a wide-angle lens bends a board by several pixels at its rim — so its threshold
//! is a fraction of the square size: it catches corners labelled a square off, not distortion.
//!
//! Under strong distortion (a wide-angle lens, k1 ≈ −0.4) even 3×3 squares at the rim bend by
//! more than a pixel, so the checks run on *straightened* corners ([`straighten`]): a one-
//! parameter division model about the image centre, its coefficient chosen so the board is
//! most nearly one homography. That removes the bulk of any radial distortion (the camera's
//! own model is fitted later, by the calibration), leaving the checks their one-pixel power to
//! find a corner detected off its junction.

use nalgebra::Point2;

use super::BoardSpec;
use crate::error::{CalibError, Result};
use crate::homography::fit_dlt;
use crate::homography_fit::{estimate_homography, HomographyOptions};
use crate::ransac::RansacOptions;
use crate::residual::ResidualReport;

/// Rows and columns must step the same way each time with lengths that change smoothly, and the
/// two directions must not be parallel.
/// Outcome of [`check_lattice`].
#[derive(Debug)]
pub(super) struct Lattice {
    /// Leave-one-out residuals after any reverts.
    pub local_fit: ResidualReport,
    /// Corners put back to their detected position.
    pub reverted: Vec<usize>,
}

/// Monotone rows and columns, and every corner on its neighbours' lattice.
///
/// Corners flagged in `revertible` that are off the lattice are first put back to `detected`
/// (their position before sub-pixel refinement); what is still off after that is an error.
pub(super) fn check_lattice(
    name: &str,
    corners: &mut [Point2<f64>],
    detected: &[Point2<f64>],
    revertible: &[bool],
    spec: &BoardSpec,
    max_residual_px: f64,
) -> Result<Lattice> {
    let (cols, rows) = (spec.cols, spec.rows);
    let limit = |i: usize| max_residual_px * corner_limit_factor(i, spec);
    check_topology(name, corners, cols, rows)?;
    let mut local_fit = local_residuals(name, corners, cols, rows)?;
    let reverted: Vec<usize> = (0..corners.len())
        .filter(|&i| revertible[i] && local_fit.per_point[i] > limit(i))
        .collect();
    if !reverted.is_empty() {
        for &i in &reverted {
            corners[i] = detected[i];
        }
        check_topology(name, corners, cols, rows)?;
        local_fit = local_residuals(name, corners, cols, rows)?;
    }
    let excess = |i: usize| local_fit.per_point[i] / limit(i);
    let worst = (0..corners.len())
        .max_by(|&a, &b| excess(a).total_cmp(&excess(b)))
        .expect("a board has at least four corners");
    if excess(worst) > 1.0 {
        return Err(CalibError::OffLattice {
            source_name: name.to_string(),
            corner: worst,
            residual_px: local_fit.per_point[worst],
            limit_px: limit(worst),
            rms_px: local_fit.rms,
        });
    }
    Ok(Lattice {
        local_fit,
        reverted,
    })
}

fn check_topology(name: &str, corners: &[Point2<f64>], cols: usize, rows: usize) -> Result<()> {
    let bad = |reason: String| CalibError::BadTopology {
        source_name: name.to_string(),
        reason,
    };
    let idx = |r: usize, c: usize| r * cols + c;
    let lines: Vec<(String, Vec<usize>)> = (0..rows)
        .map(|r| (format!("row {r}"), (0..cols).map(|c| idx(r, c)).collect()))
        .chain((0..cols).map(|c| {
            (
                format!("column {c}"),
                (0..rows).map(|r| idx(r, c)).collect(),
            )
        }))
        .collect();
    for (label, line) in &lines {
        for k in 0..line.len() - 1 {
            let step = corners[line[k + 1]] - corners[line[k]];
            if step.norm() < 1.0 {
                return Err(bad(format!(
                    "{label}: corners {} and {} coincide",
                    line[k],
                    line[k + 1]
                )));
            }
            if k + 2 < line.len() {
                let next = corners[line[k + 2]] - corners[line[k + 1]];
                let cos = step.dot(&next) / (step.norm() * next.norm());
                let ratio = next.norm() / step.norm();
                if cos < 0.5 || !(0.5..=2.0).contains(&ratio) {
                    return Err(bad(format!(
                        "{label} is not monotone at corner {} (turn cos {cos:.2}, step ratio \
                         {ratio:.2})",
                        line[k + 1]
                    )));
                }
            }
        }
    }
    for r in 0..rows - 1 {
        for c in 0..cols - 1 {
            let p = corners[idx(r, c)];
            let a = corners[idx(r, c + 1)] - p;
            let b = corners[idx(r + 1, c)] - p;
            let sin = (a.x * b.y - a.y * b.x) / (a.norm() * b.norm());
            if sin < 0.1 {
                return Err(bad(format!(
                    "cell at corner {} is folded or flat (sin {sin:.2})",
                    idx(r, c)
                )));
            }
        }
    }
    Ok(())
}

/// Leave-one-out residual of each corner against the homography fitted to its 3×3 neighbourhood
/// (shifted inward at the border). Over so small a patch lens distortion is nearly projective,
/// so a corner that is off here is off the lattice.
fn local_residuals(
    name: &str,
    corners: &[Point2<f64>],
    cols: usize,
    rows: usize,
) -> Result<ResidualReport> {
    let mut distances = Vec::with_capacity(corners.len());
    for r in 0..rows {
        for c in 0..cols {
            let (r_lo, r_hi) = window(r, rows, 1);
            let (c_lo, c_hi) = window(c, cols, 1);
            let mut src = Vec::new();
            let mut dst = Vec::new();
            for rr in r_lo..=r_hi {
                for cc in c_lo..=c_hi {
                    if (rr, cc) != (r, c) {
                        src.push(Point2::new(cc as f64, rr as f64));
                        dst.push(corners[rr * cols + cc]);
                    }
                }
            }
            let h = fit_dlt(&src, &dst).map_err(|e| CalibError::BadTopology {
                source_name: name.to_string(),
                reason: format!(
                    "neighbours of corner {} fit no homography: {e}",
                    r * cols + c
                ),
            })?;
            let predicted = h.map(Point2::new(c as f64, r as f64))?;
            distances.push((predicted - corners[r * cols + c]).norm());
        }
    }
    Ok(ResidualReport::from_distances(distances))
}

/// The corners with radial distortion removed, as far as a division model about `centre` can:
/// `u = centre + (d − centre) / (1 + λ·|d − centre|² / R²)` with `R` the half-diagonal
/// `radius`, λ in −0.8..=0.5 chosen to make the board most nearly one homography (its DLT
/// residual relative to the median square). Returns the corners and λ (0 for none).
pub(super) fn straighten(
    corners: &[Point2<f64>],
    spec: &BoardSpec,
    centre: Point2<f64>,
    radius: f64,
) -> (Vec<Point2<f64>>, f64) {
    let apply = |lambda: f64, p: &Point2<f64>| {
        let d = p - centre;
        centre + d / (1.0 + lambda * d.norm_squared() / (radius * radius))
    };
    let plane = spec.plane_points();
    let cost = |lambda: f64| -> f64 {
        let pts: Vec<Point2<f64>> = corners.iter().map(|p| apply(lambda, p)).collect();
        let Ok(h) = fit_dlt(&plane, &pts) else {
            return f64::INFINITY;
        };
        let mut sq = 0.0;
        for (s, p) in plane.iter().zip(&pts) {
            match h.map(*s) {
                Ok(q) => sq += (q - p).norm_squared(),
                Err(_) => return f64::INFINITY,
            }
        }
        let mut steps: Vec<f64> = pts.windows(2).map(|w| (w[1] - w[0]).norm()).collect();
        steps.sort_by(f64::total_cmp);
        (sq / pts.len() as f64).sqrt() / steps[steps.len() / 2].max(1e-9)
    };
    // Coarse grid, then golden-section search in the best cell.
    let (lo, hi) = (-0.8, 0.5);
    let n = 26;
    let grid: Vec<f64> = (0..=n)
        .map(|k| lo + (hi - lo) * k as f64 / n as f64)
        .collect();
    // Each cost is a homography fit: every point is evaluated once.
    let costs: Vec<f64> = grid.iter().map(|&l| cost(l)).collect();
    let best = (0..grid.len())
        .min_by(|&a, &b| costs[a].total_cmp(&costs[b]))
        .expect("a grid");
    let (mut a, mut b) = (
        grid[best.saturating_sub(1)],
        grid[(best + 1).min(grid.len() - 1)],
    );
    let g = (5f64.sqrt() - 1.0) / 2.0;
    let (mut c, mut d) = (b - g * (b - a), a + g * (b - a));
    let (mut fc, mut fd) = (cost(c), cost(d));
    for _ in 0..40 {
        if fc < fd {
            (b, d, fd) = (d, c, fc);
            c = b - g * (b - a);
            fc = cost(c);
        } else {
            (a, c, fc) = (c, d, fd);
            d = a + g * (b - a);
            fd = cost(d);
        }
    }
    let mut lambda = (a + b) / 2.0;
    // Keep the corners as they are when straightening gains nothing.
    if cost(lambda) >= cost(0.0) {
        lambda = 0.0;
    }
    (corners.iter().map(|p| apply(lambda, p)).collect(), lambda)
}

/// A window of up to `2·half + 1` indices around `i` in `0..n`, shifted inward at the borders.
pub(super) fn window(i: usize, n: usize, half: usize) -> (usize, usize) {
    let span = (2 * half).min(n - 1);
    let lo = i.saturating_sub(half).min(n - 1 - span);
    (lo, lo + span)
}

/// RANSAC + LM homography from the ideal board to the corners; every corner must be an inlier
/// at `threshold_spacing` × the median corner spacing (at least 2 px).
pub(super) fn global_fit(
    name: &str,
    corners: &[Point2<f64>],
    spec: &BoardSpec,
    threshold_spacing: f64,
) -> Result<ResidualReport> {
    let mut steps: Vec<f64> = (0..spec.rows)
        .flat_map(|r| (0..spec.cols - 1).map(move |c| r * spec.cols + c))
        .map(|i| (corners[i + 1] - corners[i]).norm())
        .collect();
    steps.sort_by(f64::total_cmp);
    let threshold_px = (threshold_spacing * steps[steps.len() / 2]).max(2.0);
    let opts = HomographyOptions {
        ransac: Some(RansacOptions {
            threshold_px,
            min_inliers: corners.len(),
            ..RansacOptions::default()
        }),
        ..HomographyOptions::default()
    };
    let est = estimate_homography(&spec.plane_points(), corners, &opts).map_err(|e| match e {
        CalibError::RansacFailed { .. } => CalibError::BadTopology {
            source_name: name.to_string(),
            reason: format!("corners do not all agree with one board homography: {e}"),
        },
        other => other,
    })?;
    let outliers = est.inliers.iter().filter(|&&k| !k).count();
    if outliers > 0 {
        let worst = est.all_residuals.worst;
        return Err(CalibError::BoardResidual {
            source_name: name.to_string(),
            rms_px: est.all_residuals.rms,
            max_px: est.all_residuals.max,
            worst_corner: worst,
            limit_px: threshold_px,
        });
    }
    Ok(est.all_residuals)
}

/// The four board corners are predicted by extrapolating in both directions, where lens
/// distortion's departure from a homography doubles; they get twice the residual allowance.
fn corner_limit_factor(i: usize, spec: &BoardSpec) -> f64 {
    let (r, c) = (i / spec.cols, i % spec.cols);
    let at_end = |k: usize, n: usize| k == 0 || k + 1 == n;
    if at_end(r, spec.rows) && at_end(c, spec.cols) {
        2.0
    } else {
        1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn window_stays_inside() {
        assert_eq!(window(0, 9, 2), (0, 4));
        assert_eq!(window(8, 9, 2), (4, 8));
        assert_eq!(window(4, 9, 2), (2, 6));
        assert_eq!(window(1, 3, 2), (0, 2));
        assert_eq!(window(0, 6, 1), (0, 2));
        assert_eq!(window(3, 6, 1), (2, 4));
    }

    #[test]
    fn only_the_four_board_corners_get_extra_allowance() {
        let spec = BoardSpec::new(9, 6, 1.0).unwrap();
        let doubled: Vec<usize> = (0..54)
            .filter(|&i| corner_limit_factor(i, &spec) > 1.0)
            .collect();
        assert_eq!(doubled, vec![0, 8, 45, 53]);
    }

    #[test]
    fn a_displaced_corner_is_off_the_lattice() {
        let spec = BoardSpec::new(5, 4, 1.0).unwrap();
        let mut corners: Vec<Point2<f64>> = (0..4)
            .flat_map(|r| (0..5).map(move |c| Point2::new(30.0 * c as f64, 30.0 * r as f64)))
            .collect();
        let detected = corners.clone();
        let lattice =
            check_lattice("grid", &mut corners, &detected, &[false; 20], &spec, 1.0).unwrap();
        assert!(lattice.local_fit.max < 1e-9);
        corners[7].x += 3.0;
        let err =
            check_lattice("grid", &mut corners, &detected, &[false; 20], &spec, 1.0).unwrap_err();
        assert!(
            matches!(err, CalibError::OffLattice { corner: 7, .. }),
            "{err}"
        );
        // A revertible corner falls back to its detected position instead.
        let lattice =
            check_lattice("grid", &mut corners, &detected, &[true; 20], &spec, 1.0).unwrap();
        assert_eq!(lattice.reverted, vec![7]);
    }
}
