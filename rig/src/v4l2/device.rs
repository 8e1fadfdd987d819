//! The live transport: a V4L2 capture device on an MMAP buffer queue, through the `v4l` crate
//! (its `Device`, format, parameter and control calls, and its `MmapStream`).
//!
//! Single-planar capture only (what UVC and most MIPI bridges expose, and all the crate
//! supports). Buffers stay mapped while the device streams; the one `consume` reads is handed
//! back to the driver at the next call (the stream requeues it before it dequeues the next).
//!
//! Three things the crate does not do the way a recorder needs, and how they are handled here:
//! - `MmapStream::next` requeues the buffer it lent last time *before* it waits, and when the
//!   wait then times out it still counts that buffer as lent, so the next call queues it twice
//!   and fails for good. A timeout is routine here (the recorder polls every 100 ms), so
//!   [`V4l2Device::next_buffer`] waits with `poll` itself and calls `next` only once a buffer is
//!   ready; `start` queues every buffer but the one a fresh stream counts as lent (index 0),
//!   which `next` queues before its first dequeue. Should a dequeue still fail after the wait
//!   (a spurious wakeup, a signal), one buffer is taken back before the next read to make the
//!   stream's count true again; that frame is dropped and shows as a gap in the sequence
//!   numbers, which the camera counts as lost.
//! - `Device::query_caps` panics on a card name that is not UTF-8 (a USB product string cut at
//!   31 bytes can split a character), so QUERYCAP goes through the crate's raw `ioctl` with its
//!   generated `v4l2_capability`; so does QUERYBUF, to count the buffers the driver granted
//!   (the stream does not say).
//! - `Device::with_path` opens without `O_CLOEXEC`; the flag is set right after.
//!
//! Holding buffer 0 back must not leave a driver with fewer queued buffers than it needs to
//! start streaming (vb2's `min_buffers_needed`; it would never deliver a frame), so `open`
//! first asks for one buffer, takes what the driver grants as its least count, and asks for at
//! least one more than that.
//!
//! Left to the crate: `set_format` panics on a colorspace, field or transfer value it does not
//! know (of the kernel's, only the deprecated `V4L2_COLORSPACE_BT878`), and dropping a stream
//! panics when REQBUFS(0) fails with anything but ENODEV (vb2 does not fail it).
use std::io;
use std::path::Path;
use std::time::{Duration, Instant};

use v4l::buffer::Type;
use v4l::capability::Flags as CapFlags;
use v4l::control::{Control, Value};
use v4l::format::FieldOrder;
use v4l::io::traits::{CaptureStream, Stream};
use v4l::parameters::Capabilities as ParamCaps;
use v4l::prelude::{Device, MmapStream};
use v4l::v4l_sys;
use v4l::video::capture::Parameters;
use v4l::video::Capture;
use v4l::{Format, FourCC, Fraction, Memory};

use super::source::{BufferMeta, BufferSource, NegotiatedFormat};
use crate::device::DeviceError;
use crate::pixels::CameraFormat;

/// An open V4L2 capture device with its buffers mapped.
pub struct V4l2Device {
    device: Device,
    name: String,
    format: NegotiatedFormat,
    /// Buffers to ask REQBUFS for: at least one more than the driver needs queued to start.
    request: u32,
    /// What REQBUFS(1) granted: the driver's least count (it starts once that many are queued).
    floor: u32,
    /// The buffer queue: made at open and again at each start after a stop.
    stream: Option<MmapStream<'static>>,
    /// Buffers in `stream`.
    count: u32,
    /// The stream counts a buffer as lent that is queued: take one back before the next read.
    resync: bool,
    streaming: bool,
}

/// `CameraFormat` → the V4L2 pixel format asked for.
fn fourcc_of(format: CameraFormat) -> Option<FourCC> {
    match format {
        CameraFormat::Yuyv => Some(FourCC::new(b"YUYV")),
        CameraFormat::Mjpeg => Some(FourCC::new(b"MJPG")),
        CameraFormat::Mono8 => Some(FourCC::new(b"GREY")),
        _ => None,
    }
}

/// A FourCC as four characters, whatever its bytes.
fn fourcc_name(code: FourCC) -> String {
    code.repr.iter().map(|&b| b as char).collect()
}

/// A NUL-terminated name from the driver, read lossily (it may not be UTF-8).
fn c_str(bytes: &[u8]) -> String {
    let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
    String::from_utf8_lossy(&bytes[..end]).into_owned()
}

/// The capabilities of the opened node: `device_caps` where the driver fills it.
fn node_caps(cap: &v4l_sys::v4l2_capability) -> CapFlags {
    let all = CapFlags::from(cap.capabilities);
    CapFlags::from(if all.contains(CapFlags::DEVICE_CAPS) {
        cap.device_caps
    } else {
        cap.capabilities
    })
}

/// A buffer timestamp in µs; saturating, so a nonsense stamp from a driver cannot overflow.
fn timestamp_us(sec: i64, usec: i64) -> i64 {
    sec.saturating_mul(1_000_000).saturating_add(usec)
}

/// Milliseconds for `poll`, rounded down and clamped to its `int`.
fn poll_ms(d: Duration) -> i32 {
    d.as_millis().min(i32::MAX as u128) as i32
}

/// An error from waiting for or dequeuing a buffer that leaves the queue able to go on.
fn is_transient(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        io::ErrorKind::TimedOut | io::ErrorKind::WouldBlock | io::ErrorKind::Interrupted
    )
}

fn io_error(name: &str, error: io::Error) -> DeviceError {
    if error.raw_os_error() == Some(libc::ENODEV) {
        DeviceError::Disconnected {
            device: name.to_string(),
            reason: error.to_string(),
        }
    } else {
        DeviceError::Io {
            device: name.to_string(),
            error,
        }
    }
}

/// VIDIOC_QUERYCAP through the crate's binding (see the module notes for why not `query_caps`).
fn query_caps(device: &Device) -> io::Result<v4l_sys::v4l2_capability> {
    // SAFETY: v4l2_capability is a plain C struct of integers and byte arrays.
    let mut cap: v4l_sys::v4l2_capability = unsafe { std::mem::zeroed() };
    // SAFETY: QUERYCAP writes one v4l2_capability, the struct its request number encodes.
    unsafe {
        v4l::v4l2::ioctl(
            device.handle().fd(),
            v4l::v4l2::vidioc::VIDIOC_QUERYCAP,
            &mut cap as *mut v4l_sys::v4l2_capability as *mut std::os::raw::c_void,
        )?;
    }
    Ok(cap)
}

/// How many MMAP capture buffers the driver has allocated: QUERYBUF answers EINVAL past the
/// last one.
fn buffer_count(device: &Device) -> io::Result<u32> {
    for index in 0..1024 {
        // SAFETY: v4l2_buffer is a plain C struct (integers, a timeval and unions of them).
        let mut buf: v4l_sys::v4l2_buffer = unsafe { std::mem::zeroed() };
        buf.index = index;
        buf.type_ = Type::VideoCapture as u32;
        buf.memory = Memory::Mmap as u32;
        // SAFETY: QUERYBUF reads and writes one single-planar v4l2_buffer.
        let r = unsafe {
            v4l::v4l2::ioctl(
                device.handle().fd(),
                v4l::v4l2::vidioc::VIDIOC_QUERYBUF,
                &mut buf as *mut v4l_sys::v4l2_buffer as *mut std::os::raw::c_void,
            )
        };
        match r {
            Ok(()) => {}
            Err(e) if e.raw_os_error() == Some(libc::EINVAL) => return Ok(index),
            Err(e) => return Err(e),
        }
    }
    Ok(1024)
}

/// A new MMAP queue of `count` buffers and how many the driver granted.
fn new_stream(device: &Device, count: u32) -> io::Result<(MmapStream<'static>, u32)> {
    let stream = MmapStream::with_buffers(device, Type::VideoCapture, count)?;
    let granted = buffer_count(device)?;
    Ok((stream, granted))
}

/// Stops `stream` and unmaps its buffers. The stream's Drop repeats STREAMOFF and panics on
/// any error but ENODEV, so after another error it is leaked (mappings and descriptor stay
/// until the process exits) rather than dropped.
fn release(mut stream: MmapStream<'static>) -> io::Result<()> {
    match Stream::stop(&mut stream) {
        Ok(()) => Ok(()),
        Err(e) => {
            if e.raw_os_error() != Some(libc::ENODEV) {
                std::mem::forget(stream);
            }
            Err(e)
        }
    }
}

impl V4l2Device {
    /// Opens `path`, asks for `format` at `width`×`height` and maps `buffers` buffers. A driver
    /// that offers another format or size is an error naming what it offered.
    pub fn open(
        path: &Path,
        format: CameraFormat,
        width: u32,
        height: u32,
        buffers: usize,
    ) -> Result<Self, DeviceError> {
        let name = path.display().to_string();
        let Some(fourcc) = fourcc_of(format) else {
            return Err(DeviceError::invalid_setting(
                &name,
                "pixel_format",
                format,
                "V4L2 capture reads YUYV, MJPEG or GREY",
            ));
        };
        // The crate turns the path into a C string with `unwrap`: refuse a NUL byte first.
        if path.to_string_lossy().contains('\0') {
            return Err(DeviceError::invalid_setting(
                &name,
                "path",
                &name,
                "contains a NUL byte",
            ));
        }
        let device = Device::with_path(path).map_err(|e| io_error(&name, e))?;
        let fd = device.handle().fd();
        // SAFETY: sets a descriptor flag on a descriptor the device owns.
        if unsafe { libc::fcntl(fd, libc::F_SETFD, libc::FD_CLOEXEC) } == -1 {
            return Err(io_error(&name, io::Error::last_os_error()));
        }

        let cap = query_caps(&device).map_err(|e| io_error(&name, e))?;
        let name = format!("{} ({})", c_str(&cap.card), path.display());
        let caps = node_caps(&cap);
        if !caps.contains(CapFlags::VIDEO_CAPTURE | CapFlags::STREAMING) {
            return Err(DeviceError::Unsupported {
                device: name,
                what: "single-planar streaming video capture".into(),
            });
        }

        let want = Format {
            field_order: FieldOrder::Progressive,
            ..Format::new(width, height, fourcc)
        };
        let got = device.set_format(&want).map_err(|e| io_error(&name, e))?;
        if got.fourcc != fourcc {
            return Err(DeviceError::invalid_setting(
                &name,
                "pixel_format",
                format,
                format!("the driver offers {} instead", fourcc_name(got.fourcc)),
            ));
        }
        if (got.width, got.height) != (width, height) {
            return Err(DeviceError::invalid_setting(
                &name,
                "size",
                format!("{width}x{height}"),
                format!("the driver offers {}x{} instead", got.width, got.height),
            ));
        }
        let negotiated = NegotiatedFormat {
            format,
            width,
            height,
            stride: if format == CameraFormat::Mjpeg {
                0
            } else {
                got.stride as usize
            },
        };

        // The driver's least buffer count, so that holding one back at start (see the module
        // notes) never leaves it with fewer queued than it needs to start streaming.
        let (probe, floor) = new_stream(&device, 1).map_err(|e| io_error(&name, e))?;
        release(probe).map_err(|e| io_error(&name, e))?;
        let request = (buffers.clamp(2, 64) as u32).max(floor + 1);
        let (stream, count) = new_stream(&device, request).map_err(|e| io_error(&name, e))?;
        if count < 2 {
            return Err(DeviceError::Unsupported {
                device: name,
                what: format!("capture with {count} MMAP buffer(s)"),
            });
        }
        Ok(Self {
            device,
            name,
            format: negotiated,
            request,
            floor,
            stream: Some(stream),
            count,
            resync: false,
            streaming: false,
        })
    }

    fn io(&self, error: io::Error) -> DeviceError {
        io_error(&self.name, error)
    }

    /// Sets an integer control and reads back what the driver made of it.
    fn set_control(&self, id: u32, value: i64) -> io::Result<i64> {
        self.device.set_control(Control {
            id,
            value: Value::Integer(value),
        })?;
        match self.device.control(id)?.value {
            Value::Integer(v) => Ok(v),
            other => Err(io::Error::new(
                io::ErrorKind::InvalidData,
                format!("reads back as {other:?}, not an integer"),
            )),
        }
    }

    /// Waits until a buffer is ready to dequeue or `deadline` passes.
    fn wait(&self, deadline: Instant, timeout: Duration) -> Result<(), DeviceError> {
        let timeout_err = || DeviceError::Timeout {
            device: self.name.clone(),
            waited: timeout,
        };
        let left = deadline.saturating_duration_since(Instant::now());
        match self.device.handle().poll(libc::POLLIN, poll_ms(left)) {
            Ok(0) => Err(timeout_err()),
            Ok(_) => Ok(()),
            Err(e) if e.kind() == io::ErrorKind::Interrupted => Err(timeout_err()),
            Err(e) => Err(self.io(e)),
        }
    }
}

impl BufferSource for V4l2Device {
    fn name(&self) -> &str {
        &self.name
    }

    fn format(&self) -> NegotiatedFormat {
        self.format
    }

    /// Exposure through `V4L2_CID_EXPOSURE_ABSOLUTE` (units of 100 µs, auto exposure off), the
    /// rate through the capture `timeperframe`.
    fn configure(
        &mut self,
        exposure_us: f64,
        frame_rate_hz: f64,
    ) -> Result<(f64, f64), DeviceError> {
        let params = self.device.params().map_err(|e| self.io(e))?;
        if !params.capabilities.contains(ParamCaps::TIME_PER_FRAME) {
            return Err(DeviceError::Unsupported {
                device: self.name.clone(),
                what: "setting the frame rate (no V4L2_CAP_TIMEPERFRAME)".into(),
            });
        }
        let want = Parameters {
            interval: Fraction::new(1000, (frame_rate_hz * 1000.0).round().max(1.0) as u32),
            ..params
        };
        let got = self.device.set_params(&want).map_err(|e| {
            DeviceError::invalid_setting(&self.name, "frame_rate_hz", frame_rate_hz, e.to_string())
        })?;
        let rate = if got.interval.numerator == 0 {
            frame_rate_hz
        } else {
            f64::from(got.interval.denominator) / f64::from(got.interval.numerator)
        };
        self.set_control(
            v4l_sys::V4L2_CID_EXPOSURE_AUTO,
            i64::from(v4l_sys::v4l2_exposure_auto_type_V4L2_EXPOSURE_MANUAL),
        )
        .map_err(|e| {
            DeviceError::invalid_setting(
                &self.name,
                "exposure_us",
                exposure_us,
                format!("switching auto exposure off (V4L2_CID_EXPOSURE_AUTO): {e}"),
            )
        })?;
        let units = (exposure_us / 100.0).round().max(1.0) as i64;
        let got = self
            .set_control(v4l_sys::V4L2_CID_EXPOSURE_ABSOLUTE, units)
            .map_err(|e| {
                DeviceError::invalid_setting(
                    &self.name,
                    "exposure_us",
                    exposure_us,
                    format!("V4L2_CID_EXPOSURE_ABSOLUTE (100 µs units): {e}"),
                )
            })?;
        Ok((got as f64 * 100.0, rate))
    }

    /// Queues the buffers and starts streaming. A fresh stream counts buffer 0 as lent, so it
    /// stays back and the first read queues it; a driver whose least count leaves no room for
    /// that (it would not start) gets all of them, and the first read drops one frame to resync.
    fn start(&mut self) -> Result<(), DeviceError> {
        if self.streaming {
            return Ok(());
        }
        let (mut stream, count) = match self.stream.take() {
            Some(stream) => (stream, self.count),
            None => new_stream(&self.device, self.request).map_err(|e| self.io(e))?,
        };
        let hold_back = count > self.floor;
        for index in usize::from(hold_back)..count as usize {
            CaptureStream::queue(&mut stream, index).map_err(|e| self.io(e))?;
        }
        Stream::start(&mut stream).map_err(|e| self.io(e))?;
        self.stream = Some(stream);
        self.count = count;
        self.resync = !hold_back;
        self.streaming = true;
        Ok(())
    }

    /// STREAMOFF, then the buffers are released; a later start maps new ones.
    fn stop(&mut self) -> Result<(), DeviceError> {
        if !self.streaming {
            return Ok(());
        }
        self.streaming = false;
        self.resync = false;
        match self.stream.take() {
            Some(stream) => release(stream).map_err(|e| self.io(e)),
            None => Ok(()),
        }
    }

    fn next_buffer(
        &mut self,
        timeout: Duration,
        consume: &mut dyn FnMut(&BufferMeta, &[u8]),
    ) -> Result<(), DeviceError> {
        let deadline = Instant::now() + timeout;
        let timeout_err = |name: &str| DeviceError::Timeout {
            device: name.to_string(),
            waited: timeout,
        };
        let stopped = |name: &str| DeviceError::InvalidState {
            device: name.to_string(),
            action: "read buffers",
            state: "stopped",
        };
        if !self.streaming {
            return Err(stopped(&self.name));
        }
        if self.resync {
            self.wait(deadline, timeout)?;
            let Some(stream) = self.stream.as_mut() else {
                return Err(stopped(&self.name));
            };
            stream.set_timeout(Duration::from_millis(1));
            match CaptureStream::dequeue(stream) {
                // That buffer goes back to the driver unread at the `next` below.
                Ok(_) => self.resync = false,
                Err(e) if is_transient(&e) => return Err(timeout_err(&self.name)),
                Err(e) => return Err(io_error(&self.name, e)),
            }
        }
        self.wait(deadline, timeout)?;
        let Some(stream) = self.stream.as_mut() else {
            return Err(stopped(&self.name));
        };
        // A buffer is ready, so the stream's own wait returns at once; this bounds it anyway.
        let left = deadline.saturating_duration_since(Instant::now());
        stream.set_timeout(left.clamp(Duration::from_millis(1), Duration::from_secs(3600)));
        match CaptureStream::next(stream) {
            Ok((bytes, meta)) => {
                let used = (meta.bytesused as usize).min(bytes.len());
                // time_t is i64 here but i32 on 32-bit targets.
                #[allow(clippy::useless_conversion)]
                let (sec, usec) = (
                    i64::from(meta.timestamp.sec),
                    i64::from(meta.timestamp.usec),
                );
                let meta = BufferMeta {
                    sequence: meta.sequence,
                    timestamp_us: timestamp_us(sec, usec),
                    flags: meta.flags.bits(),
                };
                consume(&meta, &bytes[..used]);
                Ok(())
            }
            // The lent buffer was requeued before the wait failed: the stream still counts it
            // as lent.
            Err(e) if is_transient(&e) => {
                self.resync = true;
                Err(timeout_err(&self.name))
            }
            Err(e) => Err(io_error(&self.name, e)),
        }
    }
}

impl Drop for V4l2Device {
    fn drop(&mut self) {
        if let Some(stream) = self.stream.take() {
            let _ = release(stream);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::timestamps;
    use super::*;

    #[test]
    fn opening_a_missing_node_names_it() {
        let e = V4l2Device::open(
            Path::new("/dev/video-none-here"),
            CameraFormat::Yuyv,
            640,
            480,
            4,
        )
        .err()
        .unwrap();
        assert!(e.to_string().starts_with("/dev/video-none-here: "), "{e}");
        assert!(
            matches!(&e, DeviceError::Io { error, .. } if error.kind() == io::ErrorKind::NotFound),
            "{e:?}"
        );
        let e = V4l2Device::open(Path::new("/dev/null"), CameraFormat::Rgb8, 640, 480, 4)
            .err()
            .unwrap();
        assert!(
            e.to_string()
                .contains("V4L2 capture reads YUYV, MJPEG or GREY"),
            "{e}"
        );
        // Not a V4L2 device at all: QUERYCAP fails with ENOTTY.
        let e = V4l2Device::open(Path::new("/dev/null"), CameraFormat::Yuyv, 640, 480, 4)
            .err()
            .unwrap();
        assert!(e.to_string().starts_with("/dev/null: "), "{e}");
        match &e {
            DeviceError::Io { error, .. } => assert_eq!(error.raw_os_error(), Some(libc::ENOTTY)),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn a_path_with_a_nul_byte_is_refused_before_the_crate_sees_it() {
        use std::os::unix::ffi::OsStrExt;
        let path = Path::new(std::ffi::OsStr::from_bytes(b"/dev/video\0x"));
        let e = V4l2Device::open(path, CameraFormat::Yuyv, 640, 480, 4)
            .err()
            .unwrap();
        assert!(e.to_string().contains("setting `path`"), "{e}");
        assert!(e.to_string().contains("contains a NUL byte"), "{e}");
    }

    #[test]
    fn driver_strings_and_stamps_never_panic() {
        // A card name cut inside a UTF-8 character ("é" is C3 A9), then NUL padding.
        assert_eq!(c_str(b"Cam\xc3\0\0\0"), "Cam\u{fffd}");
        assert_eq!(c_str(b"no terminator"), "no terminator");
        assert_eq!(fourcc_name(FourCC::new(b"MJPG")), "MJPG");
        assert_eq!(
            fourcc_name(FourCC::new(&[0x59, 0, 0xff, b'V'])),
            "Y\0\u{ff}V"
        );
        assert_eq!(timestamp_us(12, 345_678), 12_345_678);
        assert_eq!(timestamp_us(i64::MAX / 2, 1), i64::MAX);
        assert_eq!(poll_ms(Duration::from_secs(u64::MAX)), i32::MAX);
        assert_eq!(poll_ms(Duration::from_micros(2_500)), 2);
    }

    #[test]
    fn the_node_caps_come_from_device_caps_where_the_driver_fills_them() {
        // SAFETY: plain C struct of integers and byte arrays.
        let mut cap: v4l_sys::v4l2_capability = unsafe { std::mem::zeroed() };
        cap.capabilities = v4l_sys::V4L2_CAP_VIDEO_CAPTURE | v4l_sys::V4L2_CAP_STREAMING;
        assert!(node_caps(&cap).contains(CapFlags::VIDEO_CAPTURE | CapFlags::STREAMING));
        // With DEVICE_CAPS set, only device_caps describes this node (here: an output node).
        cap.capabilities |= v4l_sys::V4L2_CAP_DEVICE_CAPS;
        cap.device_caps = v4l_sys::V4L2_CAP_VIDEO_OUTPUT | v4l_sys::V4L2_CAP_STREAMING;
        assert!(!node_caps(&cap).contains(CapFlags::VIDEO_CAPTURE));
    }

    /// timestamps.rs declares the buffer flags itself (it is built without this feature);
    /// they must be the kernel's, which the crate's bindings are generated from.
    #[test]
    fn buffer_flags_match_the_kernel_headers() {
        assert_eq!(
            timestamps::TIMESTAMP_MASK,
            v4l_sys::V4L2_BUF_FLAG_TIMESTAMP_MASK
        );
        assert_eq!(
            timestamps::TIMESTAMP_MONOTONIC,
            v4l_sys::V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC
        );
        assert_eq!(
            timestamps::TIMESTAMP_COPY,
            v4l_sys::V4L2_BUF_FLAG_TIMESTAMP_COPY
        );
        assert_eq!(
            timestamps::TSTAMP_SRC_MASK,
            v4l_sys::V4L2_BUF_FLAG_TSTAMP_SRC_MASK
        );
        assert_eq!(
            timestamps::TSTAMP_SRC_SOE,
            v4l_sys::V4L2_BUF_FLAG_TSTAMP_SRC_SOE
        );
        assert_eq!(timestamps::BUF_FLAG_ERROR, v4l_sys::V4L2_BUF_FLAG_ERROR);
        // The crate keeps these bits when it turns a buffer's flags into its bitflags type.
        let kept = v4l::buffer::Flags::from(0xffff_ffff).bits();
        let used =
            timestamps::TIMESTAMP_MASK | timestamps::TSTAMP_SRC_MASK | timestamps::BUF_FLAG_ERROR;
        assert_eq!(kept & used, used);
    }
}
