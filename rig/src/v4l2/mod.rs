//! V4L2 frame cameras: the rolling-shutter cameras (UVC webcams, MIPI sensors) users correct.
//!
//! Three rooms, as for every device here:
//! - the transport, a [`BufferSource`]: buffers with the driver's metadata (sequence number,
//!   timestamp and its flags). The live one is `V4l2Device` (feature `v4l`: an MMAP queue
//!   through the `v4l` crate, whose build needs libclang); [`RecordedBuffers`] replays recorded
//!   buffers, which is how the format conversion and timestamp paths are tested on machines
//!   without `/dev/video*`;
//! - the camera, [`V4l2Camera`]: implements [`crate::device::FrameCamera`] over any source —
//!   conversion into pool buffers ([`crate::pixels`]), frame ids from sequence numbers (gaps are
//!   lost frames), and each frame's row-0 exposure start from its timestamp ([`timestamps`]);
//! - the pixel conversions, plain functions in [`crate::pixels`].
//!
//! Only the live transport needs the `v4l` feature; everything else is always built and tested.
mod camera;
mod replay;
mod source;
pub mod timestamps;

#[cfg(all(feature = "v4l", target_os = "linux"))]
mod device;

pub use camera::{V4l2Camera, V4l2Config};
pub use replay::RecordedBuffers;
pub use source::{BufferMeta, BufferSource, NegotiatedFormat};

#[cfg(all(feature = "v4l", target_os = "linux"))]
pub use device::V4l2Device;

#[cfg(test)]
mod tests;
