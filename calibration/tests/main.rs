//! The integration tests of `evshutter-calibration`: one test binary (`autotests = false` in
//! Cargo.toml), one module per file here. Run one module with
//! `cargo test -p evshutter-calibration --test main <module>::`.

mod common;

mod chessboard;
mod homography;
mod opencv_stereo;
mod refiners_known_lens;
mod wide_angle;
