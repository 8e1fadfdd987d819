//! The event camera: raw packets as the transport delivered them, plus settings and counters.
//!
//! The camera does not decode. It hands out byte packets (one per USB bulk transfer, with the
//! host time it completed) so that the same decoder serves files, cameras and tests, and so a
//! recorder can store or forward the bytes untouched. [`super::EventStream`] joins a camera and a
//! decoder for callers who want events.
use std::collections::BTreeMap;
use std::time::Duration;

use super::{Acquisition, DeviceError, PooledBuffer, TriggerInput};
use crate::events::Geometry;
use crate::formats::EventFormat;

/// Facts about an event camera, fixed while it is open.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct EventCameraInfo {
    /// A name for messages (model and serial, or the file a replay reads).
    pub name: String,
    pub model: String,
    pub serial: String,
    pub geometry: Geometry,
    /// The encoding of the packets.
    pub format: EventFormat,
    /// The Prophesee system id (`system_ID` of `.raw` headers), where known.
    pub system_id: Option<u32>,
    /// Absolute time of the packets' stream time 0, µs: 0 for a camera, a replayed file's time
    /// base (`% evshutter_time_base_us`) for a replay. A decoder of the packets starts there.
    pub time_base_us: i64,
}

/// How the transport queues bulk transfers (OpenEB: 20 × 128 KiB; neuromorphic-drivers: 32 in
/// flight, a ring of 4096 × 128 KiB).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TransferSettings {
    /// Transfers submitted at once.
    pub in_flight: usize,
    /// Buffers in the ring between the transport and the consumer; when the consumer holds all
    /// of them, new data is dropped and reported as [`DeviceError::Overflow`].
    pub ring_buffers: usize,
    /// Bytes per transfer.
    pub buffer_bytes: usize,
}

impl Default for TransferSettings {
    fn default() -> Self {
        Self {
            in_flight: 32,
            ring_buffers: 1024,
            buffer_bytes: 128 << 10,
        }
    }
}

impl TransferSettings {
    /// Checks that every count is positive (`device` names the camera in the error).
    pub fn check_positive(&self, device: &str) -> Result<(), DeviceError> {
        for (field, v) in [
            ("transfer.in_flight", self.in_flight),
            ("transfer.ring_buffers", self.ring_buffers),
            ("transfer.buffer_bytes", self.buffer_bytes),
        ] {
            if v == 0 {
                return Err(DeviceError::invalid_setting(
                    device,
                    field,
                    v,
                    "must be positive",
                ));
            }
        }
        Ok(())
    }

    /// Checks that a camera that is `running` keeps its ring: these settings equal `current`.
    pub fn check_unchanged_while_running(
        &self,
        device: &str,
        current: &TransferSettings,
        running: bool,
    ) -> Result<(), DeviceError> {
        if running && self != current {
            return Err(DeviceError::InvalidState {
                device: device.to_string(),
                action: "change the transfer ring",
                state: "streaming",
            });
        }
        Ok(())
    }
}

/// What a recorder sets on an event camera before it starts.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct EventSettings {
    /// Bias offsets from the factory values, by bias name (IMX636: `diff_on`, `diff_off`, `fo`,
    /// `hpf`, `refr`, `diff`).
    pub biases: BTreeMap<String, i32>,
    /// Event-rate controller limit, CD events per second (`None`: off).
    pub event_rate_limit: Option<u64>,
    /// Check bias offsets against the sensor's *allowed* range instead of its *recommended*
    /// one (OpenEB's `biases_range_check_bypass`); off by default, as in OpenEB.
    pub bias_range_check_bypass: bool,
    pub transfer: TransferSettings,
}

/// One transfer's bytes, as the transport delivered them.
#[derive(Debug)]
pub struct RawPacket {
    /// Number of this packet in the stream since start, counting lost packets too: a gap in
    /// `index` is the packets an [`DeviceError::Overflow`] reported.
    pub index: u64,
    /// Host time at which the transfer completed, ns (CLOCK_REALTIME, or the recorded time for
    /// a replay). Only ms-accurate; the event clock is in the data.
    pub host_ns: i64,
    /// The bytes; dropping the packet returns the buffer to the transport.
    pub data: PooledBuffer,
}

impl RawPacket {
    pub fn bytes(&self) -> &[u8] {
        &self.data
    }
}

/// Counters of a packet stream since the camera was opened.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PacketStats {
    pub packets: u64,
    pub bytes: u64,
    /// Overflow reports ([`DeviceError::Overflow`] returned).
    pub overflows: u64,
    pub packets_lost: u64,
    /// Bytes lost where known (dropped packets, cut transfers).
    pub bytes_lost: u64,
    /// Transfers that ended short with an error (their tail is lost).
    pub short_packets: u64,
    /// `next_packet` calls that timed out.
    pub timeouts: u64,
    pub first_host_ns: Option<i64>,
    pub last_host_ns: Option<i64>,
}

impl PacketStats {
    /// Records a delivered packet.
    pub fn count_packet(&mut self, host_ns: i64, bytes: usize) {
        self.packets += 1;
        self.bytes += bytes as u64;
        self.first_host_ns.get_or_insert(host_ns);
        self.last_host_ns = Some(host_ns);
    }

    /// Counts an overflow that lost `packets` packets (`bytes` bytes) and returns its error.
    pub fn overflow(&mut self, device: &str, packets: u64, bytes: u64) -> DeviceError {
        self.overflows += 1;
        self.packets_lost += packets;
        self.bytes_lost += bytes;
        DeviceError::Overflow {
            device: device.to_string(),
            lost_packets: packets,
            lost_bytes: Some(bytes),
        }
    }

    /// Mean data rate between the first and last packet, bytes per second.
    pub fn byte_rate(&self) -> Option<f64> {
        let span = self.last_host_ns? - self.first_host_ns?;
        (span > 0).then(|| self.bytes as f64 / (span as f64 * 1e-9))
    }

    /// Mean packet rate, packets per second.
    pub fn packet_rate(&self) -> Option<f64> {
        let span = self.last_host_ns? - self.first_host_ns?;
        (span > 0).then(|| self.packets as f64 / (span as f64 * 1e-9))
    }
}

/// An event camera. Real models (EVK4 over nusb, …) and mocks implement it; optional features
/// are capabilities handed out by accessors.
pub trait EventCamera: Acquisition + Send {
    fn info(&self) -> &EventCameraInfo;

    /// Applies `settings`. A device may refuse changes while running
    /// ([`DeviceError::InvalidState`]) and refuses unknown bias names or out-of-range values
    /// ([`DeviceError::InvalidSetting`]).
    fn configure(&mut self, settings: &EventSettings) -> Result<(), DeviceError>;

    /// The settings in force.
    fn settings(&self) -> &EventSettings;

    /// The next packet, waiting at most `timeout`. Returns [`DeviceError::Timeout`] when nothing
    /// came, [`DeviceError::Overflow`] once where data was lost (then packets continue), and
    /// [`DeviceError::Disconnected`] when the device is gone.
    fn next_packet(&mut self, timeout: Duration) -> Result<RawPacket, DeviceError>;

    fn stats(&self) -> PacketStats;

    /// Trigger-in, if the camera has it.
    fn trigger_input(&mut self) -> Option<&mut dyn TriggerInput> {
        None
    }
}

impl<T: Acquisition + ?Sized> Acquisition for Box<T> {
    fn start(&mut self) -> Result<(), DeviceError> {
        (**self).start()
    }
    fn stop(&mut self) -> Result<(), DeviceError> {
        (**self).stop()
    }
    fn is_running(&self) -> bool {
        (**self).is_running()
    }
}

impl<T: EventCamera + ?Sized> EventCamera for Box<T> {
    fn info(&self) -> &EventCameraInfo {
        (**self).info()
    }
    fn configure(&mut self, settings: &EventSettings) -> Result<(), DeviceError> {
        (**self).configure(settings)
    }
    fn settings(&self) -> &EventSettings {
        (**self).settings()
    }
    fn next_packet(&mut self, timeout: Duration) -> Result<RawPacket, DeviceError> {
        (**self).next_packet(timeout)
    }
    fn stats(&self) -> PacketStats {
        (**self).stats()
    }
    fn trigger_input(&mut self) -> Option<&mut dyn TriggerInput> {
        (**self).trigger_input()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_need_a_time_span() {
        let mut s = PacketStats::default();
        assert_eq!(s.byte_rate(), None);
        s.count_packet(1_000_000_000, 1000);
        assert_eq!(s.byte_rate(), None);
        s.count_packet(1_500_000_000, 1000);
        assert_eq!(s.byte_rate(), Some(4000.0));
        assert_eq!(s.packet_rate(), Some(4.0));
    }
}
