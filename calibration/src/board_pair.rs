//! Homography between two views of the same planar board (e.g. the left and right camera, or
//! the frame camera and an event-derived image).
//!
//! Because [`crate::chessboard`] orders corners by the physical board, corner `i` of one view is
//! corner `i` of the other, and the pair of corner lists is a correspondence set. For the
//! beamsplitter rig this is the event→frame map itself; for a stereo pair it is the homography
//! induced by the board plane, which only holds for that plane.

use crate::chessboard::BoardDetection;
use crate::error::{CalibError, Result};
use crate::homography_fit::{estimate_homography, HomographyEstimate, HomographyOptions};

/// Homography mapping the corners of `from` onto the corners of `to`.
///
/// Fails with [`CalibError::LengthMismatch`] when the two detections are of different boards.
pub fn board_pair_homography(
    from: &BoardDetection,
    to: &BoardDetection,
    options: &HomographyOptions,
) -> Result<HomographyEstimate> {
    if from.spec.cols != to.spec.cols || from.spec.rows != to.spec.rows {
        return Err(CalibError::LengthMismatch {
            what: "board pair (different boards)",
            left: from.corners.len(),
            right: to.corners.len(),
        });
    }
    estimate_homography(&from.corners, &to.corners, options)
}
