//! The final report of a recording: what was written (the acknowledged data), what each device
//! delivered and lost, back-pressure per queue, every loss, and trigger sync.
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::PathBuf;

use evshutter_rig::device::{FrameStats, PacketStats};
use evshutter_rig::sequence::{Digests, LossRecord};
use serde::Serialize;

use super::counters::{CounterSnapshot, QueueSnapshot};
use super::exposures::TriggerSyncReport;
use super::readers::DeviceEnd;

/// What the sequence holds: everything counted here is durable on disk.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Written {
    pub events: u64,
    pub on_events: u64,
    pub triggers: u64,
    /// Rising and falling edges per channel.
    pub triggers_by_channel: BTreeMap<u8, (u64, u64)>,
    pub frames: u64,
    pub t_first_us: Option<i64>,
    pub t_last_us: Option<i64>,
    pub raw_bytes: u64,
    pub index_entries: u64,
    pub digests: Option<Digests>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EventDeviceReport {
    pub name: String,
    pub end: DeviceEnd,
    pub packets: u64,
    pub bytes: u64,
    pub overflows: u64,
    pub packets_lost: u64,
    pub bytes_lost: u64,
    pub short_packets: u64,
    pub timeouts: u64,
}

impl EventDeviceReport {
    pub fn new(name: String, end: DeviceEnd, s: &PacketStats) -> Self {
        Self {
            name,
            end,
            packets: s.packets,
            bytes: s.bytes,
            overflows: s.overflows,
            packets_lost: s.packets_lost,
            bytes_lost: s.bytes_lost,
            short_packets: s.short_packets,
            timeouts: s.timeouts,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FrameDeviceReport {
    pub name: String,
    pub end: DeviceEnd,
    pub frames: u64,
    pub frames_lost: u64,
    pub frames_lost_no_buffer: u64,
    pub timeouts: u64,
}

impl FrameDeviceReport {
    pub fn new(name: String, end: DeviceEnd, s: &FrameStats) -> Self {
        Self {
            name,
            end,
            frames: s.frames,
            frames_lost: s.frames_lost,
            frames_lost_no_buffer: s.frames_lost_no_buffer,
            timeouts: s.timeouts,
        }
    }
}

/// The report of one recording.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RecordReport {
    pub out: PathBuf,
    /// The manifest is marked complete (the recording ended and every file was synced).
    pub complete: bool,
    /// Why the recording stopped early with an error (a device failed, a write failed).
    pub error: Option<String>,
    pub elapsed_s: f64,
    /// `events.raw` bytes written per second of wall time.
    pub raw_mb_per_s: f64,
    pub written: Written,
    pub event_device: EventDeviceReport,
    pub frame_device: Option<FrameDeviceReport>,
    pub counters: CounterSnapshot,
    pub queues: Vec<QueueSnapshot>,
    pub losses: Vec<LossRecord>,
    /// Items received but not stored because a writer had failed (never acknowledged).
    pub events_discarded: u64,
    pub frames_discarded: u64,
    /// Frames delivered after the duration cut (outside the recording; not a loss).
    pub frames_after_stop: u64,
    pub sync: TriggerSyncReport,
}

impl RecordReport {
    /// Total count per loss kind (`source/kind` → count).
    pub fn loss_totals(&self) -> BTreeMap<String, u64> {
        let mut m = BTreeMap::new();
        for l in &self.losses {
            *m.entry(format!("{}/{}", l.source, l.kind)).or_insert(0) += l.count;
        }
        m
    }

    pub fn to_json(&self) -> serde_json::Value {
        serde_json::to_value(self).unwrap_or(serde_json::Value::Null)
    }

    pub fn to_text(&self) -> String {
        let mut s = String::new();
        let w = &self.written;
        let _ = writeln!(s, "sequence    {}", self.out.display());
        let _ = writeln!(
            s,
            "status      {}{}",
            if self.complete {
                "complete"
            } else {
                "INCOMPLETE"
            },
            self.error
                .as_ref()
                .map_or(String::new(), |e| format!(" (stopped: {e})"))
        );
        let _ = writeln!(
            s,
            "written     {} CD events ({} on, {} off), {} trigger edges, {} frames",
            w.events,
            w.on_events,
            w.events - w.on_events,
            w.triggers,
            w.frames
        );
        write_channels_and_time(&mut s, &w.triggers_by_channel, w.t_first_us, w.t_last_us);
        let _ = writeln!(
            s,
            "events.raw  {} bytes, {} index entries; {:.1} MB/s over {:.2} s",
            w.raw_bytes, w.index_entries, self.raw_mb_per_s, self.elapsed_s
        );
        if let Some(d) = &w.digests {
            let _ = writeln!(
                s,
                "digest t    {}\ndigest x    {}\ndigest y    {}\ndigest on   {}",
                d.t, d.x, d.y, d.on
            );
        }
        let e = &self.event_device;
        let _ = writeln!(
            s,
            "event cam   {}: {} packets, {} bytes; {} overflows ({} packets, {} bytes lost), {} timeouts; ended: {}",
            e.name, e.packets, e.bytes, e.overflows, e.packets_lost, e.bytes_lost, e.timeouts, e.end
        );
        if let Some(f) = &self.frame_device {
            let _ = writeln!(
                s,
                "frame cam   {}: {} frames; {} lost, {} lost for want of a buffer, {} timeouts; ended: {}",
                f.name, f.frames, f.frames_lost, f.frames_lost_no_buffer, f.timeouts, f.end
            );
        }
        for q in &self.queues {
            let _ = writeln!(
                s,
                "queue       {:<8} high water {}/{}, full {} times, blocked {:.1} ms",
                q.name, q.high_water, q.capacity, q.full, q.blocked_ms
            );
        }
        write_losses(&mut s, &self.losses);
        if self.events_discarded + self.frames_discarded > 0 {
            let _ = writeln!(
                s,
                "not stored  {} events, {} frames (after a write failure; never acknowledged)",
                self.events_discarded, self.frames_discarded
            );
        }
        write_sync(&mut s, &self.sync);
        s
    }
}

/// The per-channel trigger lines and the time range, as `record`, `replay` and `info` print them.
pub(crate) fn write_channels_and_time(
    s: &mut String,
    channels: &BTreeMap<u8, (u64, u64)>,
    t_first_us: Option<i64>,
    t_last_us: Option<i64>,
) {
    for (ch, (r, f)) in channels {
        let _ = writeln!(s, "  channel {ch:<3} {r} rising, {f} falling");
    }
    if let (Some(a), Some(b)) = (t_first_us, t_last_us) {
        let _ = writeln!(
            s,
            "time        {a} … {b} µs ({:.3} s)",
            (b - a) as f64 * 1e-6
        );
    }
}

pub(crate) fn write_sync(s: &mut String, sync: &TriggerSyncReport) {
    if let Some(f) = &sync.frames {
        let c = &f.clock;
        let _ = writeln!(
            s,
            "sync        strobe channel {}: {} frames, {} windows; {} measured, {} filled, {} predicted ({} outside the events); {} dropped frames, {} duplicate edges, {} filled edges, {} unpaired",
            f.channel, f.frames, f.windows, f.measured, f.filled, f.predicted, f.predicted_outside,
            f.dropped_frames, f.duplicate_edges, f.filled_edges, f.unpaired_edges
        );
        let _ = writeln!(
            s,
            "clock       event_t = device_t + {:.1} µs, drift {:+.3} ppm; residuals rms {:.3} µs, max {:.3} µs ({} of {} inliers)",
            c.offset_us, c.drift_ppm, c.rms_residual_us, c.max_abs_residual_us, c.inliers, c.samples
        );
    }
    if let Some(e) = &sync.error {
        let _ = writeln!(s, "sync        {e}");
    }
    for p in &sync.periodic {
        let _ = writeln!(
            s,
            "periodic    channel {}: {} rising edges, period {:.3} µs, {} missing, {} duplicates, {} off grid; residuals rms {:.3} µs, max {:.3} µs",
            p.channel, p.edges, p.period_us, p.missing, p.duplicates, p.off_grid, p.rms_residual_us, p.max_abs_residual_us
        );
    }
}

/// The `losses` lines of a report or a sequence's description: `none`, or one line per loss.
pub(crate) fn write_losses(s: &mut String, losses: &[LossRecord]) {
    if losses.is_empty() {
        let _ = writeln!(s, "losses      none");
    }
    for l in losses {
        let _ = writeln!(
            s,
            "loss        {}/{} ×{}{}: {}",
            l.source,
            l.kind,
            l.count,
            l.t_us.map_or(String::new(), |t| format!(" at {t} µs")),
            l.detail
        );
    }
}
