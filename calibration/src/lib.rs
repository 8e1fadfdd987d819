//! `evshutter-calibration`: geometric calibration between the event sensor and the
//! global-shutter frame camera of a beamsplitter rig, and of either camera on its own.
//!
//! The two sensors share one optical axis, so a single homography maps event pixels into the
//! frame; this crate finds the chessboard corners that fix it, estimates it robustly, and
//! calibrates a camera's intrinsics and lens distortion. It depends on no other evshutter crate
//! so it can be used on its own.
//!
//! - [`chessboard`]: chessboard corners with sub-pixel positions in an order fixed to the
//!   physical board, from `u8`/`f32` buffers or PNG/JPEG files ([`gray`]), validated (full
//!   grid, monotone lattice, leave-one-out and RANSAC homography residuals). ChESS corners and
//!   grid labels come from the pinned `calib-targets` crate; window cutting, ordering, filling
//!   of missed corners, refinement ([`subpixel`]) and validation are this crate's.
//! - [`homography`], [`ransac`], [`homography_fit`]: the Hartley-normalised DLT, seeded RANSAC,
//!   Levenberg–Marquardt on the transfer error, residual reports ([`residual`]), mapping both
//!   ways, and typed errors for too few, collinear or non-finite points and singular maps.
//! - [`board_pair`]: the homography between two views of one board (event → frame, left →
//!   right).
//! - [`zhang`], [`intrinsics`], [`camera`], [`distortion`]: Zhang's closed-form intrinsics and the
//!   joint LM refinement of K (optionally `fx = fy`, always zero skew), OpenCV's k1, k2, p1, p2,
//!   k3 distortion and every view's pose. The reprojection error reported is OpenCV's
//!   `calibrateCamera` value: the RMS of the Euclidean corner residuals over all views.
//! - [`lm`]: the small dense Levenberg–Marquardt solver both fits use.
//!
//! - [`time_offset`]: offset and drift between the frame camera's clock and the event clock from
//!   scene activity, for rigs without a strobe wired to trigger-in (wired rigs use the trigger
//!   edges: `evshutter_rig::sync`).
//!
//! Every fallible function returns [`CalibError`], which names the image, view, point or value
//! at fault. Fits check their inputs (count, finiteness, degeneracy) and their results
//! (singularity, finiteness), so finite input never yields a NaN where an error belongs.

pub mod board_pair;
pub mod camera;
pub mod chessboard;
pub mod distortion;
pub mod error;
pub mod gray;
pub mod homography;
pub mod homography_fit;
pub mod intrinsics;
pub mod lm;
pub mod ransac;
pub mod residual;
mod rng;
pub mod subpixel;
pub mod time_offset;
pub mod zhang;

pub use board_pair::board_pair_homography;
pub use camera::{Camera, CameraMatrix, Pose};
pub use chessboard::{
    detect_chessboard, detect_chessboard_f32, detect_chessboard_file, detect_chessboard_u8,
    BoardDetection, BoardSpec, DetectorOptions, OrderSource,
};
pub use distortion::Distortion;
pub use error::{CalibError, Result};
pub use gray::GrayImage;
pub use homography::{fit_dlt, Homography};
pub use homography_fit::{
    estimate_homography, refine_homography, HomographyEstimate, HomographyOptions,
};
pub use intrinsics::{calibrate_camera, CalibrationOptions, CameraCalibration, PlanarView};
pub use ransac::{ransac_homography, RansacOptions, RansacResult};
pub use residual::ResidualReport;
pub use subpixel::{SubpixelMethod, SubpixelOptions};
pub use time_offset::{estimate_activity_offset, ActivityOffset, ActivityOptions, FrameChange};
pub use zhang::InitMethod;
