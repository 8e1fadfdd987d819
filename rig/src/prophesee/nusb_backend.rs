//! The default USB backend: nusb (pure Rust; on Linux it talks to usbfs directly, so no
//! libusb is needed on the machine).
use std::time::Duration;

use nusb::transfer::{Buffer, Bulk, ControlIn, ControlType, In, Out, Recipient, TransferError};
use nusb::{Endpoint, Interface, MaybeFuture};

use super::ids::{
    ALT_SETTING_MIN_BCD, EP_ANSWER_IN, EP_COMMAND_OUT, INTERFACE_CLASS, INTERFACE_SUBCLASS,
};
use super::transport::{
    BulkInQueue, Completion, LinkSpeed, Listing, UsbBackend, UsbDeviceInfo, UsbError, UsbTransport,
    VendorRequest,
};

/// nusb as a [`UsbBackend`].
#[derive(Clone, Copy, Debug, Default)]
pub struct NusbBackend;

fn error(e: nusb::Error) -> UsbError {
    match e.kind() {
        nusb::ErrorKind::Disconnected => UsbError::Disconnected,
        nusb::ErrorKind::Busy => UsbError::Busy,
        nusb::ErrorKind::PermissionDenied => UsbError::PermissionDenied,
        nusb::ErrorKind::NotFound => UsbError::NotFound(e.to_string()),
        _ => UsbError::Other(e.to_string()),
    }
}

/// `Cancelled` is what nusb reports for a blocking transfer that timed out.
fn transfer_error(e: TransferError, cancelled: UsbError) -> UsbError {
    match e {
        TransferError::Cancelled => cancelled,
        TransferError::Stall => UsbError::Stall,
        TransferError::Disconnected => UsbError::Disconnected,
        other => UsbError::Other(other.to_string()),
    }
}

fn speed(s: nusb::Speed) -> Option<LinkSpeed> {
    Some(match s {
        nusb::Speed::Low => LinkSpeed::Low,
        nusb::Speed::Full => LinkSpeed::Full,
        nusb::Speed::High => LinkSpeed::High,
        nusb::Speed::Super => LinkSpeed::Super,
        nusb::Speed::SuperPlus => LinkSpeed::SuperPlus,
        _ => return None,
    })
}

fn describe(d: &nusb::DeviceInfo) -> UsbDeviceInfo {
    UsbDeviceInfo {
        vendor_id: d.vendor_id(),
        product_id: d.product_id(),
        device_version: d.device_version(),
        bus: d.bus_id().to_string(),
        address: d.device_address(),
        speed: d.speed().and_then(speed),
        manufacturer: d.manufacturer_string().map(str::to_string),
        product: d.product_string().map(str::to_string),
        serial: d.serial_number().map(str::to_string),
    }
}

impl UsbBackend for NusbBackend {
    fn name(&self) -> &'static str {
        "nusb"
    }

    fn list(&self) -> Result<Listing, UsbError> {
        // Containers and some CI machines have no USB subsystem at all: that is "no devices".
        #[cfg(target_os = "linux")]
        if !std::path::Path::new("/sys/bus/usb").exists() {
            return Ok(Listing {
                devices: Vec::new(),
                note: Some("/sys/bus/usb does not exist: this machine has no USB subsystem".into()),
            });
        }
        let devices = nusb::list_devices().wait().map_err(error)?;
        Ok(Listing {
            devices: devices.map(|d| describe(&d)).collect(),
            note: None,
        })
    }

    fn open(&self, wanted: &UsbDeviceInfo) -> Result<Box<dyn UsbTransport>, UsbError> {
        let info = nusb::list_devices()
            .wait()
            .map_err(error)?
            .find(|d| d.bus_id() == wanted.bus && d.device_address() == wanted.address)
            .ok_or_else(|| UsbError::NotFound(format!("no USB device at {}", wanted.location())))?;
        let number = info
            .interfaces()
            .find(|i| i.class() == INTERFACE_CLASS && i.subclass() == INTERFACE_SUBCLASS)
            .map_or(0, |i| i.interface_number());
        let device = info.open().wait().map_err(error)?;
        let interface = device
            .detach_and_claim_interface(number)
            .wait()
            .map_err(error)?;
        if info.device_version() >= ALT_SETTING_MIN_BCD {
            interface.set_alt_setting(0).wait().map_err(error)?;
        }
        let commands = interface
            .endpoint::<Bulk, Out>(EP_COMMAND_OUT)
            .map_err(error)?;
        let answers = interface
            .endpoint::<Bulk, In>(EP_ANSWER_IN)
            .map_err(error)?;
        Ok(Box::new(NusbTransport {
            interface,
            commands,
            answers,
        }))
    }
}

struct NusbTransport {
    interface: Interface,
    commands: Endpoint<Bulk, Out>,
    answers: Endpoint<Bulk, In>,
}

/// A blocking IN transfer of up to `max_len` bytes (rounded up to whole packets).
fn read_blocking(
    ep: &mut Endpoint<Bulk, In>,
    max_len: usize,
    timeout: Duration,
) -> Result<Vec<u8>, UsbError> {
    let mps = ep.max_packet_size().max(1);
    let len = max_len.max(1).div_ceil(mps) * mps;
    let c = ep.transfer_blocking(Buffer::new(len), timeout);
    match c.status {
        Ok(()) => Ok(c.buffer.into_vec()),
        // A timed-out transfer keeps what it received.
        Err(TransferError::Cancelled) if !c.buffer.is_empty() => Ok(c.buffer.into_vec()),
        Err(e) => Err(transfer_error(e, UsbError::Timeout)),
    }
}

impl UsbTransport for NusbTransport {
    fn control_in(&mut self, r: VendorRequest, timeout: Duration) -> Result<Vec<u8>, UsbError> {
        self.interface
            .control_in(
                ControlIn {
                    control_type: ControlType::Vendor,
                    recipient: Recipient::Device,
                    request: r.request,
                    value: r.value,
                    index: r.index,
                    length: r.length,
                },
                timeout,
            )
            .wait()
            .map_err(|e| transfer_error(e, UsbError::Timeout))
    }

    fn bulk_out(&mut self, endpoint: u8, data: &[u8], timeout: Duration) -> Result<(), UsbError> {
        if endpoint != EP_COMMAND_OUT {
            return Err(UsbError::NotFound(format!("OUT endpoint 0x{endpoint:02X}")));
        }
        let c = self
            .commands
            .transfer_blocking(Buffer::from(data.to_vec()), timeout);
        c.status.map_err(|e| transfer_error(e, UsbError::Timeout))
    }

    fn bulk_in(
        &mut self,
        endpoint: u8,
        max_len: usize,
        timeout: Duration,
    ) -> Result<Vec<u8>, UsbError> {
        if endpoint == EP_ANSWER_IN {
            return read_blocking(&mut self.answers, max_len, timeout);
        }
        // Other endpoints (the data endpoint while no stream runs) are claimed for this read.
        let mut ep = self
            .interface
            .endpoint::<Bulk, In>(endpoint)
            .map_err(error)?;
        read_blocking(&mut ep, max_len, timeout)
    }

    fn bulk_in_queue(&mut self, endpoint: u8) -> Result<Box<dyn BulkInQueue>, UsbError> {
        let ep = self
            .interface
            .endpoint::<Bulk, In>(endpoint)
            .map_err(error)?;
        Ok(Box::new(NusbQueue { ep }))
    }
}

struct NusbQueue {
    ep: Endpoint<Bulk, In>,
}

impl BulkInQueue for NusbQueue {
    fn max_packet_size(&self) -> usize {
        self.ep.max_packet_size()
    }

    fn submit(&mut self, mut buffer: Vec<u8>, len: usize) {
        buffer.clear();
        buffer.reserve_exact(len);
        // Zero-cost: nusb's default-allocator buffers are Vecs.
        let mut b = Buffer::from(buffer);
        b.set_requested_len(len);
        self.ep.submit(b);
    }

    fn pending(&self) -> usize {
        self.ep.pending()
    }

    fn wait_next(&mut self, timeout: Duration) -> Option<Completion> {
        let c = self.ep.wait_next_complete(timeout)?;
        Some(Completion {
            status: c.status.map_err(|e| transfer_error(e, UsbError::Cancelled)),
            buffer: c.buffer.into_vec(),
        })
    }

    fn cancel_all(&mut self) {
        self.ep.cancel_all();
    }

    fn clear_halt(&mut self) -> Result<(), UsbError> {
        self.ep.clear_halt().wait().map_err(error)
    }
}
