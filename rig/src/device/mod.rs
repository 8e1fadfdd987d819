//! Device traits: the seams between real cameras (and mocks) and everything that records.
//!
//! The house split has three rooms. The *transport* (a USB bulk ring over nusb, an Aravis
//! stream) moves buffers and knows nothing of cameras; the *device* (one type per camera model,
//! or a mock) owns its facts and settings and implements one of the traits here; the *decoder*
//! ([`crate::formats`]) turns bytes into events, separate from the device so the same code reads
//! files, cameras and tests. [`EventStream`] joins a device and a decoder.
//!
//! - [`EventCamera`]: configure, start/stop ([`Acquisition`]), raw packets with host arrival
//!   time ([`RawPacket`]), counters ([`PacketStats`]).
//! - [`FrameCamera`]: exposure, frame rate, pixel format ([`FrameSettings`]), frames lent from a
//!   buffer pool ([`Frame`], [`BufferPool`]), counters ([`FrameStats`]).
//! - Capabilities, each its own small trait handed out by an accessor: [`TriggerInput`]
//!   (event camera), [`StrobeOutput`] and [`FrameTriggerInput`] (frame camera).
//!
//! Every call that waits takes a timeout and blocks at most that long, which fits both a bulk
//! ring drained by a consumer thread and Aravis's `timeout_pop_buffer`. Errors are one typed
//! enum, [`DeviceError`]; `Timeout` and `Overflow` are recoverable, `Disconnected` is not.
mod buffer;
mod capability;
mod error;
mod event_camera;
mod frame_camera;
mod image;
mod stream;

pub use buffer::{BufferPool, PooledBuffer};
pub use capability::{
    Acquisition, FrameTrigger, FrameTriggerInput, StrobeOutput, StrobeSettings, StrobeSource,
    TriggerChannel, TriggerInput,
};
pub use error::DeviceError;
pub use event_camera::{
    EventCamera, EventCameraInfo, EventSettings, PacketStats, RawPacket, TransferSettings,
};
pub use frame_camera::{Frame, FrameCamera, FrameCameraInfo, FrameInfo, FrameSettings, FrameStats};
pub use image::{Image, ImageError, ImageLayout, ImageView, PixelFormat, UnknownPixelFormat};
pub use stream::{EventStream, PacketEvents, StreamCounts};

/// The host's realtime clock, ns since the Unix epoch: the clock of every `host_ns` field.
pub fn host_now_ns() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as i64)
}
