//! What the recording pipeline's threads share: how the recording runs ([`RecordConfig`]) and
//! its state ([`Shared`]: counters, stop flags, watermark, losses). Every stage imports it
//! from here, so no stage file depends on another's state.
use std::sync::atomic::{AtomicBool, AtomicI64};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use evshutter_rig::sequence::{LossRecord, WriterOptions};

use super::counters::Counters;
use super::tap::Tap;
use super::watermark::Watermark;

/// How a recording runs.
#[derive(Clone, Debug)]
pub struct RecordConfig {
    pub writer: WriterOptions,
    /// Stop after this much event time from the first event, µs (`None`: until the devices end).
    pub duration_us: Option<i64>,
    /// How long one device call waits before the reader checks for a stop.
    pub poll: Duration,
    /// A device that delivers nothing for this long stops the recording with an error.
    pub stall_limit: Duration,
    /// Capacity of each queue, items (packets, batches, frames).
    pub queue_capacity: usize,
    /// Show the live display (and log progress).
    pub progress: bool,
    /// Store an EVT 3.0 camera's bytes as they came (with the decoder's state restated at
    /// index points) instead of re-encoding the decoded events: a copy instead of an encode
    /// per event. Both give the same events; `false` re-encodes everything.
    pub store_camera_bytes: bool,
    /// Set from outside (e.g. by Ctrl-C) to end the recording cleanly: the devices stop, the
    /// queues drain, and the sequence is finished as if the devices had ended.
    pub interrupt: Option<Arc<AtomicBool>>,
    /// A copy of every event batch and frame for a live consumer (`evshutter preview`),
    /// offered without blocking: the recording never waits for it.
    pub tap: Option<Tap>,
}

impl Default for RecordConfig {
    fn default() -> Self {
        Self {
            writer: WriterOptions::default(),
            duration_us: None,
            poll: Duration::from_millis(100),
            stall_limit: Duration::from_secs(5),
            queue_capacity: 64,
            progress: false,
            store_camera_bytes: true,
            interrupt: None,
            tap: None,
        }
    }
}

/// What every pipeline thread shares: the configuration, the counters, the stop flags, the
/// watermark and the losses.
pub struct Shared {
    pub config: RecordConfig,
    pub counters: Counters,
    /// Set to stop the device readers (duration reached, a device or writer failed).
    pub stop: AtomicBool,
    /// Host time (the devices' shared host clock) of the duration cut; later frames are not
    /// part of the recording.
    pub stop_host_ns: AtomicI64,
    pub watermark: Watermark,
    pub losses: Mutex<Vec<LossRecord>>,
    /// Per packet: its last event time minus its host arrival time, µs (a coarse link from
    /// the host clock to the event clock, for trigger sync's offset hint).
    pub event_minus_host_us: Mutex<Vec<i64>>,
}

impl Shared {
    /// A fresh context: no counts, nothing stopped, no losses.
    pub fn new(config: &RecordConfig) -> Self {
        Self {
            config: config.clone(),
            counters: Counters::default(),
            stop: AtomicBool::new(false),
            stop_host_ns: AtomicI64::new(i64::MAX),
            watermark: Watermark::default(),
            losses: Mutex::new(Vec::new()),
            event_minus_host_us: Mutex::new(Vec::new()),
        }
    }
}
