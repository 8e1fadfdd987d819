//! Which Aravis transports are searched when a camera is opened.
//!
//! Aravis tries its interfaces in the order Fake, USB3Vision, GigEVision. Opening a GigE camera
//! by *name* makes the GigEVision interface broadcast a discovery packet on every network
//! interface; opening it by IP address sends a unicast to that address only. Hermetic code
//! (tests, simulations) switches the network transports off here before opening anything.
use std::ffi::CString;

/// An Aravis interface (transport).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Interface {
    /// The in-process fake camera (`Fake_1`); off by default.
    Fake,
    Usb3Vision,
    /// Discovery broadcasts on every network interface.
    GigEVision,
}

impl Interface {
    fn id(self) -> &'static str {
        match self {
            Self::Fake => "Fake",
            Self::Usb3Vision => "USB3Vision",
            Self::GigEVision => "GigEVision",
        }
    }
}

/// Switches an interface on or off for the whole process.
pub fn set_enabled(interface: Interface, enabled: bool) {
    let id = CString::new(interface.id()).expect("no NUL in interface ids");
    // SAFETY: a NUL-terminated string that outlives the call; Aravis copies what it needs.
    unsafe {
        if enabled {
            aravis_sys::arv_enable_interface(id.as_ptr());
        } else {
            aravis_sys::arv_disable_interface(id.as_ptr());
        }
    }
}

/// Only the in-process Fake camera: no USB enumeration, and above all no GigE discovery.
pub fn fake_only() {
    set_enabled(Interface::GigEVision, false);
    set_enabled(Interface::Usb3Vision, false);
    set_enabled(Interface::Fake, true);
}

/// Only GigE Vision, for opening a simulator or camera by IP address (a unicast; opening by
/// name would broadcast).
pub fn gige_only() {
    set_enabled(Interface::Fake, false);
    set_enabled(Interface::Usb3Vision, false);
    set_enabled(Interface::GigEVision, true);
}

/// Reads a GenICam description file for Fake cameras created from now on (a process-wide
/// setting of Aravis; `None` restores the built-in one).
pub fn set_fake_genicam_file(path: Option<&std::path::Path>) {
    let c = path
        .map(|p| CString::new(p.as_os_str().as_encoded_bytes()).expect("a path without NUL bytes"));
    // SAFETY: NULL or a NUL-terminated string that outlives the call (Aravis copies it).
    unsafe {
        aravis_sys::arv_set_fake_camera_genicam_filename(
            c.as_ref().map_or(std::ptr::null(), |c| c.as_ptr()),
        );
    }
}
