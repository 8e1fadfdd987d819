//! How an emulated camera behaves: identity, factory trims, pacing, faults.
use std::time::Duration;

use evshutter_rig::prophesee::UsbDeviceInfo;

/// How fast the emulated camera streams its recording.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum EmulatedPacing {
    /// As fast as the consumer takes it (benchmarks, fast tests).
    Unlimited,
    /// A fixed byte rate.
    BytesPerSecond(f64),
    /// At the recorded packet arrival times (the chunk list), divided by `speed`.
    Recorded { speed: f64 },
}

/// What the camera does once the recording has played `repeat` times.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum AtEnd {
    /// The data transfer reports the end ([`UsbError::EndOfStream`]), so a recording of the
    /// emulated camera ends cleanly. Only an emulated camera ends.
    ///
    /// [`UsbError::EndOfStream`]: evshutter_rig::prophesee::UsbError::EndOfStream
    #[default]
    EndOfStream,
    /// No more data, like a real camera looking at a static scene: consumers see timeouts.
    Idle,
}

/// Faults of the USB link and the firmware, each at a chosen data transfer (counting the
/// transfers that carried data, from 0) so a test knows exactly where it happened.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct UsbFaults {
    /// The data endpoint STALLs at this transfer (and every pending one) until a clear-halt;
    /// no data is lost (the device keeps it).
    pub halt_at_transfer: Option<u64>,
    /// The stream pauses this long before this transfer (real time: consumers see timeouts).
    pub pause_at_transfer: Option<(u64, Duration)>,
    /// This transfer ends by timeout after half its data (the rest follows in the next one).
    pub timeout_at_transfer: Option<u64>,
    /// Every n-th transfer ends short, after part of its data (the rest follows).
    pub short_every: Option<u64>,
    /// The device disconnects instead of completing this transfer.
    pub disconnect_at_transfer: Option<u64>,
    /// Writes to this register are never acknowledged (no answer frame).
    pub silent_register: Option<u32>,
}

/// The emulated camera's settings.
#[derive(Clone, Debug, PartialEq)]
pub struct EmulatedConfig {
    /// The system-id byte (0x31 = EVK4; anything else tests the driver's refusal).
    pub system_id: u8,
    /// The TZ serial (answered as 64 bits, as current firmware does).
    pub serial: u64,
    /// TZ release version (0x79).
    pub release_version: u32,
    pub build_date: u32,
    /// Factory bias bytes differing from the table's defaults, by short name.
    pub factory_biases: Vec<(&'static str, u8)>,
    /// Stale bytes waiting on the data endpoint at power-up (the driver must drain them).
    pub stale_bytes: usize,
    pub pacing: EmulatedPacing,
    /// How many times the recording plays.
    pub repeat: u32,
    pub at_end: AtEnd,
    pub faults: UsbFaults,
    pub max_packet_size: usize,
    /// How it shows up on the (emulated) bus.
    pub usb: UsbDeviceInfo,
}

impl Default for EmulatedConfig {
    fn default() -> Self {
        Self {
            system_id: 0x31,
            serial: 0x0000_4A2F,
            release_version: 0x30901,
            build_date: 0x2024_0115,
            factory_biases: Vec::new(),
            stale_bytes: 0,
            pacing: EmulatedPacing::Unlimited,
            repeat: 1,
            at_end: AtEnd::EndOfStream,
            faults: UsbFaults::default(),
            max_packet_size: 1024,
            usb: UsbDeviceInfo {
                vendor_id: 0x04B4,
                product_id: 0x00F5,
                device_version: 0x0308,
                bus: "emulated".into(),
                address: 1,
                speed: Some(evshutter_rig::prophesee::LinkSpeed::Super),
                manufacturer: Some("Prophesee".into()),
                product: Some("EVK4".into()),
                serial: None,
            },
        }
    }
}
