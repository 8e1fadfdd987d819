//! `evshutter-calibration`: geometric and temporal calibration between the event sensor and the
//! global-shutter frame camera of a beamsplitter rig.
//!
//! Planned contents (issue 8): chessboard corners in frames and in event-derived images,
//! the event→frame homography (normalised DLT, RANSAC, Levenberg–Marquardt), intrinsics and
//! distortion (Zhang), and the time offset and drift between the two clocks. The crate depends on
//! no other evshutter crate so it can be used on its own.
