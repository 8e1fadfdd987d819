//! The libusb backend (cargo feature `rusb`), for platforms or setups where libusb is the
//! better-supported path.
//!
//! rusb exposes only libusb's synchronous transfers, so this backend's [`BulkInQueue`] runs
//! the queued transfers one after another on a worker thread: completion order is submission
//! order as the trait requires, but only one transfer is on the bus at a time. nusb (the
//! default) keeps all of them in flight.
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, Sender};
use std::sync::Arc;
use std::time::Duration;

use rusb::{DeviceHandle, GlobalContext, UsbContext as _};

use super::ids::{ALT_SETTING_MIN_BCD, INTERFACE_CLASS, INTERFACE_SUBCLASS};
use super::transport::{
    BulkInQueue, Completion, LinkSpeed, Listing, UsbBackend, UsbDeviceInfo, UsbError, UsbTransport,
    VendorRequest,
};

/// How long one worker read waits before it looks for a cancel.
const WORKER_POLL: Duration = Duration::from_millis(100);

/// libusb (through rusb) as a [`UsbBackend`].
#[derive(Clone, Copy, Debug, Default)]
pub struct RusbBackend;

fn error(e: rusb::Error) -> UsbError {
    match e {
        rusb::Error::Timeout => UsbError::Timeout,
        rusb::Error::Pipe => UsbError::Stall,
        rusb::Error::NoDevice => UsbError::Disconnected,
        rusb::Error::Busy => UsbError::Busy,
        rusb::Error::Access => UsbError::PermissionDenied,
        rusb::Error::NotFound => UsbError::NotFound("libusb: not found".into()),
        other => UsbError::Other(format!("libusb: {other}")),
    }
}

fn bcd(v: rusb::Version) -> u16 {
    let (major, minor, sub) = (v.major() as u16, v.minor() as u16, v.sub_minor() as u16);
    ((major / 10) << 12) | ((major % 10) << 8) | (minor << 4) | sub
}

fn speed(s: rusb::Speed) -> Option<LinkSpeed> {
    Some(match s {
        rusb::Speed::Low => LinkSpeed::Low,
        rusb::Speed::Full => LinkSpeed::Full,
        rusb::Speed::High => LinkSpeed::High,
        rusb::Speed::Super => LinkSpeed::Super,
        rusb::Speed::SuperPlus => LinkSpeed::SuperPlus,
        _ => return None,
    })
}

impl UsbBackend for RusbBackend {
    fn name(&self) -> &'static str {
        "rusb"
    }

    fn list(&self) -> Result<Listing, UsbError> {
        let devices = rusb::devices().map_err(error)?;
        let mut out = Vec::new();
        for d in devices.iter() {
            let Ok(desc) = d.device_descriptor() else {
                continue;
            };
            out.push(UsbDeviceInfo {
                vendor_id: desc.vendor_id(),
                product_id: desc.product_id(),
                device_version: bcd(desc.device_version()),
                bus: d.bus_number().to_string(),
                address: d.address(),
                speed: speed(d.speed()),
                // Strings need the device opened; listing does not open.
                manufacturer: None,
                product: None,
                serial: None,
            });
        }
        Ok(Listing {
            devices: out,
            note: None,
        })
    }

    fn open(&self, wanted: &UsbDeviceInfo) -> Result<Box<dyn UsbTransport>, UsbError> {
        let devices = GlobalContext::default().devices().map_err(error)?;
        let device = devices
            .iter()
            .find(|d| d.bus_number().to_string() == wanted.bus && d.address() == wanted.address)
            .ok_or_else(|| UsbError::NotFound(format!("no USB device at {}", wanted.location())))?;
        let config = device.active_config_descriptor().map_err(error)?;
        let mut number = 0;
        let mut packet_sizes = Vec::new();
        for interface in config.interfaces() {
            for alt in interface.descriptors() {
                if alt.class_code() == INTERFACE_CLASS && alt.sub_class_code() == INTERFACE_SUBCLASS
                {
                    number = alt.interface_number();
                    for ep in alt.endpoint_descriptors() {
                        packet_sizes.push((ep.address(), ep.max_packet_size() as usize));
                    }
                }
            }
        }
        let handle = device.open().map_err(error)?;
        // Not every platform can detach kernel drivers; claiming reports a real conflict.
        let _ = handle.set_auto_detach_kernel_driver(true);
        handle.claim_interface(number).map_err(error)?;
        if wanted.device_version >= ALT_SETTING_MIN_BCD {
            handle.set_alternate_setting(number, 0).map_err(error)?;
        }
        Ok(Box::new(RusbTransport {
            handle: Arc::new(handle),
            packet_sizes,
        }))
    }
}

struct RusbTransport {
    handle: Arc<DeviceHandle<GlobalContext>>,
    packet_sizes: Vec<(u8, usize)>,
}

impl RusbTransport {
    fn max_packet_size(&self, endpoint: u8) -> usize {
        self.packet_sizes
            .iter()
            .find(|p| p.0 == endpoint)
            .map_or(1024, |p| p.1.max(1))
    }
}

impl UsbTransport for RusbTransport {
    fn control_in(&mut self, r: VendorRequest, timeout: Duration) -> Result<Vec<u8>, UsbError> {
        let mut buf = vec![0u8; r.length as usize];
        let n = self
            .handle
            .read_control(0xC0, r.request, r.value, r.index, &mut buf, timeout)
            .map_err(error)?;
        buf.truncate(n);
        Ok(buf)
    }

    fn bulk_out(&mut self, endpoint: u8, data: &[u8], timeout: Duration) -> Result<(), UsbError> {
        let n = self
            .handle
            .write_bulk(endpoint, data, timeout)
            .map_err(error)?;
        if n != data.len() {
            return Err(UsbError::Other(format!(
                "wrote {n} of {} bytes to 0x{endpoint:02X}",
                data.len()
            )));
        }
        Ok(())
    }

    fn bulk_in(
        &mut self,
        endpoint: u8,
        max_len: usize,
        timeout: Duration,
    ) -> Result<Vec<u8>, UsbError> {
        let mps = self.max_packet_size(endpoint);
        let mut buf = vec![0u8; max_len.max(1).div_ceil(mps) * mps];
        let n = self
            .handle
            .read_bulk(endpoint, &mut buf, timeout)
            .map_err(error)?;
        buf.truncate(n);
        Ok(buf)
    }

    fn bulk_in_queue(&mut self, endpoint: u8) -> Result<Box<dyn BulkInQueue>, UsbError> {
        let (submit_tx, submit_rx) = mpsc::channel::<(u64, Vec<u8>, usize)>();
        let (done_tx, done_rx) = mpsc::channel();
        let generation = Arc::new(AtomicU64::new(0));
        let handle = Arc::clone(&self.handle);
        let gen = Arc::clone(&generation);
        std::thread::Builder::new()
            .name("prophesee-rusb-reader".into())
            .spawn(move || worker(handle, endpoint, submit_rx, done_tx, gen))
            .map_err(|e| UsbError::Other(format!("cannot start the libusb reader: {e}")))?;
        Ok(Box::new(RusbQueue {
            handle: Arc::clone(&self.handle),
            endpoint,
            mps: self.max_packet_size(endpoint),
            submit_tx,
            done_rx,
            pending: 0,
            generation,
        }))
    }
}

/// Reads the submitted buffers in order; a buffer submitted before the latest `cancel_all`
/// comes back cancelled (with what it had received).
fn worker(
    handle: Arc<DeviceHandle<GlobalContext>>,
    endpoint: u8,
    submissions: Receiver<(u64, Vec<u8>, usize)>,
    done: Sender<Completion>,
    generation: Arc<AtomicU64>,
) {
    while let Ok((gen, mut buffer, len)) = submissions.recv() {
        buffer.clear();
        buffer.resize(len, 0);
        let status = loop {
            if gen < generation.load(Ordering::Acquire) {
                buffer.clear();
                break Err(UsbError::Cancelled);
            }
            match handle.read_bulk(endpoint, &mut buffer, WORKER_POLL) {
                Ok(n) => {
                    buffer.truncate(n);
                    break Ok(());
                }
                Err(rusb::Error::Timeout) => continue,
                Err(e) => {
                    buffer.clear();
                    break Err(error(e));
                }
            }
        };
        if done.send(Completion { buffer, status }).is_err() {
            return;
        }
    }
}

struct RusbQueue {
    handle: Arc<DeviceHandle<GlobalContext>>,
    endpoint: u8,
    mps: usize,
    submit_tx: Sender<(u64, Vec<u8>, usize)>,
    done_rx: Receiver<Completion>,
    pending: usize,
    generation: Arc<AtomicU64>,
}

impl BulkInQueue for RusbQueue {
    fn max_packet_size(&self) -> usize {
        self.mps
    }

    fn submit(&mut self, buffer: Vec<u8>, len: usize) {
        let gen = self.generation.load(Ordering::Acquire);
        if self.submit_tx.send((gen, buffer, len)).is_ok() {
            self.pending += 1;
        }
    }

    fn pending(&self) -> usize {
        self.pending
    }

    fn wait_next(&mut self, timeout: Duration) -> Option<Completion> {
        let c = self.done_rx.recv_timeout(timeout).ok()?;
        self.pending -= 1;
        Some(c)
    }

    fn cancel_all(&mut self) {
        self.generation.fetch_add(1, Ordering::AcqRel);
    }

    fn clear_halt(&mut self) -> Result<(), UsbError> {
        self.handle.clear_halt(self.endpoint).map_err(error)
    }
}
