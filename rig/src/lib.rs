//! `evshutter-rig`: everything that touches sensor data before any algorithm sees it.
//!
//! - [`events`]: the columnar event buffer, external-trigger events, sensor geometry and the
//!   per-field digests used to prove that two files hold the same events.
//! - [`formats`]: streaming Prophesee codecs (EVT 2.0, EVT 2.1, EVT 3.0), the `.raw` header,
//!   `.dat` and CSV files, and one entry point that opens any of them.
//! - [`prophesee`]: the EVK4 driver over USB (nusb; libusb with feature `rusb`).
//! - [`v4l2`]: V4L2 rolling-shutter cameras (the live transport, through the `v4l` crate, behind
//!   feature `v4l`).
//! - [`pixels`]: camera pixel formats (Bayer, YUYV, MJPEG, GREY) converted to stored frames.
//! - [`rng`]: the seeded generator (SplitMix64) that the workspace's seeded draws share.
//!
//! Timestamps are integer microseconds (`i64`) everywhere in this crate. This crate depends on no
//! other evshutter crate.
//!
//! Writing an EVT 3.0 `.raw` file (which Metavision/OpenEB opens) and decoding it back, chunk by
//! chunk as a long recording would be read:
//!
//! ```
//! use evshutter_rig::formats::file::{EventReader, EventWriter, OpenOptions};
//! use evshutter_rig::formats::EventFormat;
//! use evshutter_rig::{EventBuffer, Geometry};
//!
//! let dir = tempfile::tempdir()?;
//! let path = dir.path().join("events.raw");
//! let mut events = EventBuffer::new();
//! for i in 0..1000u16 {
//!     events.push(i % 1280, i % 720, 10_000 + 3 * i as i64, i % 2 == 0);
//! }
//! let geometry = Geometry::new(1280, 720);
//! let mut writer = EventWriter::create(&path, EventFormat::Evt3, Some(geometry), None)?;
//! writer.write(events.as_slice(), &[])?;
//! writer.finish()?;
//!
//! let mut reader = EventReader::open(&path, &OpenOptions::default())?;
//! assert_eq!(reader.geometry(), Some(geometry));
//! let (mut chunk, mut triggers, mut read) = (EventBuffer::new(), Vec::new(), EventBuffer::new());
//! while reader.read_chunk(&mut chunk, &mut triggers)? {
//!     read.extend_from_slice(chunk.as_slice());
//!     chunk.clear();
//! }
//! assert_eq!(read.t, events.t);
//! assert_eq!((read.x[999], read.y[999]), (999, 279));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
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
#[cfg(test)]
mod test_support;
#[cfg(unix)]
pub mod v4l2;

pub use events::{EventBuffer, Geometry, TriggerEvent};
