//! `evshutter-rig`: everything that touches sensor data before any algorithm sees it.
//!
//! - [`events`]: the columnar event buffer, external-trigger events, sensor geometry and the
//!   per-field digests used to prove that two files hold the same events.
//! - [`formats`]: streaming Prophesee codecs (EVT 2.0, EVT 2.1, EVT 3.0), the `.raw` header,
//!   `.dat` and CSV files, and one entry point that opens any of them.
//! - [`prophesee`]: the EVK4 driver over USB (nusb; libusb with feature `rusb`).
//! - [`v4l2`]: V4L2 rolling-shutter cameras (the ioctl transport behind feature `v4l`).
//! - [`pixels`]: camera pixel formats (Bayer, YUYV, MJPEG, GREY) converted to stored frames.
//! - [`rng`]: the seeded generator (SplitMix64) that the workspace's seeded draws share.
//!
//! Timestamps are integer microseconds (`i64`) everywhere in this crate. This crate depends on no
//! other evshutter crate.
#[cfg(feature = "aravis")]
pub mod aravis;
pub mod device;
pub mod events;
pub mod formats;
pub mod pixels;
pub mod prophesee;
pub mod rng;
pub mod sequence;
pub mod sync;
#[cfg(unix)]
pub mod v4l2;

pub use events::{EventBuffer, Geometry, TriggerEvent};
