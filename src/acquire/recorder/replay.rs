//! `evshutter replay`: a sequence played back through the mock devices exactly as a recorder
//! would see it live, counted and digested, with trigger sync on what came out.
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use evshutter_mock::ReplayOptions;
use evshutter_rig::device::{Acquisition, DeviceError, EventStream, FrameCamera};
use evshutter_rig::events::{EventBuffer, StreamSummary};
use evshutter_rig::formats::TimePolicy;
use evshutter_rig::sequence::FrameRecord;
use serde::Serialize;

use super::counters::{Counters, QueueStats};
use super::error::RecordError;
use super::exposures::{sync_exposures, TriggerSyncReport};
use super::progress::Progress;
use super::report::{write_channels_and_time, write_sync};

const WAIT: Duration = Duration::from_millis(100);

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ReplayReport {
    pub dir: PathBuf,
    pub elapsed_s: f64,
    pub events: u64,
    pub on: u64,
    pub off: u64,
    pub t_first_us: Option<i64>,
    pub t_last_us: Option<i64>,
    pub sum_t_us: String,
    pub digests: BTreeMap<&'static str, String>,
    pub triggers: u64,
    pub triggers_by_channel: BTreeMap<u8, (u64, u64)>,
    pub packets: u64,
    pub bytes: u64,
    pub overflows: u64,
    pub timeouts: u64,
    pub frames: u64,
    pub frames_lost: u64,
    /// How each stream ended.
    pub events_end: String,
    pub frames_end: Option<String>,
    pub sync: TriggerSyncReport,
}

/// Plays the sequence at `dir` through the mock devices with `options` and counts what came out.
pub fn replay_sequence(
    dir: &Path,
    options: &ReplayOptions,
    progress: bool,
) -> Result<ReplayReport, RecordError> {
    let rig = crate::acquire::devices::mock_rig(dir, options)?;
    let manifest = rig.reader.manifest().clone();
    let counters = Counters::default();
    let mut stream = EventStream::new(rig.events, TimePolicy::Monotonic)?;
    let mut frames_cam = rig.frames;
    stream.camera_mut().start()?;
    if let Some(f) = &mut frames_cam {
        f.start()?;
    }
    let start = Instant::now();
    let mut display = Progress::new(progress, "replaying");
    let queues: Vec<std::sync::Arc<QueueStats>> = Vec::new();
    let (ev, fr) = std::thread::scope(|s| {
        let c = &counters;
        let ev = s.spawn(move || drain_events(&mut stream, c));
        let fr = s.spawn(move || frames_cam.as_mut().map(|f| drain_frames(f, c)));
        while !(ev.is_finished() && fr.is_finished()) {
            std::thread::sleep(Duration::from_millis(100));
            display.update(counters.snapshot(), &queues);
        }
        display.finish();
        (ev.join(), fr.join())
    });
    let (summary, triggers, ev_end, stats, ev_offset) = ev.map_err(|_| RecordError::Panicked {
        thread: "event replay",
    })?;
    let fr = fr.map_err(|_| RecordError::Panicked {
        thread: "frame replay",
    })?;
    let (records, frames_lost, fr_end) = match fr {
        Some((r, lost, end)) => (r, lost, Some(end)),
        None => (Vec::new(), 0, None),
    };
    let sync = sync_exposures(&manifest, &records, &triggers, frames_lost, ev_offset).report;
    let d = summary.digests();
    Ok(ReplayReport {
        dir: dir.to_path_buf(),
        elapsed_s: start.elapsed().as_secs_f64(),
        events: summary.events,
        on: summary.on,
        off: summary.off,
        t_first_us: summary.t_first_us,
        t_last_us: summary.t_last_us,
        sum_t_us: (summary.sum_t_us + summary.triggers.sum_t_us).to_string(),
        digests: [("t", d.t), ("x", d.x), ("y", d.y), ("on", d.on)]
            .into_iter()
            .collect(),
        triggers: summary.triggers.count,
        triggers_by_channel: summary.triggers.channels.clone(),
        packets: stats.0,
        bytes: stats.1,
        overflows: stats.2,
        timeouts: stats.3,
        frames: records.len() as u64,
        frames_lost,
        events_end: ev_end,
        frames_end: fr_end,
        sync,
    })
}

type Drained = (
    StreamSummary,
    Vec<evshutter_rig::events::TriggerEvent>,
    String,
    (u64, u64, u64, u64),
    Option<i64>,
);

fn drain_events<C: evshutter_rig::device::EventCamera>(
    stream: &mut EventStream<C>,
    c: &Counters,
) -> Drained {
    let mut summary = StreamSummary::new();
    let mut all_triggers = Vec::new();
    let (mut events, mut triggers) = (EventBuffer::new(), Vec::new());
    let (mut overflows, mut timeouts) = (0, 0);
    let mut offsets = Vec::new();
    let end = loop {
        events.clear();
        triggers.clear();
        match stream.next_events(WAIT, &mut events, &mut triggers) {
            Ok(p) => {
                summary.add_events(events.as_slice());
                summary.add_triggers(&triggers);
                all_triggers.extend_from_slice(&triggers);
                let last = [events.t.last(), triggers.last().map(|t| &t.t)]
                    .into_iter()
                    .flatten()
                    .max();
                if let (Some(&t), true) = (last, offsets.len() < 1 << 16) {
                    offsets.push(t - p.host_ns.div_euclid(1000));
                }
                Counters::add(&c.packets, 1);
                Counters::add(&c.packet_bytes, p.bytes as u64);
                Counters::add(&c.events_decoded, events.len() as u64);
                Counters::add(&c.events_written, events.len() as u64);
            }
            Err(DeviceError::Overflow { lost_packets, .. }) => {
                overflows += 1;
                Counters::add(&c.packets_lost, lost_packets);
            }
            Err(DeviceError::Timeout { .. }) => timeouts += 1,
            Err(DeviceError::EndOfStream { .. }) => break "end of stream".to_string(),
            Err(e) => break e.to_string(),
        }
    };
    stream.finish();
    let _ = stream.camera_mut().stop();
    let s = stream.counts();
    offsets.sort_unstable();
    let offset = offsets.get(offsets.len() / 2).copied();
    (
        summary,
        all_triggers,
        end,
        (s.packets, s.bytes, overflows, timeouts),
        offset,
    )
}

fn drain_frames<F: FrameCamera>(cam: &mut F, c: &Counters) -> (Vec<FrameRecord>, u64, String) {
    let mut out = Vec::new();
    let end = loop {
        match cam.next_frame(WAIT) {
            Ok(f) => {
                Counters::add(&c.frames_received, 1);
                Counters::add(&c.frames_written, 1);
                out.push(FrameRecord {
                    frame_id: f.info.id,
                    exposure: None,
                    device_ns: f.info.device_ns,
                    host_ns: Some(f.info.host_ns),
                    file: String::new(),
                    file_bytes: 0,
                });
            }
            Err(DeviceError::Timeout { .. }) => {}
            Err(DeviceError::EndOfStream { .. }) => break "end of stream".to_string(),
            Err(e) => break e.to_string(),
        }
    };
    let _ = cam.stop();
    let s = cam.stats();
    (out, s.frames_lost + s.frames_lost_no_buffer, end)
}

impl ReplayReport {
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::to_value(self).unwrap_or(serde_json::Value::Null)
    }

    pub fn to_text(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "replayed    {} in {:.2} s",
            self.dir.display(),
            self.elapsed_s
        );
        let _ = writeln!(
            s,
            "events      {} CD ({} on, {} off), {} trigger edges",
            self.events, self.on, self.off, self.triggers
        );
        write_channels_and_time(
            &mut s,
            &self.triggers_by_channel,
            self.t_first_us,
            self.t_last_us,
        );
        let _ = writeln!(s, "sum t       {} µs (CD + triggers)", self.sum_t_us);
        for (k, v) in &self.digests {
            let _ = writeln!(s, "digest {k:<4} {v}");
        }
        let _ = writeln!(
            s,
            "packets     {} ({} bytes), {} overflows, {} timeouts; ended: {}",
            self.packets, self.bytes, self.overflows, self.timeouts, self.events_end
        );
        if let Some(end) = &self.frames_end {
            let _ = writeln!(
                s,
                "frames      {} ({} lost); ended: {end}",
                self.frames, self.frames_lost
            );
        }
        write_sync(&mut s, &self.sync);
        s
    }
}
