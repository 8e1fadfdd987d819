//! The crate's one error type.
//!
//! Every fallible function returns [`CalibError`]. Variants carry the thing at fault (the image
//! `source_name`, a view index, a point index, the offending value) so that a failure in a batch
//! of images or views can be traced without re-running under a debugger. The fits return these
//! errors where they would otherwise produce a NaN or an infinity.

use std::path::PathBuf;

/// Result alias used throughout the crate.
pub type Result<T, E = CalibError> = std::result::Result<T, E>;

/// Everything that can go wrong in detection, fitting and calibration.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CalibError {
    /// An image file could not be opened or decoded.
    #[error("image {path}: cannot be read: {error}")]
    ImageRead {
        /// The file that failed.
        path: PathBuf,
        /// What the decoder said (part of the message, so not also a `source()`).
        error: image::ImageError,
    },

    /// A raw pixel buffer does not hold `width × height` values, or a side is zero.
    #[error("{source_name}: buffer of {len} pixels does not match {width}×{height}")]
    BufferSize {
        /// Where the buffer came from (file name or a caller's label).
        source_name: String,
        /// Declared width in pixels.
        width: usize,
        /// Declared height in pixels.
        height: usize,
        /// Actual buffer length.
        len: usize,
    },

    /// A floating-point image holds a NaN or an infinity.
    #[error("{source_name}: pixel {index} is not finite ({value})")]
    NonFinitePixel {
        /// Where the buffer came from.
        source_name: String,
        /// Row-major pixel index.
        index: usize,
        /// The value found.
        value: f32,
    },

    /// The image has (almost) no contrast, e.g. an all-black frame: no corner can exist in it.
    #[error("{source_name}: image has no contrast (min {min}, max {max}); no board can be found")]
    FlatImage {
        /// Where the image came from.
        source_name: String,
        /// Smallest grey value.
        min: f32,
        /// Largest grey value.
        max: f32,
    },

    /// A board description that cannot describe a chessboard (too few corners, bad square size).
    #[error("invalid board {cols}×{rows} inner corners, square {square_size}: {reason}")]
    InvalidBoard {
        /// Inner corners along a row.
        cols: usize,
        /// Inner corners along a column.
        rows: usize,
        /// Square side length.
        square_size: f64,
        /// Which rule it breaks.
        reason: &'static str,
    },

    /// No chessboard with the requested number of inner corners was found.
    #[error(
        "{source_name}: no {cols}×{rows} chessboard found ({found} grid corners labelled, \
         largest grid {grid_cols}×{grid_rows})"
    )]
    BoardNotFound {
        /// Where the image came from.
        source_name: String,
        /// Requested inner corners per row.
        cols: usize,
        /// Requested inner corners per column.
        rows: usize,
        /// Corners the grid detector labelled (0 when it found nothing).
        found: usize,
        /// Extent of the labelled grid along its first axis.
        grid_cols: usize,
        /// Extent of the labelled grid along its second axis.
        grid_rows: usize,
    },

    /// A board was found but its corner grid is not a consistent, monotone lattice.
    #[error("{source_name}: chessboard grid topology is inconsistent: {reason}")]
    BadTopology {
        /// Where the image came from.
        source_name: String,
        /// What is wrong, with the corner at fault.
        reason: String,
    },

    /// A corner is off the lattice of its neighbours (leave-one-out homography of its 3×3
    /// neighbourhood): mislocated, or not a board corner at all.
    #[error(
        "{source_name}: corner {corner} is {residual_px:.3} px off the lattice of its \
         neighbours (limit {limit_px} px; rms over the board {rms_px:.3} px)"
    )]
    OffLattice {
        /// Where the image came from.
        source_name: String,
        /// Row-major index of the corner.
        corner: usize,
        /// Its leave-one-out residual in pixels.
        residual_px: f64,
        /// The limit it broke.
        limit_px: f64,
        /// RMS leave-one-out residual over all corners.
        rms_px: f64,
    },

    /// Not every corner agrees with one homography from the ideal board (RANSAC outliers).
    #[error(
        "{source_name}: corners do not fit one board homography: {rms_px:.3} px rms / \
         {max_px:.3} px max (corner {worst_corner}), inlier threshold {limit_px:.2} px"
    )]
    BoardResidual {
        /// Where the image came from.
        source_name: String,
        /// RMS residual in pixels.
        rms_px: f64,
        /// Largest residual in pixels.
        max_px: f64,
        /// Row-major index of the worst corner.
        worst_corner: usize,
        /// The limit it broke.
        limit_px: f64,
    },

    /// Two point lists that must pair up have different lengths.
    #[error("{what}: {left} source points but {right} destination points")]
    LengthMismatch {
        /// Which operation.
        what: &'static str,
        /// Length of the first list.
        left: usize,
        /// Length of the second list.
        right: usize,
    },

    /// Too few points (or views) for the estimate.
    #[error("{what}: needs at least {needed}, got {got}")]
    TooFew {
        /// What is counted (e.g. "homography point pairs", "calibration views").
        what: &'static str,
        /// The minimum.
        needed: usize,
        /// What was given.
        got: usize,
    },

    /// A coordinate or parameter is NaN or infinite.
    #[error("{what}: value {index} is not finite ({value})")]
    NonFinite {
        /// Which list or parameter vector.
        what: &'static str,
        /// Index of the bad entry.
        index: usize,
        /// The value found.
        value: f64,
    },

    /// The points do not determine the estimate: coincident, collinear, or otherwise degenerate.
    #[error("{what}: degenerate configuration: {reason}")]
    Degenerate {
        /// Which estimate.
        what: &'static str,
        /// Why, with the measured quantity.
        reason: String,
    },

    /// The homography is (numerically) singular: it collapses the plane onto a line or point.
    #[error("homography is near singular: singular-value ratio {ratio:e} below {limit:e}")]
    SingularHomography {
        /// Smallest over largest singular value of the normalised matrix.
        ratio: f64,
        /// The threshold.
        limit: f64,
    },

    /// A point maps to (or too close to) the line at infinity.
    #[error("point {index} ({x}, {y}) maps to infinity (w = {w:e})")]
    PointAtInfinity {
        /// Index of the point in its list (0 for a single point).
        index: usize,
        /// Input x.
        x: f64,
        /// Input y.
        y: f64,
        /// Homogeneous scale after mapping.
        w: f64,
    },

    /// A board point lies behind (or on) the camera's image plane under the given pose.
    #[error("board point ({x}, {y}, {z}) is not in front of the camera (depth {depth})")]
    BehindCamera {
        /// Board x.
        x: f64,
        /// Board y.
        y: f64,
        /// Board z.
        z: f64,
        /// Depth in the camera frame.
        depth: f64,
    },

    /// RANSAC could not find a model supported by enough inliers.
    #[error(
        "RANSAC: best model has {inliers} inliers of {total} (need {needed}) at {threshold_px} px"
    )]
    RansacFailed {
        /// Inliers of the best model.
        inliers: usize,
        /// Points given.
        total: usize,
        /// Inliers required.
        needed: usize,
        /// Inlier threshold in pixels.
        threshold_px: f64,
    },

    /// The nonlinear optimiser could not start or produced a non-finite state.
    #[error("Levenberg–Marquardt: {reason}")]
    Optimisation {
        /// What happened.
        reason: String,
    },

    /// The closed-form (Zhang) intrinsics are not physical (e.g. negative focal length squared).
    #[error("intrinsics initialisation failed: {reason}")]
    IntrinsicsInit {
        /// Which quantity came out wrong, with its value.
        reason: String,
    },

    /// An error that belongs to one calibration view.
    #[error("view {view}: {error}")]
    InView {
        /// Index of the view in the caller's list.
        view: usize,
        /// The underlying error (part of the message, so not also a `source()`).
        error: Box<CalibError>,
    },
}

impl CalibError {
    /// Wraps `self` with the index of the view it belongs to.
    pub fn in_view(self, view: usize) -> Self {
        CalibError::InView {
            view,
            error: Box::new(self),
        }
    }
}

/// Fails with [`CalibError::NonFinite`] on the first NaN or infinite coordinate.
pub(crate) fn check_finite_points(
    what: &'static str,
    points: &[nalgebra::Point2<f64>],
) -> Result<()> {
    for (index, p) in points.iter().enumerate() {
        for value in [p.x, p.y] {
            if !value.is_finite() {
                return Err(CalibError::NonFinite { what, index, value });
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn view_wrapper_names_the_view() {
        let e = CalibError::TooFew {
            what: "homography point pairs",
            needed: 4,
            got: 2,
        }
        .in_view(7);
        let text = e.to_string();
        assert!(text.starts_with("view 7:"), "{text}");
        assert!(text.contains("got 2"), "{text}");
    }

    #[test]
    fn finite_check_reports_index_and_value() {
        let pts = [
            nalgebra::Point2::new(0.0, 1.0),
            nalgebra::Point2::new(f64::NAN, 1.0),
        ];
        match check_finite_points("src", &pts) {
            Err(CalibError::NonFinite { index: 1, .. }) => {}
            other => panic!("unexpected {other:?}"),
        }
    }
}
