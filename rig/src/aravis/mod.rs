//! GenICam frame cameras (USB3 Vision, GigE Vision) through Aravis 0.8 — feature `aravis`.
//!
//! - [`AravisCamera`] (`camera`): opens a camera by id, sets exposure, gain, frame rate,
//!   pixel format and region through GenICam features, streams into a pool of Aravis buffers
//!   (`stream`), and hands out frames through [`crate::device::FrameCamera`], converted by
//!   [`crate::pixels`] (a Bayer mosaic is demosaiced or kept raw);
//! - the strobe output and frame-start trigger (`lines`): `LineSelector`/`LineMode`/
//!   `LineSource = ExposureActive`, `TriggerMode`/`TriggerSource`/`TriggerActivation`, as the
//!   [`crate::device::StrobeOutput`] and [`crate::device::FrameTriggerInput`] capabilities;
//! - chunk data (`chunks`): frame id, exposure-start timestamp and exposure per frame, where
//!   the camera sends them;
//! - frame ids (`frame_ids`): GigE Vision's 16-bit block ids wrap (65535 → 1), so they are
//!   unwrapped into one increasing count, and gaps become lost frames;
//! - [`interfaces`]: which Aravis transports are searched. **Discovery on GigE Vision
//!   broadcasts on every network interface**; tests use only the in-process Fake interface,
//!   or the GigE simulator opened by its loopback address inside an isolated network namespace;
//! - [`fake`]: the Fake camera's GenICam description extended with a Blackfly-S-like line and
//!   chunk block, so strobe and chunk configuration can be tested without hardware.
//!
//! Known binding bugs are worked around by calling `aravis_sys` directly (boolean queries that
//! the 0.11 bindings turn into `Result<(), _>`).
mod camera;
mod chunks;
pub mod fake;
mod features;
mod frame_ids;
pub mod interfaces;
mod lines;
mod stream;
mod version;

pub use camera::{AravisCamera, AravisConfig, Region};
pub use frame_ids::{FrameAccounting, FrameIdTracker};
pub use stream::StreamStats;
pub use version::{async_usb_is_safe, runtime_version, AravisVersion};

#[cfg(test)]
mod tests;
