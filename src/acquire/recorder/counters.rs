//! Live counters of a recording, shared by every pipeline thread without locks, so the progress
//! display and the final report read the same numbers the threads wrote.
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
use std::sync::Arc;
use std::time::Instant;

use serde::Serialize;

/// Back-pressure of one bounded queue: how full it got and how long its producer waited.
#[derive(Debug, Default)]
pub struct QueueStats {
    pub name: &'static str,
    pub capacity: u64,
    depth: AtomicU64,
    high_water: AtomicU64,
    sends: AtomicU64,
    /// Sends that found the queue full (the producer then blocked).
    full: AtomicU64,
    blocked_ns: AtomicU64,
}

/// A copy of [`QueueStats`] at one moment.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct QueueSnapshot {
    pub name: &'static str,
    pub capacity: u64,
    pub depth: u64,
    pub high_water: u64,
    pub sends: u64,
    pub full: u64,
    pub blocked_ms: f64,
}

impl QueueStats {
    pub fn new(name: &'static str, capacity: usize) -> Arc<Self> {
        Arc::new(Self {
            name,
            capacity: capacity as u64,
            ..Self::default()
        })
    }

    pub(crate) fn sent(&self, depth: usize) {
        self.sends.fetch_add(1, Relaxed);
        self.depth.store(depth as u64, Relaxed);
        self.high_water.fetch_max(depth as u64, Relaxed);
    }

    pub(crate) fn received(&self, depth: usize) {
        self.depth.store(depth as u64, Relaxed);
    }

    pub(crate) fn blocked(&self, since: Instant) {
        self.full.fetch_add(1, Relaxed);
        self.blocked_ns
            .fetch_add(since.elapsed().as_nanos() as u64, Relaxed);
    }

    pub fn snapshot(&self) -> QueueSnapshot {
        QueueSnapshot {
            name: self.name,
            capacity: self.capacity,
            depth: self.depth.load(Relaxed),
            high_water: self.high_water.load(Relaxed),
            sends: self.sends.load(Relaxed),
            full: self.full.load(Relaxed),
            blocked_ms: self.blocked_ns.load(Relaxed) as f64 * 1e-6,
        }
    }
}

/// Totals counted as data moves through the pipeline.
#[derive(Debug, Default)]
pub struct Counters {
    pub packets: AtomicU64,
    pub packet_bytes: AtomicU64,
    pub events_decoded: AtomicU64,
    pub triggers_decoded: AtomicU64,
    pub events_written: AtomicU64,
    pub triggers_written: AtomicU64,
    pub raw_bytes_written: AtomicU64,
    pub frames_received: AtomicU64,
    pub frames_written: AtomicU64,
    pub overflows: AtomicU64,
    pub packets_lost: AtomicU64,
    pub bytes_lost: AtomicU64,
    pub frames_lost: AtomicU64,
    pub timeouts: AtomicU64,
    /// Latest event time seen by the decoder, µs (for the live display).
    pub last_t_us: AtomicU64,
}

/// A copy of [`Counters`] at one moment.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct CounterSnapshot {
    pub packets: u64,
    pub packet_bytes: u64,
    pub events_decoded: u64,
    pub triggers_decoded: u64,
    pub events_written: u64,
    pub triggers_written: u64,
    pub raw_bytes_written: u64,
    pub frames_received: u64,
    pub frames_written: u64,
    pub overflows: u64,
    pub packets_lost: u64,
    pub bytes_lost: u64,
    pub frames_lost: u64,
    pub timeouts: u64,
}

impl Counters {
    pub fn add(counter: &AtomicU64, n: u64) {
        counter.fetch_add(n, Relaxed);
    }

    pub fn snapshot(&self) -> CounterSnapshot {
        let l = |c: &AtomicU64| c.load(Relaxed);
        CounterSnapshot {
            packets: l(&self.packets),
            packet_bytes: l(&self.packet_bytes),
            events_decoded: l(&self.events_decoded),
            triggers_decoded: l(&self.triggers_decoded),
            events_written: l(&self.events_written),
            triggers_written: l(&self.triggers_written),
            raw_bytes_written: l(&self.raw_bytes_written),
            frames_received: l(&self.frames_received),
            frames_written: l(&self.frames_written),
            overflows: l(&self.overflows),
            packets_lost: l(&self.packets_lost),
            bytes_lost: l(&self.bytes_lost),
            frames_lost: l(&self.frames_lost),
            timeouts: l(&self.timeouts),
        }
    }
}
