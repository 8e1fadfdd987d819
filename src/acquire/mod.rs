//! The acquisition layer: rigs, recordings and their live and offline use. It depends on the
//! correction ([`crate::correct`]) and simulation ([`crate::sim`]) layers and the foundation;
//! the benchmarks above it measure these pipelines, nothing here depends on them.
//!
//! - [`rigfile`]: the rig description (`rig.toml`) that `evshutter capture` records from;
//! - [`devices`]: naming and opening the devices `record`, `capture` and `preview` read
//!   (mock replays, the EVK4 over USB or emulated, a rig description's cameras);
//! - [`recorder`]: recording devices into sequences, replaying and describing them;
//! - [`capture`]: a rig description in, a synchronised sequence out (`evshutter capture`);
//! - [`doctor`]: the rig's devices, trigger wiring and sync checked before a capture;
//! - [`calibrate`]: event sensor ↔ frame camera calibration of a recorded sequence;
//! - [`sequence_setup`]: the frame timing, event model and alignment a sequence implies;
//! - [`sequence_correction`]: every RS frame of a sequence corrected to GS images
//!   (`evshutter correct SEQ`);
//! - [`preview`]: the live-corrected preview served on a local web page;
//! - [`inspect`]: what an event file holds (counts, time range, triggers, digests);
//! - [`convert`]: lossless conversion between event formats, verified by digests;
//! - [`errors`]: what the error types of these modules share (each module has its own).
pub mod calibrate;
pub mod capture;
pub mod convert;
pub mod devices;
pub mod doctor;
pub mod errors;
pub mod inspect;
pub mod preview;
pub mod recorder;
pub mod rigfile;
pub mod sequence_correction;
pub mod sequence_setup;
