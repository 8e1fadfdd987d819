//! `evshutter-mock`: mock devices that replay recorded data through the device traits of
//! `evshutter-rig` ([`EventCamera`](evshutter_rig::device::EventCamera),
//! [`FrameCamera`](evshutter_rig::device::FrameCamera)), so the whole acquisition path runs
//! without hardware, exactly as if the rig were live.
//!
//! - [`MockRig::from_sequence`]: both cameras of a recorded sequence on one replay clock.
//! - [`MockEventCamera::from_chunks`]: a raw EVT 3.0 stream cut at its recorded USB packet
//!   sizes ([`ChunkedStream`], e.g. `ros_evt3_vga_triggers.evt3` + `.chunks.txt`).
//! - [`Pacing`]: real time (recorded timestamps, scaled by a speed factor) or as fast as
//!   possible.
//! - Faults ([`EventFaults`], [`FrameFaults`]), seeded and counted in a [`FaultLog`]: dropped and
//!   short packets (→ `Overflow`), stalls (→ `Timeout`), disconnects (→ `Disconnected`), lost
//!   and repeated trigger edges (→ counted by trigger sync), dropped frames (→ frame-id gaps and
//!   `frames_lost`), clock drift and offset of the GS camera (→ the fitted clock model).
//!
//! - [`prophesee`]: an emulated EVK4 on USB (register file, streaming, USB faults) for the real
//!   driver of `evshutter_rig::prophesee`.
//!
//! Timestamps a mock reports are the recorded ones (host times shifted by injected stalls), so a
//! replay is reproducible; pacing only decides when they are delivered.
mod event_camera;
mod faults;
mod frame_camera;
mod mock_rig;
mod pacing;
pub mod prophesee;
mod replay_state;
mod rng;
mod source;
mod trigger_edit;

pub use event_camera::MockEventCamera;
pub use evshutter_rig as rig;
pub use faults::{EventFaults, FaultLog, FrameFaults};
pub use frame_camera::MockFrameCamera;
pub use mock_rig::{MockRig, ReplayOptions};
pub use pacing::{Pacing, ReplayClock};
pub use source::ChunkedStream;
