//! From `calib-targets`' labelled corner cloud to the board window in board order.
//!
//! The labeller's `(u, v)` labels follow the image axes and may include stray corners outside
//! the board or miss a few inside it. Here the `cols × rows` window is cut out, up to a few
//! missing corners are predicted and checked, and the window is reordered so that its order
//! belongs to the physical board: columns along the `cols` axis, clockwise on screen, and —
//! where the colouring tells the ends apart — the dark square at corner 0.

use std::collections::HashMap;

use calib_targets::chessboard::{
    default_chess_config, detect_corners, ChessboardDetector, ChessboardParams, GrayImageView,
};
use nalgebra::Point2;

use super::validate::window;
use super::{BoardSpec, OrderSource};
use crate::error::{CalibError, Result};
use crate::gray::GrayImage;
use crate::homography::fit_dlt;

/// Grid label → sub-pixel position, from `calib-targets`.
type LabelMap = HashMap<(i32, i32), Point2<f64>>;

/// Runs ChESS + grid labelling; tries the default corner-strength floor first, then none
/// (weak corners on a defocused or low-contrast board), keeping the larger grid.
pub(super) fn labelled_grid(img: &GrayImage) -> Result<(LabelMap, usize)> {
    let view = GrayImageView {
        width: img.width(),
        height: img.height(),
        data: img.data(),
    };
    let cloud = detect_corners(&view, &default_chess_config());
    let mut best: Option<LabelMap> = None;
    for strength in [None, Some(0.0f32)] {
        let mut params = ChessboardParams::default();
        if let Some(s) = strength {
            params.min_corner_strength = s;
        }
        let detector = match ChessboardDetector::new(params) {
            Ok(d) => d,
            Err(e) => {
                return Err(CalibError::BadTopology {
                    source_name: img.source_name().to_string(),
                    reason: format!("grid detector refused its parameters: {e}"),
                })
            }
        };
        if let Some(det) = detector.detect(&cloud) {
            let map: LabelMap = det
                .corners
                .iter()
                .map(|c| {
                    (
                        (c.grid.u, c.grid.v),
                        Point2::new(f64::from(c.position.x), f64::from(c.position.y)),
                    )
                })
                .collect();
            if best.as_ref().is_none_or(|b| map.len() > b.len()) {
                best = Some(map);
            }
        }
    }
    let map = best.unwrap_or_default();
    let n = map.len();
    Ok((map, n))
}

/// The board window in board order: positions, and which of them were inferred (not labelled).
pub(super) struct OrderedWindow {
    pub corners: Vec<Point2<f64>>,
    pub filled: Vec<bool>,
    pub order: OrderSource,
}

/// Cuts the `cols × rows` window out of the labelled grid, fills up to `max_missing` corners
/// the labeller missed, and orders the window in board order.
pub(super) fn order_window(
    img: &GrayImage,
    labels: &LabelMap,
    labelled: usize,
    spec: &BoardSpec,
    max_missing: usize,
    min_contrast: u8,
) -> Result<OrderedWindow> {
    let name = img.source_name();
    let (cols, rows) = (spec.cols, spec.rows);
    let extent = |f: fn(&(i32, i32)) -> i32| {
        let lo = labels.keys().map(f).min().unwrap_or(0);
        let hi = labels.keys().map(f).max().unwrap_or(-1);
        (lo, hi)
    };
    let (u_lo, u_hi) = extent(|k| k.0);
    let (v_lo, v_hi) = extent(|k| k.1);
    let not_found = || CalibError::BoardNotFound {
        source_name: name.to_string(),
        cols,
        rows,
        found: labelled,
        grid_cols: (u_hi - u_lo + 1).max(0) as usize,
        grid_rows: (v_hi - v_lo + 1).max(0) as usize,
    };
    if labelled + max_missing < cols * rows {
        return Err(not_found());
    }
    // Windows (u0, v0, transposed) with the number of corners they lack. Not transposed: u
    // runs along the board's columns. Windows may stick out of the labelled extent by as many
    // rows or columns as corners may be missing.
    let slack = max_missing as i32;
    let mut windows = Vec::new();
    let orientations: &[bool] = if cols == rows {
        &[false]
    } else {
        &[false, true]
    };
    for &transposed in orientations {
        let (wu, wv) = if transposed {
            (rows, cols)
        } else {
            (cols, rows)
        };
        for u0 in (u_lo - slack)..=(u_hi - wu as i32 + 1 + slack) {
            for v0 in (v_lo - slack)..=(v_hi - wv as i32 + 1 + slack) {
                let missing = (0..wu as i32)
                    .flat_map(|du| (0..wv as i32).map(move |dv| (u0 + du, v0 + dv)))
                    .filter(|k| !labels.contains_key(k))
                    .count();
                if missing <= max_missing {
                    windows.push((missing, u0, v0, transposed));
                }
            }
        }
    }
    let fewest = windows.iter().map(|w| w.0).min().ok_or_else(not_found)?;
    let best: Vec<_> = windows.iter().filter(|w| w.0 == fewest).collect();
    if best.len() > 1 {
        return Err(CalibError::BadTopology {
            source_name: name.to_string(),
            reason: format!(
                "the labelled grid ({labelled} corners over {}×{}) holds {} equally complete \
                 {cols}×{rows} windows; the board in the image is larger than the one specified",
                u_hi - u_lo + 1,
                v_hi - v_lo + 1,
                best.len()
            ),
        });
    }
    let &(_, u0, v0, transposed) = best[0];
    let mut grid = Vec::with_capacity(cols * rows);
    for r in 0..rows as i32 {
        for c in 0..cols as i32 {
            let key = if transposed {
                (u0 + r, v0 + c)
            } else {
                (u0 + c, v0 + r)
            };
            grid.push(labels.get(&key).copied());
        }
    }
    let filled: Vec<bool> = grid.iter().map(Option::is_none).collect();
    let mut corners = fill_missing(img, &grid, cols, rows, f64::from(min_contrast))?;
    let mut filled = filled;
    // Handedness: columns then rows must turn clockwise in image coordinates (y down).
    if grid_handedness(&corners, cols, rows) < 0.0 {
        for r in 0..rows {
            corners[r * cols..(r + 1) * cols].reverse();
            filled[r * cols..(r + 1) * cols].reverse();
        }
    }
    let (reverse, order) = half_turn(img, &corners, spec);
    if reverse {
        corners.reverse();
        filled.reverse();
    }
    Ok(OrderedWindow {
        corners,
        filled,
        order,
    })
}

/// Predicts each missing corner from a homography of the labelled corners around it and checks
/// that the image shows an X-junction there (diagonal squares alike, neighbours opposite).
fn fill_missing(
    img: &GrayImage,
    grid: &[Option<Point2<f64>>],
    cols: usize,
    rows: usize,
    min_contrast: f64,
) -> Result<Vec<Point2<f64>>> {
    let name = img.source_name();
    let mut out = Vec::with_capacity(grid.len());
    for (i, p) in grid.iter().enumerate() {
        if let Some(p) = p {
            out.push(*p);
            continue;
        }
        let (r, c) = (i / cols, i % cols);
        let (r_lo, r_hi) = window(r, rows, 2);
        let (c_lo, c_hi) = window(c, cols, 2);
        let mut src = Vec::new();
        let mut dst = Vec::new();
        for rr in r_lo..=r_hi {
            for cc in c_lo..=c_hi {
                if let Some(q) = grid[rr * cols + cc] {
                    src.push(Point2::new(cc as f64, rr as f64));
                    dst.push(q);
                }
            }
        }
        let missing_error = |why: String| CalibError::BadTopology {
            source_name: name.to_string(),
            reason: format!("corner {i} (row {r}, column {c}) was not detected and {why}"),
        };
        let h = fit_dlt(&src, &dst)
            .map_err(|e| missing_error(format!("its neighbours fit no homography ({e})")))?;
        let at = |x: f64, y: f64| h.map(Point2::new(x, y));
        let predicted = at(c as f64, r as f64)?;
        // Square centres around the corner: a (−,−) and d (+,+) share a colour, b and c the other.
        let (cf, rf) = (c as f64, r as f64);
        let quad = [
            at(cf - 0.5, rf - 0.5)?,
            at(cf + 0.5, rf - 0.5)?,
            at(cf - 0.5, rf + 0.5)?,
            at(cf + 0.5, rf + 0.5)?,
        ];
        let radius = 0.15 * (quad[0] - quad[3]).norm();
        let means: Option<Vec<f64>> = quad.iter().map(|q| disc_mean(img, *q, radius)).collect();
        let Some(m) = means else {
            return Err(missing_error("its squares leave the image".into()));
        };
        let spread =
            m.iter().copied().fold(f64::MIN, f64::max) - m.iter().copied().fold(f64::MAX, f64::min);
        let alike = |a: f64, b: f64| (a - b).abs() < 0.25 * spread;
        let x_junction = spread >= min_contrast && alike(m[0], m[3]) && alike(m[1], m[2]);
        if !x_junction {
            return Err(missing_error(format!(
                "the image shows no X-junction where it should be ({:.1}, {:.1}); square means \
                 {:.0} {:.0} / {:.0} {:.0}",
                predicted.x, predicted.y, m[0], m[1], m[2], m[3]
            )));
        }
        out.push(predicted);
    }
    Ok(out)
}

/// Sum of cross products of column and row steps: positive for clockwise order on screen.
fn grid_handedness(corners: &[Point2<f64>], cols: usize, rows: usize) -> f64 {
    let mut sum = 0.0;
    for r in 0..rows - 1 {
        for c in 0..cols - 1 {
            let p = corners[r * cols + c];
            let a = corners[r * cols + c + 1] - p;
            let b = corners[(r + 1) * cols + c] - p;
            sum += a.x * b.y - a.y * b.x;
        }
    }
    sum
}

/// Mean grey value in a disc of radius `radius` around `centre`; `None` if it leaves the image.
fn disc_mean(img: &GrayImage, centre: Point2<f64>, radius: f64) -> Option<f64> {
    let (w, h) = (img.width() as f64, img.height() as f64);
    if centre.x - radius < 0.0
        || centre.y - radius < 0.0
        || centre.x + radius > w - 1.0
        || centre.y + radius > h - 1.0
    {
        return None;
    }
    let steps = 5;
    let mut acc = 0.0;
    let mut n = 0.0;
    for j in -steps..=steps {
        for i in -steps..=steps {
            let (dx, dy) = (i as f64 / steps as f64, j as f64 / steps as f64);
            if dx * dx + dy * dy <= 1.0 {
                acc += img.sample(centre.x + dx * radius, centre.y + dy * radius);
                n += 1.0;
            }
        }
    }
    Some(acc / n)
}

/// Decides whether to reverse `corners` (a 180° turn of the labels) so that the order is
/// camera-independent where the board's colouring allows, and image-based otherwise.
///
/// The colour compared is that of the two inner squares at the ends of the diagonal: the one
/// between corners 0, 1, `cols`, `cols + 1` and the one at the opposite end. (Outer squares
/// would be the natural choice, but printed boards often crop them to a sliver.) When
/// `cols + rows` is odd they have opposite colours; the order puts the dark one at corner 0.
fn half_turn(img: &GrayImage, corners: &[Point2<f64>], spec: &BoardSpec) -> (bool, OrderSource) {
    if (spec.cols + spec.rows) % 2 == 1 {
        if let Some(first_is_light) = first_square_is_light(img, corners, spec.cols) {
            return (first_is_light, OrderSource::SquareColour);
        }
    }
    let n = corners.len();
    let key = |p: &Point2<f64>| p.x + p.y;
    (
        key(&corners[n - 1]) < key(&corners[0]),
        OrderSource::ImagePosition,
    )
}

/// Whether the square inward of corner 0 is lighter than the one inward of the last corner;
/// `None` when the two do not differ clearly.
fn first_square_is_light(img: &GrayImage, corners: &[Point2<f64>], cols: usize) -> Option<bool> {
    let n = corners.len();
    let centre = |a: usize, b: usize, c: usize, d: usize| {
        let s = corners[a].coords + corners[b].coords + corners[c].coords + corners[d].coords;
        Point2::from(s / 4.0)
    };
    let first = centre(0, 1, cols, cols + 1);
    let last = centre(n - 1, n - 2, n - 1 - cols, n - 2 - cols);
    let radius = |a: usize, b: usize| 0.2 * (corners[a] - corners[b]).norm();
    let mf = disc_mean(img, first, radius(0, cols + 1))?;
    let ml = disc_mean(img, last, radius(n - 1, n - 2 - cols))?;
    let (lo, hi) = img.min_max();
    let contrast = f64::from(hi) - f64::from(lo);
    ((mf - ml).abs() > 0.2 * contrast).then_some(mf > ml)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn handedness_sign() {
        let mut pts = Vec::new();
        for r in 0..3 {
            for c in 0..4 {
                pts.push(Point2::new(c as f64 * 10.0, r as f64 * 10.0));
            }
        }
        assert!(grid_handedness(&pts, 4, 3) > 0.0);
        for r in 0..3 {
            pts[r * 4..(r + 1) * 4].reverse();
        }
        assert!(grid_handedness(&pts, 4, 3) < 0.0);
    }
}
