//! The integration tests of `evshutter`: one test binary (`autotests = false` in Cargo.toml),
//! one module per capability, each in its own file here. (It was 27 binaries, each linking the
//! whole crate: 1.2 GB of executables.)
//!
//! Run one module with `cargo test --test main <module>::`, e.g.
//! `cargo test --test main fuzz_decoders:: -- --nocapture`.
//!
//! A new test file here needs its `mod` line below: with `autotests = false` cargo does not
//! build it otherwise.

mod common;

mod bad_input;
mod calibrate;
mod calibrate_camera;
mod calibrate_sim;
mod capture;
mod codecs;
mod correct_sim;
mod corruption_campaign;
mod do_no_harm;
// `evshutter doctor` against Aravis's Fake camera: needs the Aravis backend.
#[cfg(feature = "aravis")]
mod doctor;
mod event_sim;
mod example_rigs;
mod flow_real_texture;
mod fuzz_decoders;
mod hardening;
#[cfg(feature = "hdf5")]
mod hdf5_events;
mod huge_times;
mod interop_faery;
mod preview_browser;
mod preview_record;
mod prophesee_usb;
mod recorder;
mod recorder_live;
mod rs_sim_adaptive;
mod sim_from_frames;
mod sim_render;
mod sim_sequence;
