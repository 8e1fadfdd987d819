//! The integration tests of `evshutter-mock`: one test binary (`autotests = false` in
//! Cargo.toml), one module per file here. Run one module with
//! `cargo test -p evshutter-mock --test main <module>::`.
//!
//! A new test file here needs its `mod` line below: with `autotests = false` cargo does not
//! build it otherwise.

// Helpers shared with the test binaries of the root crate and of evshutter-rig.
#[path = "../../tests/common/rig.rs"]
mod common;

mod prophesee;
mod replay;
