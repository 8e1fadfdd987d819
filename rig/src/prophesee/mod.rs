//! Prophesee event cameras over USB: the EVK4 (IMX636) driver, on a small transport trait.
//!
//! - [`transport`]: the USB seam ([`UsbBackend`], [`UsbTransport`], [`BulkInQueue`]); backends
//!   are [`NusbBackend`] (pure Rust, default) and `RusbBackend` (libusb, feature `rusb`). The
//!   emulated camera of `evshutter-mock` implements the same traits.
//! - [`ids`]: VID/PID, endpoints and system ids; [`discovery`]: listing and opening cameras.
//! - [`protocol`]: Treuzell command frames and register read/write.
//! - [`registers`] and [`biases`]: every register sequence and the bias table, as data.
//! - [`driver`]: [`PropheseeCamera`], an [`EventCamera`](crate::device::EventCamera) with
//!   trigger-in; [`ring`]: the bulk-transfer ring that streams without silent loss.
//!
//! Facts come from the project's reference notes (`prophesee-usb.md`); each table cites its
//! section there.
pub mod biases;
pub mod discovery;
pub mod driver;
pub mod ids;
mod nusb_backend;
pub mod protocol;
pub mod registers;
pub mod ring;
#[cfg(feature = "rusb")]
mod rusb_backend;
pub mod transport;

pub use discovery::{list_cameras, open_camera, CameraList, FoundCamera};
pub use driver::{identify, CameraOptions, Identity, PropheseeCamera, IMX636_GEOMETRY};
pub use ids::SystemId;
pub use nusb_backend::NusbBackend;
pub use registers::{ClockMode, Roi, Step};
pub use ring::RingStats;
#[cfg(feature = "rusb")]
pub use rusb_backend::RusbBackend;
pub use transport::{
    BulkInQueue, Completion, LinkSpeed, Listing, UsbBackend, UsbDeviceInfo, UsbError, UsbTransport,
    VendorRequest,
};

/// The backend `usb` cameras use: nusb.
pub fn default_backend() -> Box<dyn UsbBackend> {
    Box::new(NusbBackend)
}
