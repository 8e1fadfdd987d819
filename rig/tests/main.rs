//! The integration tests of `evshutter-rig`: one test binary (`autotests = false` in
//! Cargo.toml), one module per file here. Run one module with
//! `cargo test -p evshutter-rig --test main <module>::`.
//!
//! A new test file here needs its `mod` line below: with `autotests = false` cargo does not
//! build it otherwise.

// Re-runs itself inside a network namespace (only loopback there): see the module.
// Helpers shared with the test binaries of the root crate and of evshutter-mock.
#[path = "../../tests/common/rig.rs"]
mod common;

#[cfg(all(feature = "aravis", target_os = "linux"))]
mod aravis_gv;
mod evt3_simd;
mod roundtrip;
mod sequence;
