//! The Aravis library the process runs against (not the one it was built for: Debian 12
//! ships 0.8.26, and a newer library may be installed beside it).
//!
//! USB3 Vision's asynchronous transfer mode became Aravis's default in 0.8.28 ("usb3vision:
//! make async libusb default", with "don't wait forever for USB transfer completion" and the
//! CPU-use fix of the stream thread in the same release). Before it, the async thread
//! busy-spins when no buffer is free (Aravis issue #652) and stopping a stream can hang, so
//! the backend asks for async transfers only from 0.8.28 on and leaves older libraries in
//! their (synchronous) default.
use std::fmt;

/// A library version, `major.minor.micro`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct AravisVersion {
    pub major: u32,
    pub minor: u32,
    pub micro: u32,
}

impl fmt::Display for AravisVersion {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}.{}.{}", self.major, self.minor, self.micro)
    }
}

/// The first release whose asynchronous USB mode is safe to use.
pub const ASYNC_USB_SINCE: AravisVersion = AravisVersion {
    major: 0,
    minor: 8,
    micro: 28,
};

/// Whether the USB3 Vision async mode may be asked for on `version`.
pub fn async_usb_is_safe(version: AravisVersion) -> bool {
    version >= ASYNC_USB_SINCE
}

extern "C" {
    // libaravis (arvmisc.c): the version of the library loaded at run time.
    fn arv_get_major_version() -> u32;
    fn arv_get_minor_version() -> u32;
    fn arv_get_micro_version() -> u32;
}

/// The version of the libaravis loaded in this process.
pub fn runtime_version() -> AravisVersion {
    // SAFETY: the three functions take no arguments and return constants of the library.
    unsafe {
        AravisVersion {
            major: arv_get_major_version(),
            minor: arv_get_minor_version(),
            micro: arv_get_micro_version(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(major: u32, minor: u32, micro: u32) -> AravisVersion {
        AravisVersion {
            major,
            minor,
            micro,
        }
    }

    #[test]
    fn async_usb_only_from_0_8_28() {
        assert!(!async_usb_is_safe(v(0, 8, 26)), "Debian 12's Aravis");
        assert!(!async_usb_is_safe(v(0, 8, 27)));
        assert!(async_usb_is_safe(v(0, 8, 28)));
        assert!(async_usb_is_safe(v(0, 9, 0)));
        assert!(!async_usb_is_safe(v(0, 6, 40)));
        // What this machine has installed (pkg-config says 0.8.26 on Debian 12).
        let here = runtime_version();
        assert_eq!(here.major, 0, "{here}");
        assert_eq!(here.minor, 8, "{here}");
    }
}
