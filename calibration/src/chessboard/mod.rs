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
//! 4. checks that rows and columns are monotone lattices, that each corner sits on the lattice
//!    of its 3×3 neighbourhood (a leave-one-out homography, which tolerates lens distortion),
//!    and that one RANSAC homography from the ideal board takes in every corner.
//!
//! The private submodules `grid` (steps 1–2) and `validate` (step 4) hold the details.

mod grid;
mod validate;

use std::path::Path;

use nalgebra::{Point2, Point3};

use crate::error::{CalibError, Result};
use crate::gray::GrayImage;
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
    /// Residuals of the straightened corners against the RANSAC+LM homography from the ideal
    /// board (px). What the division model leaves of the lens's bending is in it, so it is a
    /// consistency figure, not an accuracy.
    pub board_fit: ResidualReport,
    /// Residual of each straightened corner against the homography of its grid neighbours
    /// alone (px): insensitive to lens distortion, large for a corner off the lattice.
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
    let (labels, labelled) = grid::labelled_grid(img)?;
    // Filled corners are only trusted once they refine to an X-junction.
    let max_missing = if options.subpixel.is_some() {
        options.max_missing_corners
    } else {
        0
    };
    let window = grid::order_window(
        img,
        &labels,
        labelled,
        &spec,
        max_missing,
        options.min_contrast,
    )?;
    let detected = window.corners;
    let mut corners = detected.clone();
    let filled: Vec<usize> = (0..corners.len()).filter(|&i| window.filled[i]).collect();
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
    // A refinement can be pulled off by the board's rim (cropped outer squares, the margin);
    // corners it moved off the lattice go back to the detector's own position.
    let revertible: Vec<bool> = (0..corners.len())
        .map(|i| refined[i] && !window.filled[i])
        .collect();
    // The checks run on straightened corners (see `validate::straighten`), so lens
    // distortion does not read as corners off the lattice.
    let centre = Point2::new(img.width() as f64 / 2.0, img.height() as f64 / 2.0);
    let radius = centre.coords.norm();
    let (mut straight, lambda) = validate::straighten(&corners, &spec, centre, radius);
    let straight_detected: Vec<Point2<f64>> = if lambda == 0.0 {
        detected.clone()
    } else {
        let d = |p: &Point2<f64>| {
            let v = p - centre;
            centre + v / (1.0 + lambda * v.norm_squared() / (radius * radius))
        };
        detected.iter().map(d).collect()
    };
    let lattice = validate::check_lattice(
        &name,
        &mut straight,
        &straight_detected,
        &revertible,
        &spec,
        options.max_fit_residual_px,
    )?;
    for &i in &lattice.reverted {
        corners[i] = detected[i];
    }
    let board_fit =
        validate::global_fit(&name, &straight, &spec, options.global_threshold_spacing)?;
    Ok(BoardDetection {
        source_name: name,
        spec,
        corners,
        board_fit,
        local_fit: lattice.local_fit,
        order: window.order,
        labelled,
        filled,
        unrefined: lattice.reverted,
    })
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
        assert_eq!(b.object_points()[53], Point3::new(0.2, 0.125, 0.0));
    }
}
