//! The USB transport seam: the few USB operations the camera driver needs, as a trait.
//!
//! The driver never names a USB library. It talks to a [`UsbTransport`] (vendor control
//! requests, bulk OUT, synchronous bulk IN, one [`BulkInQueue`] for the data endpoint) found
//! through a [`UsbBackend`]. Three implementations exist: nusb (pure Rust, the default), rusb /
//! libusb (cargo feature `rusb`), and the emulated camera of `evshutter-mock`, which is how the
//! driver is tested without hardware: the same driver code runs against all three.
use std::time::Duration;

/// What a USB operation can fail with, reduced to what the driver must tell apart.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum UsbError {
    /// Nothing (or not all) arrived within the timeout.
    #[error("timed out")]
    Timeout,
    /// The endpoint answered with a STALL handshake; it stays halted until a clear-halt.
    #[error("endpoint stalled")]
    Stall,
    /// The transfer was cancelled by the host (shutdown).
    #[error("transfer cancelled")]
    Cancelled,
    /// The device is gone.
    #[error("device disconnected")]
    Disconnected,
    /// The device or endpoint is in use by another program or a kernel driver.
    #[error("device busy (in use by another program?)")]
    Busy,
    /// No permission to open the device (see the udev rule in the README).
    #[error("permission denied (install the udev rule, see README: Prophesee cameras over USB)")]
    PermissionDenied,
    /// No such device, interface or endpoint.
    #[error("not found: {0}")]
    NotFound(String),
    /// A replayed (emulated) device played its whole recording. Real devices never end.
    #[error("end of the recording")]
    EndOfStream,
    /// Anything else, with the library's words.
    #[error("{0}")]
    Other(String),
}

/// A vendor IN request on the default control endpoint (`bmRequestType = 0xC0`: device to
/// host, vendor, device recipient).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct VendorRequest {
    pub request: u8,
    pub value: u16,
    pub index: u16,
    pub length: u16,
}

/// One finished bulk-IN transfer: the buffer it was given, holding the bytes received
/// (`buffer.len()`), and how it ended. A transfer that failed may still carry data received
/// before the failure; the driver delivers it.
#[derive(Debug)]
pub struct Completion {
    pub buffer: Vec<u8>,
    pub status: Result<(), UsbError>,
}

/// Bulk-IN transfers kept queued on one endpoint, completed in submission order (how both
/// usbfs and libusb behave on one endpoint). This is what lets the driver keep N transfers in
/// flight so the device never waits for the host between transfers.
pub trait BulkInQueue: Send {
    /// The endpoint's maximum packet size; transfer lengths are multiples of it.
    fn max_packet_size(&self) -> usize;
    /// Queues a transfer reading up to `len` bytes into `buffer` (cleared first; `len` is a
    /// multiple of [`BulkInQueue::max_packet_size`]).
    fn submit(&mut self, buffer: Vec<u8>, len: usize);
    /// Transfers submitted and not yet returned by [`BulkInQueue::wait_next`].
    fn pending(&self) -> usize;
    /// The oldest transfer once it completed, waiting at most `timeout`; `None` if it did not
    /// complete in time (it stays queued). Must not be called with nothing pending.
    fn wait_next(&mut self, timeout: Duration) -> Option<Completion>;
    /// Asks every pending transfer to end; they still come back through `wait_next`, with
    /// whatever data they had received.
    fn cancel_all(&mut self);
    /// Clears a halt (STALL) of the endpoint, device and host side. Only with nothing pending.
    fn clear_halt(&mut self) -> Result<(), UsbError>;
}

/// An opened device with its vendor interface claimed.
pub trait UsbTransport: Send {
    /// A vendor IN control request (`bmRequestType = 0xC0`).
    fn control_in(
        &mut self,
        request: VendorRequest,
        timeout: Duration,
    ) -> Result<Vec<u8>, UsbError>;
    /// Writes `data` to a bulk OUT endpoint.
    fn bulk_out(&mut self, endpoint: u8, data: &[u8], timeout: Duration) -> Result<(), UsbError>;
    /// Reads one transfer of at most `max_len` bytes from a bulk IN endpoint.
    fn bulk_in(
        &mut self,
        endpoint: u8,
        max_len: usize,
        timeout: Duration,
    ) -> Result<Vec<u8>, UsbError>;
    /// The transfer queue of a bulk IN endpoint (one at a time per endpoint).
    fn bulk_in_queue(&mut self, endpoint: u8) -> Result<Box<dyn BulkInQueue>, UsbError>;
    /// Waits `duration` between the steps of a register sequence. Real transports sleep; the
    /// emulated one records the wait (so tests check it) and returns at once.
    fn wait(&mut self, duration: Duration) {
        std::thread::sleep(duration);
    }
}

/// Link speed, as enumeration reports it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LinkSpeed {
    Low,
    Full,
    High,
    Super,
    SuperPlus,
}

impl LinkSpeed {
    /// Nominal signalling rate.
    pub fn mbit_per_s(self) -> u32 {
        match self {
            Self::Low => 1,
            Self::Full => 12,
            Self::High => 480,
            Self::Super => 5_000,
            Self::SuperPlus => 10_000,
        }
    }
}

/// A USB device as enumeration sees it, before it is opened.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct UsbDeviceInfo {
    pub vendor_id: u16,
    pub product_id: u16,
    /// `bcdDevice`: the firmware's device release number.
    pub device_version: u16,
    /// Where it is plugged in, as the backend names it (bus id, e.g. "3").
    pub bus: String,
    pub address: u8,
    pub speed: Option<LinkSpeed>,
    pub manufacturer: Option<String>,
    pub product: Option<String>,
    pub serial: Option<String>,
}

impl UsbDeviceInfo {
    /// `bus B address A` for messages.
    pub fn location(&self) -> String {
        format!("bus {} address {}", self.bus, self.address)
    }
}

/// Devices present, and a note when the platform could not be asked (no USB at all).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Listing {
    pub devices: Vec<UsbDeviceInfo>,
    /// Why the list is empty without an error (e.g. "/sys/bus/usb does not exist").
    pub note: Option<String>,
}

/// A USB library (or the emulator): lists devices and opens one.
pub trait UsbBackend: Send + Sync {
    /// A name for messages ("nusb", "rusb", "emulated").
    fn name(&self) -> &'static str;
    fn list(&self) -> Result<Listing, UsbError>;
    /// Opens `device` and claims its Prophesee vendor interface (class 0xFF, subclass 0x19),
    /// detaching a kernel driver if one holds it.
    fn open(&self, device: &UsbDeviceInfo) -> Result<Box<dyn UsbTransport>, UsbError>;
}
