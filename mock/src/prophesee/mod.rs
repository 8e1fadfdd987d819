//! An emulated Prophesee EVK4 on USB: a device model behind the transport traits of
//! [`evshutter_rig::prophesee`], so the real driver runs unchanged without a camera.
//!
//! - [`EmulatedCamera`]: the device (and a one-device [`UsbBackend`]); its register file
//!   answers Treuzell commands like the sensor (system id, serial, info frames, registers,
//!   factory biases) and logs every write and wait; its data endpoint streams a recorded EVT
//!   3.0 file at its packet sizes while the registers say the sensor runs.
//! - [`EmulatedConfig`]: identity, factory biases, stale data, [`EmulatedPacing`], repeats,
//!   [`AtEnd`], and [`UsbFaults`] (STALL, pause, timeout, short transfers, disconnect, a
//!   register that never acknowledges; a wrong system id is just another `system_id`).
//!
//! [`UsbBackend`]: evshutter_rig::prophesee::UsbBackend
mod camera;
mod config;
mod registers;

pub use camera::{EmulatedCamera, EmulatedCounters, DEFAULT_CHUNK_BYTES};
pub use config::{AtEnd, EmulatedConfig, EmulatedPacing, UsbFaults};
pub use registers::RegisterFile;
