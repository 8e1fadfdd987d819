//! The integration tests of `evshutter-calibration`: one test binary (`autotests = false` in
//! Cargo.toml), one module per file here. Run one module with
//! `cargo test -p evshutter-calibration --test main <module>::`.
//!
//! A new test file here needs its `mod` line below: with `autotests = false` cargo does not
//! build it otherwise.

mod common;

mod chessboard;
mod homography;
mod opencv_stereo;
mod refiners_known_lens;
mod wide_angle;
