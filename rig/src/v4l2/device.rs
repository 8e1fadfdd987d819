//! The live transport: a V4L2 capture device through raw ioctls on an MMAP buffer queue.
//!
//! Single-planar capture only (what UVC and most MIPI bridges expose). Buffers stay mapped for
//! the life of the device; each is lent to the consumer between DQBUF and QBUF, so the camera
//! converts straight from driver memory.
use std::ffi::CString;
use std::io;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd, RawFd};
use std::os::unix::ffi::OsStrExt;
use std::path::Path;
use std::time::Duration;

use super::source::{BufferMeta, BufferSource, NegotiatedFormat};
use super::sys::{self, zeroed};
use crate::device::DeviceError;
use crate::pixels::CameraFormat;

struct Mapping {
    ptr: *mut libc::c_void,
    len: usize,
}

/// An open V4L2 capture device with its buffers mapped and queued.
pub struct V4l2Device {
    fd: OwnedFd,
    name: String,
    format: NegotiatedFormat,
    maps: Vec<Mapping>,
    streaming: bool,
}

// SAFETY: the mappings belong to this device alone and are only touched through `&mut self`.
unsafe impl Send for V4l2Device {}

fn ioctl<T>(fd: RawFd, request: libc::c_ulong, arg: &mut T) -> io::Result<()> {
    loop {
        // SAFETY: `arg` is a live, correctly sized struct for `request` (see sys.rs).
        let r = unsafe { libc::ioctl(fd, request as _, arg as *mut T) };
        if r != -1 {
            return Ok(());
        }
        let e = io::Error::last_os_error();
        if e.kind() != io::ErrorKind::Interrupted {
            return Err(e);
        }
    }
}

fn fourcc_of(format: CameraFormat) -> Option<u32> {
    match format {
        CameraFormat::Yuyv => Some(sys::PIX_FMT_YUYV),
        CameraFormat::Mjpeg => Some(sys::PIX_FMT_MJPEG),
        CameraFormat::Mono8 => Some(sys::PIX_FMT_GREY),
        _ => None,
    }
}

fn fourcc_name(code: u32) -> String {
    code.to_le_bytes().iter().map(|&b| b as char).collect()
}

fn c_str(bytes: &[u8]) -> String {
    let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
    String::from_utf8_lossy(&bytes[..end]).into_owned()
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
        let io_err = |error: io::Error| DeviceError::Io {
            device: name.clone(),
            error,
        };
        let Some(fourcc) = fourcc_of(format) else {
            return Err(DeviceError::invalid_setting(
                &name,
                "pixel_format",
                format,
                "V4L2 capture reads YUYV, MJPEG or GREY",
            ));
        };
        let c_path = CString::new(path.as_os_str().as_bytes()).map_err(|_| {
            DeviceError::invalid_setting(&name, "path", &name, "contains a NUL byte")
        })?;
        // SAFETY: a NUL-terminated path; the returned descriptor is owned below.
        let raw = unsafe {
            libc::open(
                c_path.as_ptr(),
                libc::O_RDWR | libc::O_NONBLOCK | libc::O_CLOEXEC,
            )
        };
        if raw < 0 {
            return Err(io_err(io::Error::last_os_error()));
        }
        // SAFETY: `raw` is a fresh descriptor nobody else owns.
        let fd = unsafe { OwnedFd::from_raw_fd(raw) };

        let mut cap: sys::v4l2_capability = zeroed();
        ioctl(fd.as_raw_fd(), sys::VIDIOC_QUERYCAP, &mut cap).map_err(io_err)?;
        let caps = if cap.capabilities & sys::CAP_DEVICE_CAPS != 0 {
            cap.device_caps
        } else {
            cap.capabilities
        };
        let card = c_str(&cap.card);
        let name = format!("{card} ({})", path.display());
        if caps & sys::CAP_VIDEO_CAPTURE == 0 || caps & sys::CAP_STREAMING == 0 {
            return Err(DeviceError::Unsupported {
                device: name,
                what: "single-planar streaming video capture".into(),
            });
        }

        let mut fmt: sys::v4l2_format = zeroed();
        fmt.type_ = sys::BUF_TYPE_VIDEO_CAPTURE;
        // `pix` is the union member of a VIDEO_CAPTURE format (writing a union field is safe).
        fmt.fmt.pix = sys::v4l2_pix_format {
            width,
            height,
            pixelformat: fourcc,
            field: sys::FIELD_NONE,
            ..zeroed()
        };
        let io_err = |error: io::Error| DeviceError::Io {
            device: name.clone(),
            error,
        };
        ioctl(fd.as_raw_fd(), sys::VIDIOC_S_FMT, &mut fmt).map_err(io_err)?;
        // SAFETY: as above; the driver filled the same member.
        let pix = unsafe { fmt.fmt.pix };
        if pix.pixelformat != fourcc {
            return Err(DeviceError::invalid_setting(
                &name,
                "pixel_format",
                format,
                format!("the driver offers {} instead", fourcc_name(pix.pixelformat)),
            ));
        }
        if (pix.width, pix.height) != (width, height) {
            return Err(DeviceError::invalid_setting(
                &name,
                "size",
                format!("{width}x{height}"),
                format!("the driver offers {}x{} instead", pix.width, pix.height),
            ));
        }
        let negotiated = NegotiatedFormat {
            format,
            width,
            height,
            stride: if format == CameraFormat::Mjpeg {
                0
            } else {
                pix.bytesperline as usize
            },
        };

        let mut req = sys::v4l2_requestbuffers {
            count: buffers.clamp(2, 64) as u32,
            type_: sys::BUF_TYPE_VIDEO_CAPTURE,
            memory: sys::MEMORY_MMAP,
            ..Default::default()
        };
        ioctl(fd.as_raw_fd(), sys::VIDIOC_REQBUFS, &mut req).map_err(io_err)?;
        if req.count < 2 {
            return Err(DeviceError::Unsupported {
                device: name,
                what: format!("capture with {} MMAP buffer(s)", req.count),
            });
        }
        let mut dev = Self {
            fd,
            name,
            format: negotiated,
            maps: Vec::new(),
            streaming: false,
        };
        for index in 0..req.count {
            let mut buf = dev.buffer(index);
            ioctl(dev.fd.as_raw_fd(), sys::VIDIOC_QUERYBUF, &mut buf).map_err(|e| dev.io(e))?;
            // SAFETY: maps the driver's buffer `index` at the offset QUERYBUF gave; the
            // mapping is released in Drop.
            let ptr = unsafe {
                libc::mmap(
                    std::ptr::null_mut(),
                    buf.length as usize,
                    libc::PROT_READ | libc::PROT_WRITE,
                    libc::MAP_SHARED,
                    dev.fd.as_raw_fd(),
                    buf.m.offset as libc::off_t,
                )
            };
            if ptr == libc::MAP_FAILED {
                return Err(dev.io(io::Error::last_os_error()));
            }
            dev.maps.push(Mapping {
                ptr,
                len: buf.length as usize,
            });
        }
        dev.queue_all()?;
        Ok(dev)
    }

    fn io(&self, error: io::Error) -> DeviceError {
        if error.raw_os_error() == Some(libc::ENODEV) {
            DeviceError::Disconnected {
                device: self.name.clone(),
                reason: error.to_string(),
            }
        } else {
            DeviceError::Io {
                device: self.name.clone(),
                error,
            }
        }
    }

    fn buffer(&self, index: u32) -> sys::v4l2_buffer {
        let mut buf: sys::v4l2_buffer = zeroed();
        buf.index = index;
        buf.type_ = sys::BUF_TYPE_VIDEO_CAPTURE;
        buf.memory = sys::MEMORY_MMAP;
        buf
    }

    fn queue_all(&mut self) -> Result<(), DeviceError> {
        for index in 0..self.maps.len() as u32 {
            let mut buf = self.buffer(index);
            ioctl(self.fd.as_raw_fd(), sys::VIDIOC_QBUF, &mut buf).map_err(|e| self.io(e))?;
        }
        Ok(())
    }

    fn set_control(&self, id: u32, value: i32) -> io::Result<i32> {
        let mut c = sys::v4l2_control { id, value };
        ioctl(self.fd.as_raw_fd(), sys::VIDIOC_S_CTRL, &mut c)?;
        let mut c = sys::v4l2_control { id, value: 0 };
        ioctl(self.fd.as_raw_fd(), sys::VIDIOC_G_CTRL, &mut c)?;
        Ok(c.value)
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
        let fd = self.fd.as_raw_fd();
        let mut parm: sys::v4l2_streamparm = zeroed();
        parm.type_ = sys::BUF_TYPE_VIDEO_CAPTURE;
        ioctl(fd, sys::VIDIOC_G_PARM, &mut parm).map_err(|e| self.io(e))?;
        // SAFETY: `capture` is the member for a VIDEO_CAPTURE stream.
        if unsafe { parm.parm.capture.capability } & sys::CAP_TIMEPERFRAME == 0 {
            return Err(DeviceError::Unsupported {
                device: self.name.clone(),
                what: "setting the frame rate (no V4L2_CAP_TIMEPERFRAME)".into(),
            });
        }
        // SAFETY: as above.
        let mut capture = unsafe { parm.parm.capture };
        capture.timeperframe = sys::v4l2_fract {
            numerator: 1000,
            denominator: (frame_rate_hz * 1000.0).round().max(1.0) as u32,
        };
        parm.parm.capture = capture;
        ioctl(fd, sys::VIDIOC_S_PARM, &mut parm).map_err(|e| {
            DeviceError::invalid_setting(&self.name, "frame_rate_hz", frame_rate_hz, e.to_string())
        })?;
        // SAFETY: as above.
        let tpf = unsafe { parm.parm.capture.timeperframe };
        let rate = if tpf.numerator == 0 {
            frame_rate_hz
        } else {
            f64::from(tpf.denominator) / f64::from(tpf.numerator)
        };
        self.set_control(sys::CID_EXPOSURE_AUTO, sys::EXPOSURE_MANUAL)
            .map_err(|e| {
                DeviceError::invalid_setting(
                    &self.name,
                    "exposure_us",
                    exposure_us,
                    format!("switching auto exposure off (V4L2_CID_EXPOSURE_AUTO): {e}"),
                )
            })?;
        let units = (exposure_us / 100.0).round().max(1.0) as i32;
        let got = self
            .set_control(sys::CID_EXPOSURE_ABSOLUTE, units)
            .map_err(|e| {
                DeviceError::invalid_setting(
                    &self.name,
                    "exposure_us",
                    exposure_us,
                    format!("V4L2_CID_EXPOSURE_ABSOLUTE (100 µs units): {e}"),
                )
            })?;
        Ok((f64::from(got) * 100.0, rate))
    }

    fn start(&mut self) -> Result<(), DeviceError> {
        let mut t = sys::BUF_TYPE_VIDEO_CAPTURE as i32;
        ioctl(self.fd.as_raw_fd(), sys::VIDIOC_STREAMON, &mut t).map_err(|e| self.io(e))?;
        self.streaming = true;
        Ok(())
    }

    /// STREAMOFF returns every buffer to the application; they are queued again at once so a
    /// later start finds them ready.
    fn stop(&mut self) -> Result<(), DeviceError> {
        if !self.streaming {
            return Ok(());
        }
        let mut t = sys::BUF_TYPE_VIDEO_CAPTURE as i32;
        ioctl(self.fd.as_raw_fd(), sys::VIDIOC_STREAMOFF, &mut t).map_err(|e| self.io(e))?;
        self.streaming = false;
        self.queue_all()
    }

    fn next_buffer(
        &mut self,
        timeout: Duration,
        consume: &mut dyn FnMut(&BufferMeta, &[u8]),
    ) -> Result<(), DeviceError> {
        let timeout_err = || DeviceError::Timeout {
            device: self.name.clone(),
            waited: timeout,
        };
        let mut pfd = libc::pollfd {
            fd: self.fd.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        let ms = timeout.as_millis().min(i32::MAX as u128) as i32;
        // SAFETY: one pollfd we own.
        let r = unsafe { libc::poll(&mut pfd, 1, ms) };
        if r == 0 {
            return Err(timeout_err());
        }
        if r < 0 {
            let e = io::Error::last_os_error();
            return if e.kind() == io::ErrorKind::Interrupted {
                Err(timeout_err())
            } else {
                Err(self.io(e))
            };
        }
        let mut buf = self.buffer(0);
        if let Err(e) = ioctl(self.fd.as_raw_fd(), sys::VIDIOC_DQBUF, &mut buf) {
            return if e.kind() == io::ErrorKind::WouldBlock {
                Err(timeout_err())
            } else {
                Err(self.io(e))
            };
        }
        let map = &self.maps[buf.index as usize];
        let used = (buf.bytesused as usize).min(map.len);
        // SAFETY: the driver has handed buffer `index` to us until QBUF; the mapping is `len`
        // bytes long and `used` ≤ `len`.
        let bytes = unsafe { std::slice::from_raw_parts(map.ptr as *const u8, used) };
        let meta = BufferMeta {
            sequence: buf.sequence,
            timestamp_us: buf.timestamp.tv_sec * 1_000_000 + buf.timestamp.tv_usec,
            flags: buf.flags,
        };
        consume(&meta, bytes);
        let mut back = self.buffer(buf.index);
        ioctl(self.fd.as_raw_fd(), sys::VIDIOC_QBUF, &mut back).map_err(|e| self.io(e))
    }
}

impl Drop for V4l2Device {
    fn drop(&mut self) {
        let fd = self.fd.as_raw_fd();
        if self.streaming {
            let mut t = sys::BUF_TYPE_VIDEO_CAPTURE as i32;
            let _ = ioctl(fd, sys::VIDIOC_STREAMOFF, &mut t);
        }
        for m in &self.maps {
            // SAFETY: unmaps exactly what `open` mapped.
            unsafe { libc::munmap(m.ptr, m.len) };
        }
        let mut req = sys::v4l2_requestbuffers {
            count: 0,
            type_: sys::BUF_TYPE_VIDEO_CAPTURE,
            memory: sys::MEMORY_MMAP,
            ..Default::default()
        };
        let _ = ioctl(fd, sys::VIDIOC_REQBUFS, &mut req);
    }
}

#[cfg(test)]
mod tests {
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
        assert!(e.to_string().contains("/dev/null"), "{e}");
    }
}
