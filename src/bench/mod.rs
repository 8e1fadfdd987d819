//! The benchmark layer: every `evshutter bench*` command's measurement, one module each (named
//! as the command: `bench-decode` is [`decode`]). It may use every layer below it; nothing
//! below depends on it.
//!
//! - [`suite`]: `evshutter bench`, run time against error of every correction method over its
//!   settings on simulated scenes, with [`evaluate`] scoring methods against a simulated
//!   sequence's ground truth (`evshutter eval`);
//! - [`correct`]: `bench-correct`, the correction methods' run time at camera resolution;
//! - [`net`]: `bench-net`, the network's inference time and accuracy;
//! - [`decode`]: `bench-decode`, event decoding throughput on synthetic streams;
//! - [`record`]: `bench-record`, the recorder's throughput from emulated devices;
//! - [`driver`]: `bench-driver`, the EVK4 driver path's throughput (emulated camera → transfer
//!   ring → decoder);
//! - [`preview`]: `bench-preview`, the live preview's frame rate and latency;
//! - [`render`]: `bench-render`, the scene renderer's time per image;
//! - [`events`]: `bench-events`, the event simulator's throughput;
//! - [`flow`]: `bench-flow`, dense optical flow's time and error.
pub mod correct;
pub mod decode;
pub mod driver;
pub mod evaluate;
pub mod events;
pub mod flow;
pub mod net;
pub mod preview;
pub mod record;
pub mod render;
pub mod suite;
