//! evshutter: event-assisted rolling-shutter correction (EvShutter, CVPR 2023) and tooling for
//! the beamsplitter rigs that record its data.
//!
//! This crate holds the algorithms and pipelines; sensor data types, codecs and devices live in
//! [`evshutter_rig`], calibration in [`evshutter_calibration`], mock devices in
//! [`evshutter_mock`].
//!
//! - [`capture`]: a rig description in, a synchronised sequence out (`evshutter capture`).
//! - [`calibrate`]: event sensor ↔ frame camera calibration of a recorded sequence.
//! - [`inspect`]: what an event file holds (counts, time range, triggers, digests).
//! - [`convert`]: lossless conversion between event formats, verified by digests.
//! - [`bench`]: decode-throughput benchmarks and the synthetic streams they use.
//! - [`recorder`]: recording devices into sequences, replaying and describing them.
//! - [`rigfile`]: the rig description (`rig.toml`) that `evshutter capture` records from.
//! - [`image`]: float images in linear light, transfer functions, image files.
//! - [`timing`]: rolling-shutter row timing on the event clock.
//! - [`synthetic`]: deterministic synthetic event streams for demos, tests and benchmarks.
pub mod bench;
pub mod calibrate;
pub mod capture;
pub mod convert;
pub mod image;
pub mod inspect;
pub mod recorder;
pub mod rigfile;
pub mod synthetic;
pub mod timing;

pub use evshutter_calibration as calibration;
pub use evshutter_mock as mock;
pub use evshutter_rig as rig;
