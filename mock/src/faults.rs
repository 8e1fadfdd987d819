//! Fault injection: what can go wrong on a real rig, made to happen on purpose, reproducibly.
//!
//! Each fault kind draws from its own seeded generator, and every injected fault is counted in
//! a [`FaultLog`], so a test compares what was injected with what the consumer saw: a counted
//! loss ([`DeviceError::Overflow`](evshutter_rig::device::DeviceError::Overflow), device
//! statistics, frame-id gaps, sync's edge counts) or a clear error (`Timeout`,
//! `Disconnected`).
use std::time::Duration;

/// Faults of the event camera's packet stream. Probabilities are per packet (transport faults)
/// or per trigger edge (edge faults).
#[derive(Clone, Debug, PartialEq)]
pub struct EventFaults {
    pub seed: u64,
    /// The packet is lost in the transport; the next call reports `Overflow`.
    pub drop_packet: f64,
    /// The packet arrives cut short (its tail lost); the call after it reports `Overflow`.
    pub short_packet: f64,
    /// The stream stalls before the packet: for `stall` in real time (callers with a shorter
    /// timeout see `Timeout`), or one `Timeout` return when replaying as fast as possible.
    pub stall_packet: f64,
    pub stall: Duration,
    /// The device disconnects before delivering this packet number (counting from 0).
    pub disconnect_at_packet: Option<u64>,
    /// A trigger edge is removed from the stream (a lost edge on the line).
    pub missing_edge: f64,
    /// A trigger edge is repeated at the same time (a bouncing or ringing line).
    pub duplicate_edge: f64,
    /// After an edge fault, this many edges pass untouched, so every fault stays repairable on
    /// its own downstream (trigger sync fills a lost edge only between two seen ones).
    pub edge_fault_spacing: u32,
}

impl Default for EventFaults {
    fn default() -> Self {
        Self {
            seed: 0,
            drop_packet: 0.0,
            short_packet: 0.0,
            stall_packet: 0.0,
            stall: Duration::from_millis(50),
            disconnect_at_packet: None,
            missing_edge: 0.0,
            duplicate_edge: 0.0,
            edge_fault_spacing: 4,
        }
    }
}

impl EventFaults {
    pub fn none() -> Self {
        Self::default()
    }

    pub(crate) fn check(&self) -> Result<(), (&'static str, f64)> {
        for (name, p) in [
            ("drop_packet", self.drop_packet),
            ("short_packet", self.short_packet),
            ("stall_packet", self.stall_packet),
            ("missing_edge", self.missing_edge),
            ("duplicate_edge", self.duplicate_edge),
        ] {
            if !(0.0..=1.0).contains(&p) {
                return Err((name, p));
            }
        }
        Ok(())
    }
}

/// Faults of the frame camera.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FrameFaults {
    pub seed: u64,
    /// Probability per frame that the camera loses it (a frame-id gap, counted in
    /// `FrameStats::frames_lost`; its strobe edges stay in the event stream, as on a real rig).
    pub drop_frame: f64,
    /// Rate error of the GS clock against the event clock, ppm, as trigger sync's clock model
    /// states it (`event_t = offset + (1 + drift)·device_t`): device time intervals (from the
    /// first frame on) become `1 / (1 + drift_ppm·1e-6)` times the recorded ones.
    pub drift_ppm: f64,
    /// Added to every device timestamp, ns.
    pub offset_ns: i64,
    /// The camera disconnects before this frame number (counting from 0, lost frames included).
    pub disconnect_at_frame: Option<u64>,
}

impl FrameFaults {
    pub(crate) fn check(&self) -> Result<(), (&'static str, f64)> {
        if !(0.0..=1.0).contains(&self.drop_frame) {
            return Err(("drop_frame", self.drop_frame));
        }
        if !self.drift_ppm.is_finite() || self.drift_ppm.abs() >= 1e5 {
            return Err(("drift_ppm", self.drift_ppm));
        }
        Ok(())
    }
}

/// What was injected, counted as it happened.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FaultLog {
    pub packets_dropped: u64,
    pub bytes_dropped: u64,
    pub short_packets: u64,
    /// Bytes cut off short packets.
    pub bytes_cut: u64,
    pub stalls: u64,
    pub disconnects: u64,
    pub edges_removed: u64,
    pub edges_duplicated: u64,
    /// Trigger edges removed because their channel's trigger-in is disabled (a setting, not a
    /// fault; counted so nothing disappears silently).
    pub edges_filtered: u64,
    pub frames_dropped: u64,
    /// Packets or frames lost because the consumer held every pool buffer (back-pressure, not
    /// an injected fault).
    pub pool_exhausted: u64,
}
