//! Chessboard detection: ChESS corners and grid labelling by `calib-targets`, then this crate's
//! own ordering, sub-pixel refinement and validation.
//!
//! `calib-targets` (pinned `=0.16.1`) finds X-junctions and labels them with integer grid
//! coordinates; it promises that labels are right but may return a grid with missing or extra
//! corners, oriented by the image axes. Calibration needs more: exactly `cols × rows` corners, in
//! an order fixed to the *physical* board (so that two cameras, or two views, agree on which
//! corner is which), and positions accurate to a small fraction of a pixel. So this module
//!
//! 1. cuts the `cols × rows` window out of the labelled grid (refusing grids that hold none, or
//!    several, of them),
//! 2. orders it row-major with columns along the board's `cols` axis, a fixed handedness, and,
//!    where the board's colouring allows (cols + rows odd), the dark outer square at corner 0,
//! 3. refines the corners by gradient orthogonality ([`crate::subpixel`]),
//! 4. checks that rows and columns are monotone lattices, and that a RANSAC homography from the
//!    ideal board explains every corner; corners that break the local lattice (checked by a
//!    leave-one-out homography of the neighbours, which tolerates lens distortion) are refused.

use std::collections::HashMap;
use std::path::Path;

use calib_targets::chessboard::{
    default_chess_config, detect_corners, ChessboardDetector, ChessboardParams, GrayImageView,
};
use nalgebra::{Point2, Point3};

use crate::error::{CalibError, Result};
use crate::gray::GrayImage;
use crate::homography::fit_dlt;
use crate::homography_fit::{estimate_homography, HomographyOptions};
use crate::ransac::RansacOptions;
use crate::residual::ResidualReport;
use crate::subpixel::{refine_grid, SubpixelOptions};

/// A chessboard: inner corners per row and per column, and the square side length.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoardSpec {
    /// Inner corners along a row (OpenCV's `board_width`).
    pub cols: usize,
    /// Inner corners along a column (OpenCV's `board_height`).
    pub rows: usize,
    /// Side of one square, in the unit wanted for translations (e.g. metres).
    pub square_size: f64,
}

impl BoardSpec {
    /// Checks and builds a board description.
    pub fn new(cols: usize, rows: usize, square_size: f64) -> Result<Self> {
        let reason = if cols < 2 || rows < 2 {
            Some("needs at least 2 inner corners in each direction")
        } else if !(square_size > 0.0 && square_size.is_finite()) {
            Some("square size must be positive and finite")
        } else {
            None
        };
        match reason {
            Some(reason) => Err(CalibError::InvalidBoard {
                cols,
                rows,
                square_size,
                reason,
            }),
            None => Ok(Self {
                cols,
                rows,
                square_size,
            }),
        }
    }

    /// Number of inner corners.
    pub fn corner_count(&self) -> usize {
        self.cols * self.rows
    }

    /// Board-plane coordinates of the inner corners, row-major: index `r·cols + c` is at
    /// `(c·square, r·square)`. This is the order of [`BoardDetection::corners`].
    pub fn plane_points(&self) -> Vec<Point2<f64>> {
        let mut v = Vec::with_capacity(self.corner_count());
        for r in 0..self.rows {
            for c in 0..self.cols {
                v.push(Point2::new(
                    c as f64 * self.square_size,
                    r as f64 * self.square_size,
                ));
            }
        }
        v
    }

    /// The same points as 3-D board coordinates with Z = 0.
    pub fn object_points(&self) -> Vec<Point3<f64>> {
        self.plane_points()
            .into_iter()
            .map(|p| Point3::new(p.x, p.y, 0.0))
            .collect()
    }
}

/// How the 180° ambiguity of the board's order was resolved.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OrderSource {
    /// By the colour of the outer squares: the square diagonally outside corner 0 is the darker
    /// of the two end squares. Independent of the camera, so two views agree.
    SquareColour,
    /// By image position (corner 0 nearer the image's top-left): used when the board is
    /// symmetric under 180° (cols + rows even) or its end squares are not visible.
    ImagePosition,
}

/// Detection settings.
#[derive(Clone, Debug)]
pub struct DetectorOptions {
    /// Largest residual (px) a corner may have against the leave-one-out homography of its 3×3
    /// grid neighbourhood (twice this for the four board corners, which are extrapolated).
    pub max_fit_residual_px: f64,
    /// Global RANSAC threshold of the ideal-board homography, as a fraction of the median
    /// corner spacing (never below 2 px). Loose on purpose: lens distortion bends a board by a
    /// few pixels at its rim, while a mislabelled corner is off by a whole square.
    pub global_threshold_spacing: f64,
    /// Images whose grey range is below this are refused as flat.
    pub min_contrast: u8,
    /// Sub-pixel refinement (`None` keeps the ChESS positions; then no corner can be filled).
    pub subpixel: Option<SubpixelOptions>,
    /// Corners the grid labeller may have missed inside the board window; each is predicted
    /// from its neighbours, must show an X-junction and must refine to sub-pixel.
    pub max_missing_corners: usize,
}

impl Default for DetectorOptions {
    fn default() -> Self {
        Self {
            max_fit_residual_px: 1.0,
            global_threshold_spacing: 0.3,
            min_contrast: 16,
            subpixel: Some(SubpixelOptions::default()),
            max_missing_corners: 2,
        }
    }
}

/// A validated chessboard.
#[derive(Clone, Debug)]
pub struct BoardDetection {
    /// The image the board was found in (file path or caller's label).
    pub source_name: String,
    /// The board that was looked for.
    pub spec: BoardSpec,
    /// Sub-pixel corners, row-major in board order (see [`BoardSpec::plane_points`]).
    pub corners: Vec<Point2<f64>>,
    /// Residuals of the corners against the RANSAC+LM homography from the ideal board (px).
    /// Includes the lens distortion's bending, so it is a consistency figure, not an accuracy.
    pub board_fit: ResidualReport,
    /// Residual of each corner against the homography of its grid neighbours alone (px):
    /// insensitive to lens distortion, large for a corner off the lattice.
    pub local_fit: ResidualReport,
    /// How the 180° ambiguity was resolved.
    pub order: OrderSource,
    /// Corners the grid detector labelled (may exceed `spec.corner_count()` by stray
    /// labels outside the board, or fall short by the filled corners).
    pub labelled: usize,
    /// Row-major indices of corners the labeller missed and this module filled in.
    pub filled: Vec<usize>,
    /// Row-major indices of corners whose sub-pixel refinement broke the lattice and which
    /// keep the ChESS position instead.
    pub unrefined: Vec<usize>,
}

/// Detects a chessboard in an 8-bit grey buffer.
pub fn detect_chessboard_u8(
    width: usize,
    height: usize,
    pixels: &[u8],
    spec: &BoardSpec,
    options: &DetectorOptions,
) -> Result<BoardDetection> {
    let img = GrayImage::from_u8(width, height, pixels, "u8 buffer")?;
    detect_chessboard(&img, spec, options)
}

/// Detects a chessboard in an `f32` grey buffer (any range; it is stretched to 0..255).
pub fn detect_chessboard_f32(
    width: usize,
    height: usize,
    pixels: &[f32],
    spec: &BoardSpec,
    options: &DetectorOptions,
) -> Result<BoardDetection> {
    let img = GrayImage::from_f32(width, height, pixels, "f32 buffer")?;
    detect_chessboard(&img, spec, options)
}

/// Loads an image file and detects a chessboard in it.
pub fn detect_chessboard_file(
    path: &Path,
    spec: &BoardSpec,
    options: &DetectorOptions,
) -> Result<BoardDetection> {
    let img = GrayImage::load(path)?;
    detect_chessboard(&img, spec, options)
}

/// Detects, orders, refines and validates a chessboard.
pub fn detect_chessboard(
    img: &GrayImage,
    spec: &BoardSpec,
    options: &DetectorOptions,
) -> Result<BoardDetection> {
    let spec = BoardSpec::new(spec.cols, spec.rows, spec.square_size)?;
    let name = img.source_name().to_string();
    let (lo, hi) = img.min_max();
    if hi.saturating_sub(lo) < options.min_contrast {
        return Err(CalibError::FlatImage {
            source_name: name,
            min: f32::from(lo),
            max: f32::from(hi),
        });
    }
    let (labels, labelled) = labelled_grid(img)?;
    let max_missing = if options.subpixel.is_some() {
        options.max_missing_corners
    } else {
        0
    };
    let window = order_window(
        img,
        &labels,
        labelled,
        &spec,
        max_missing,
        options.min_contrast,
    )?;
    let mut corners = window.corners;
    let filled: Vec<usize> = (0..corners.len()).filter(|&i| window.filled[i]).collect();
    let detected = corners.clone();
    let mut refined = vec![false; corners.len()];
    if let Some(sub) = &options.subpixel {
        refined = refine_grid(img, &mut corners, spec.cols, spec.rows, sub);
        if let Some(&i) = filled.iter().find(|&&i| !refined[i]) {
            return Err(CalibError::BadTopology {
                source_name: name,
                reason: format!(
                    "corner {i} was not detected, and the one predicted from its neighbours \
                     does not refine to an X-junction"
                ),
            });
        }
    }
    check_topology(&name, &corners, spec.cols, spec.rows)?;
    let limit = |i: usize| options.max_fit_residual_px * corner_limit_factor(i, &spec);
    let mut local_fit = local_residuals(&name, &corners, spec.cols, spec.rows)?;
    // A refinement can be pulled off by the board's rim (cropped outer squares, the margin):
    // where a refined corner breaks the lattice, fall back to the detector's own position.
    let unrefined: Vec<usize> = (0..corners.len())
        .filter(|&i| refined[i] && !window.filled[i] && local_fit.per_point[i] > limit(i))
        .collect();
    if !unrefined.is_empty() {
        for &i in &unrefined {
            corners[i] = detected[i];
        }
        check_topology(&name, &corners, spec.cols, spec.rows)?;
        local_fit = local_residuals(&name, &corners, spec.cols, spec.rows)?;
    }
    let worst = (0..corners.len())
        .max_by(|&a, &b| {
            (local_fit.per_point[a] / limit(a)).total_cmp(&(local_fit.per_point[b] / limit(b)))
        })
        .expect("at least four corners");
    if local_fit.per_point[worst] > limit(worst) {
        return Err(CalibError::BoardResidual {
            source_name: name,
            rms_px: local_fit.rms,
            max_px: local_fit.per_point[worst],
            worst_corner: worst,
            limit_px: limit(worst),
        });
    }
    let board_fit = global_fit(&name, &corners, &spec, options)?;
    Ok(BoardDetection {
        source_name: name,
        spec,
        corners,
        board_fit,
        local_fit,
        order: window.order,
        labelled,
        filled,
        unrefined,
    })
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

/// Grid label → sub-pixel position, from `calib-targets`.
type LabelMap = HashMap<(i32, i32), Point2<f64>>;

/// Runs ChESS + grid labelling; tries the default corner-strength floor first, then none
/// (weak corners on a defocused or low-contrast board), keeping the larger grid.
fn labelled_grid(img: &GrayImage) -> Result<(LabelMap, usize)> {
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
struct OrderedWindow {
    corners: Vec<Point2<f64>>,
    filled: Vec<bool>,
    order: OrderSource,
}

/// Cuts the `cols × rows` window out of the labelled grid, fills up to `max_missing` corners
/// the labeller missed, and orders the window in board order.
fn order_window(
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

/// Rows and columns must step the same way each time with lengths that change smoothly, and the
/// two directions must not be parallel.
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

/// A window of up to `2·half + 1` indices around `i` in `0..n`, shifted inward at the borders.
fn window(i: usize, n: usize, half: usize) -> (usize, usize) {
    let span = (2 * half).min(n - 1);
    let lo = i.saturating_sub(half).min(n - 1 - span);
    (lo, lo + span)
}

/// RANSAC + LM homography from the ideal board to the corners; every corner must be an inlier.
fn global_fit(
    name: &str,
    corners: &[Point2<f64>],
    spec: &BoardSpec,
    options: &DetectorOptions,
) -> Result<ResidualReport> {
    let mut steps: Vec<f64> = (0..spec.rows)
        .flat_map(|r| (0..spec.cols - 1).map(move |c| r * spec.cols + c))
        .map(|i| (corners[i + 1] - corners[i]).norm())
        .collect();
    steps.sort_by(f64::total_cmp);
    let threshold_px = (options.global_threshold_spacing * steps[steps.len() / 2]).max(2.0);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn board_spec_rejects_nonsense() {
        assert!(BoardSpec::new(1, 6, 0.025).is_err());
        assert!(BoardSpec::new(9, 6, 0.0).is_err());
        assert!(BoardSpec::new(9, 6, f64::NAN).is_err());
        let b = BoardSpec::new(9, 6, 0.025).unwrap();
        let p = b.plane_points();
        assert_eq!(p.len(), 54);
        assert_eq!(p[10], Point2::new(0.025, 0.025));
    }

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
