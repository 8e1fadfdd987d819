//! `evshutter-mock`: mock devices that replay recorded data through the device traits of
//! `evshutter-rig`, with fault injection (dropped and short packets, stalls, disconnects, dropped
//! frames, trigger-edge faults, clock drift).
//!
//! The device traits and the sequence format land with issue 3; until then this crate only
//! re-exports the rig crate so that the dependency direction (rig ← mock ← root) is fixed.
pub use evshutter_rig as rig;
