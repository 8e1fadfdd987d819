//! Finding cameras: USB devices with a known VID:PID, identified by their system id and serial
//! (reference notes §1). Identification only reads, so listing never disturbs a camera.
use super::driver::{identify, CameraOptions, Identity, PropheseeCamera};
use super::ids::{known_id, KnownId};
use super::transport::{UsbBackend, UsbDeviceInfo, UsbError};
use crate::device::DeviceError;

/// One camera found on the bus.
#[derive(Clone, Debug)]
pub struct FoundCamera {
    pub usb: UsbDeviceInfo,
    pub known: &'static KnownId,
    /// What it said when asked, or why it could not be asked (busy, no permission).
    pub identity: Result<Identity, String>,
}

impl FoundCamera {
    /// The TZ serial when the camera could be asked, else the USB serial string.
    pub fn serial(&self) -> Option<String> {
        match &self.identity {
            Ok(id) => Some(id.serial_string()),
            Err(_) => self.usb.serial.clone(),
        }
    }
}

/// Cameras found by `backend`, and a note when the platform has no USB to look at.
#[derive(Clone, Debug, Default)]
pub struct CameraList {
    pub cameras: Vec<FoundCamera>,
    pub note: Option<String>,
}

/// Lists the cameras `backend` sees; with `probe`, opens each one to read its system id and
/// serial.
pub fn list_cameras(backend: &dyn UsbBackend, probe: bool) -> Result<CameraList, UsbError> {
    let listing = backend.list()?;
    let mut cameras = Vec::new();
    for usb in listing.devices {
        let Some(known) = known_id(usb.vendor_id, usb.product_id) else {
            continue;
        };
        let identity = if probe {
            backend
                .open(&usb)
                .map_err(|e| format!("cannot open: {e}"))
                .and_then(|mut t| identify(&mut *t, &usb.location()).map_err(|e| e.to_string()))
        } else {
            Err("not asked".to_string())
        };
        cameras.push(FoundCamera {
            usb,
            known,
            identity,
        });
    }
    Ok(CameraList {
        cameras,
        note: listing.note,
    })
}

/// Opens the camera with `serial` (the TZ serial `%08X` or the USB serial string, case
/// insensitive), or the only supported camera when `serial` is `None`.
pub fn open_camera(
    backend: &dyn UsbBackend,
    serial: Option<&str>,
    options: CameraOptions,
) -> Result<PropheseeCamera, DeviceError> {
    let listing = backend.list().map_err(|e| DeviceError::Io {
        device: format!("{} USB", backend.name()),
        error: std::io::Error::other(format!("listing USB devices: {e}")),
    })?;
    let candidates: Vec<UsbDeviceInfo> = listing
        .devices
        .into_iter()
        .filter(|d| known_id(d.vendor_id, d.product_id).is_some_and(|k| k.supported))
        .collect();
    let not_found = |what: String| DeviceError::Io {
        device: format!("{} USB", backend.name()),
        error: std::io::Error::new(std::io::ErrorKind::NotFound, what),
    };
    if candidates.is_empty() {
        let why = listing.note.map(|n| format!(" ({n})")).unwrap_or_default();
        return Err(not_found(format!(
            "no Prophesee camera is connected{why}; `evshutter devices` lists what is seen"
        )));
    }
    let Some(want) = serial else {
        if candidates.len() > 1 {
            return Err(not_found(format!(
                "{} cameras are connected: choose one with usb:SERIAL (`evshutter devices` lists them)",
                candidates.len()
            )));
        }
        let usb = &candidates[0];
        let t = backend
            .open(usb)
            .map_err(|e| super::driver::usb_error(&usb.location(), "opening", e))?;
        return PropheseeCamera::open(t, &usb.location(), options);
    };
    let mut seen = Vec::new();
    for usb in &candidates {
        if usb
            .serial
            .as_deref()
            .is_some_and(|s| s.eq_ignore_ascii_case(want))
        {
            let t = backend
                .open(usb)
                .map_err(|e| super::driver::usb_error(&usb.location(), "opening", e))?;
            return PropheseeCamera::open(t, &usb.location(), options);
        }
        let Ok(mut t) = backend.open(usb) else {
            seen.push(format!("{} (cannot open)", usb.location()));
            continue;
        };
        match identify(&mut *t, &usb.location()) {
            Ok(id) if id.serial_string().eq_ignore_ascii_case(want) => {
                return PropheseeCamera::open(t, &usb.location(), options);
            }
            Ok(id) => seen.push(id.serial_string()),
            Err(e) => seen.push(format!("{} ({e})", usb.location())),
        }
    }
    Err(not_found(format!(
        "no camera with serial {want} (found: {})",
        seen.join(", ")
    )))
}
