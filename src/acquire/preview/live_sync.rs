//! Trigger sync while the stream runs: each frame's exposure window on the event clock from
//! the strobe edges seen so far, with the recorder's sync ([`sync_frames`]) run over the last
//! frames and edges. A frame whose edges have not arrived waits; once the event stream is past
//! where they should be, the clock model's prediction stands in (as after a recording).
//! Without a strobe line the frame clock is mapped by a calibration's clock relation, or taken
//! as the event clock (simulated sequences without a strobe stamp frames on the event clock).
use std::collections::VecDeque;

use evshutter_rig::events::TriggerEvent;
use evshutter_rig::sync::{sync_frames, ExposureWindow, FrameStamp, SyncConfig, WindowOrigin};

use super::stats::SyncState;
use crate::acquire::calibrate::TimeCalibration;

/// Frames and strobe edges kept for the sliding sync.
const KEEP_FRAMES: usize = 48;
const KEEP_EDGES: usize = 4 * KEEP_FRAMES;

/// How frame times reach the event clock.
#[derive(Clone, Debug)]
pub enum ClockSource {
    /// The GS camera's exposure strobe on this trigger channel.
    Strobe { channel: u8, config: SyncConfig },
    /// `event time = frame time + offset + drift·(frame time − reference)`.
    Calibration(TimeCalibration),
    /// Frame device times are event times (simulated sequences without a strobe).
    DeviceIsEvent,
}

/// A frame's window, or not yet.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Decision {
    Ready(ExposureWindow),
    Wait,
    /// No window can be given (sync failed and the stream has moved on).
    Unsynced,
}

pub struct LiveSync {
    source: ClockSource,
    /// Exposure length without a strobe (the frame sensor's `exposure_us`; 0 if unknown), plus
    /// the readout for a rolling shutter: the window the strobe would show.
    window_len_us: i64,
    edges: VecDeque<TriggerEvent>,
    stamps: VecDeque<FrameStamp>,
    edges_seen: u64,
    /// Set when a new edge or frame arrived since the last sync.
    dirty: bool,
    last: Option<(Vec<(u64, ExposureWindow)>, SyncState)>,
}

impl LiveSync {
    pub fn new(source: ClockSource, window_len_us: i64) -> Self {
        Self {
            source,
            window_len_us,
            edges: VecDeque::new(),
            stamps: VecDeque::new(),
            edges_seen: 0,
            dirty: true,
            last: None,
        }
    }

    pub fn add_triggers(&mut self, triggers: &[TriggerEvent]) {
        let ClockSource::Strobe { channel, .. } = self.source else {
            return;
        };
        for t in triggers.iter().filter(|t| t.channel == channel) {
            if self.edges.len() == KEEP_EDGES {
                self.edges.pop_front();
            }
            self.edges.push_back(*t);
            self.edges_seen += 1;
            self.dirty = true;
        }
    }

    pub fn add_frame(&mut self, id: u64, device_ns: i64) {
        let s = FrameStamp {
            id,
            device_t: device_ns.div_euclid(1000),
        };
        if self
            .stamps
            .back()
            .is_some_and(|b| b.id >= s.id || b.device_t >= s.device_t)
        {
            // Out of order (a camera restart): start over rather than feed sync a bad list.
            self.stamps.clear();
        }
        if self.stamps.len() == KEEP_FRAMES {
            self.stamps.pop_front();
        }
        self.stamps.push_back(s);
        self.dirty = true;
    }

    /// The window of frame `id` (added with [`Self::add_frame`]) given that every event and
    /// edge before `watermark_us` has arrived; `ended`: nothing more will.
    pub fn decide(&mut self, id: u64, device_ns: i64, watermark_us: i64, ended: bool) -> Decision {
        let device_us = device_ns.div_euclid(1000);
        let fixed = |start: i64, len: i64| {
            Decision::Ready(ExposureWindow {
                start,
                end: start + len,
                origin: WindowOrigin::Predicted,
            })
        };
        match &self.source {
            ClockSource::DeviceIsEvent => fixed(device_us, self.window_len_us),
            ClockSource::Calibration(c) => {
                let d = (device_us - c.reference_us) as f64;
                let t = device_us as f64 + c.offset_us + c.drift_ppm * 1e-6 * d;
                fixed(t.round() as i64, self.window_len_us)
            }
            ClockSource::Strobe { .. } => {
                self.resync();
                let found = self
                    .last
                    .as_ref()
                    .and_then(|(w, _)| w.iter().find(|(i, _)| *i == id).map(|(_, w)| *w));
                match found {
                    Some(w) if w.origin == WindowOrigin::Measured => Decision::Ready(w),
                    // A window with a filled or predicted edge: final once the stream is past
                    // where the missing edge would be.
                    Some(w) if ended || watermark_us > w.end + self.slack_us() => {
                        Decision::Ready(w)
                    }
                    Some(_) => Decision::Wait,
                    None if ended => Decision::Unsynced,
                    None => Decision::Wait,
                }
            }
        }
    }

    /// How far past a window's end the stream must be before a missing edge counts as lost.
    fn slack_us(&self) -> i64 {
        let period = self
            .stamps
            .iter()
            .zip(self.stamps.iter().skip(1))
            .map(|(a, b)| b.device_t - a.device_t)
            .min()
            .unwrap_or(0);
        (period / 2).max(2_000)
    }

    fn resync(&mut self) {
        let ClockSource::Strobe { channel, config } = self.source.clone() else {
            return;
        };
        let (channel, config) = (&channel, &config);
        if !std::mem::take(&mut self.dirty) {
            return;
        }
        let edges: Vec<TriggerEvent> = self.edges.iter().copied().collect();
        let stamps: Vec<FrameStamp> = self.stamps.iter().copied().collect();
        let mut state = SyncState {
            mode: format!("strobe channel {channel}"),
            edges: self.edges_seen,
            ..SyncState::default()
        };
        match sync_frames(&edges, *channel, &stamps, config) {
            Ok(sync) => {
                // Live, the newest frames' edges are often still in flight, and a regular
                // strobe then fits as well shifted by a frame. The first offset measured
                // settles that for the rest of the stream (as host arrival times do for a
                // recording).
                if config.matching.offset_hint_us.is_none() {
                    let mut offsets: Vec<i64> = sync
                        .frames
                        .iter()
                        .filter(|f| f.window.origin == WindowOrigin::Measured && !f.outlier)
                        .map(|f| f.window.start - f.device_t)
                        .collect();
                    if offsets.len() >= 2 {
                        let mid = offsets.len() / 2;
                        let hint = *offsets.select_nth_unstable(mid).1;
                        if let ClockSource::Strobe { config, .. } = &mut self.source {
                            config.matching.offset_hint_us = Some(hint);
                        }
                    }
                }
                let s = &sync.summary;
                state.matched = s.measured;
                state.predicted = s.predicted;
                state.frames = s.frames;
                state.rms_residual_us = Some(sync.clock.rms_us);
                state.max_abs_residual_us = Some(sync.clock.max_abs_us);
                state.offset_us = Some(sync.clock.model.offset_us());
                state.drift_ppm = Some(sync.clock.model.drift_ppm());
                let windows = sync.frames.iter().map(|f| (f.frame_id, f.window)).collect();
                self.last = Some((windows, state));
            }
            Err(e) => {
                state.error = Some(e.to_string());
                let windows = self.last.take().map(|l| l.0).unwrap_or_default();
                self.last = Some((windows, state));
            }
        }
    }

    /// The state to show.
    pub fn state(&self) -> SyncState {
        match (&self.source, &self.last) {
            (ClockSource::Strobe { .. }, Some((_, s))) => s.clone(),
            (ClockSource::Strobe { channel, .. }, None) => SyncState {
                mode: format!("strobe channel {channel}"),
                edges: self.edges_seen,
                error: Some("waiting for frames and strobe edges".into()),
                ..SyncState::default()
            },
            (ClockSource::Calibration(c), _) => SyncState {
                mode: "no strobe: the calibration's clock relation".into(),
                offset_us: Some(c.offset_us),
                drift_ppm: Some(c.drift_ppm),
                rms_residual_us: Some(c.residual_rms_us),
                ..SyncState::default()
            },
            (ClockSource::DeviceIsEvent, _) => SyncState {
                mode: "no strobe: frame device time taken as event time".into(),
                ..SyncState::default()
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 30 Hz strobe, 5 ms high, the frame clock 1 s behind the event clock.
    fn strobe(n: usize) -> (Vec<TriggerEvent>, Vec<(u64, i64)>) {
        let mut edges = Vec::new();
        let mut frames = Vec::new();
        for k in 0..n {
            let start = 2_000_000 + k as i64 * 33_333;
            edges.push(TriggerEvent {
                t: start,
                channel: 0,
                rising: true,
            });
            edges.push(TriggerEvent {
                t: start + 5_000,
                channel: 0,
                rising: false,
            });
            frames.push((10 + k as u64, (start - 1_000_000) * 1000));
        }
        (edges, frames)
    }

    #[test]
    fn strobe_windows_once_edges_arrive() {
        let (edges, frames) = strobe(12);
        // Twelve frames and eleven windows of a regular strobe fit equally well shifted by one
        // frame: the coarse offset (a rig has it from host arrival times) picks the reading.
        let mut config = SyncConfig::default();
        config.matching.offset_hint_us = Some(1_000_000);
        let mut s = LiveSync::new(ClockSource::Strobe { channel: 0, config }, 0);
        for (id, ns) in &frames[..12] {
            s.add_frame(*id, *ns);
        }
        s.add_triggers(&edges[..22]); // frames 10..=20 have both edges
        let d = s.decide(12, frames[2].1, 2_400_000, false);
        assert_eq!(
            d,
            Decision::Ready(ExposureWindow {
                start: 2_066_666,
                end: 2_071_666,
                origin: WindowOrigin::Measured
            })
        );
        // Frame 21's edges are not there yet: it waits, and after the end it gets the
        // prediction.
        assert_eq!(s.decide(21, frames[11].1, 2_370_000, false), Decision::Wait);
        match s.decide(21, frames[11].1, 2_370_000, true) {
            Decision::Ready(w) => {
                assert_eq!(w.origin, WindowOrigin::Predicted);
                assert!((w.start - 2_366_663).abs() <= 3, "{w:?}");
            }
            d => panic!("{d:?}"),
        }
        let st = s.state();
        assert_eq!(st.edges, 22);
        assert!(st.matched >= 10, "{st:?}");
    }

    #[test]
    fn the_first_complete_sync_settles_the_frame_offset() {
        let (edges, frames) = strobe(12);
        let mut s = LiveSync::new(
            ClockSource::Strobe {
                channel: 0,
                config: SyncConfig::default(),
            },
            0,
        );
        // Five frames with all their edges: unambiguous.
        for (id, ns) in &frames[..5] {
            s.add_frame(*id, *ns);
        }
        s.add_triggers(&edges[..10]);
        let Decision::Ready(w) = s.decide(12, frames[2].1, 2_200_000, false) else {
            panic!("frame 12 has both edges");
        };
        assert_eq!((w.start, w.end), (2_066_666, 2_071_666));
        // Then frames arrive ahead of their edges, as they do live.
        for (id, ns) in &frames[5..12] {
            s.add_frame(*id, *ns);
        }
        s.add_triggers(&edges[10..22]);
        let Decision::Ready(w) = s.decide(20, frames[10].1, 2_400_000, false) else {
            panic!("frame 20 has both edges");
        };
        assert_eq!(w.start, 2_000_000 + 10 * 33_333);
        assert_eq!(s.decide(21, frames[11].1, 2_370_000, false), Decision::Wait);
    }

    #[test]
    fn without_strobe_device_time_is_event_time() {
        let mut s = LiveSync::new(ClockSource::DeviceIsEvent, 0);
        s.add_frame(0, 100_000_000);
        let Decision::Ready(w) = s.decide(0, 100_000_000, 0, false) else {
            panic!()
        };
        assert_eq!((w.start, w.end), (100_000, 100_000));
    }
}
