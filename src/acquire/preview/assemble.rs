//! The assembler: the tap's events and frames → frames whose events are complete.
//!
//! It keeps the recent events (the tap's packets, dropped whole once no frame, waiting or still
//! to come, needs them: [`EventWindow`], [`MAX_KEEP_US`]), feeds strobe edges and frame stamps to [`LiveSync`], and hands a frame to the
//! correction queue once its window is known and the event stream has passed its last row's
//! exposure end (every event of the frame has then arrived: the decoder delivers events in time
//! order). The queue drops its oldest frame when full; drops are counted.
use std::collections::VecDeque;
use std::sync::atomic::Ordering::Relaxed;
use std::time::{Duration, Instant};

use crossbeam_channel::{Receiver, RecvTimeoutError};
use evshutter_rig::device::{FrameInfo, Image};
use evshutter_rig::events::EventBuffer;

use super::window::EventWindow;
use evshutter_rig::Geometry;

use super::hub::{lock, Hub};
use super::live_sync::{ClockSource, Decision, LiveSync};
use super::queue::DropOldest;
use super::settings::Settings;
use crate::acquire::recorder::{TapDrops, TapMsg};
use crate::correct::alignment::EventToFrame;
use crate::correct::Contrast;
use crate::image::Transfer;
use crate::timing::RowTiming;

/// What the stream is, for the preview.
#[derive(Clone, Debug)]
pub struct StreamInfo {
    pub event_geometry: Geometry,
    /// `None`: events only (the event image alone is shown).
    pub frame: Option<FrameDesc>,
    pub clock: ClockSource,
}

#[derive(Clone, Debug)]
pub struct FrameDesc {
    pub width: usize,
    pub height: usize,
    /// `Some(readout)`: a rolling shutter, corrected; `None`: a global shutter, overlaid.
    pub readout_us: Option<i64>,
    /// Per-row exposure when there is no strobe to measure it, µs.
    pub exposure_us: Option<i64>,
    pub transfer: Transfer,
    pub alignment: EventToFrame,
    /// Contrast thresholds and log ε (needed for a rolling shutter).
    pub contrast: Option<(Contrast, f32)>,
}

/// A frame whose events are complete.
pub struct Job {
    pub seq: u64,
    pub info: FrameInfo,
    pub image: Option<Image>,
    /// Row timing on the event clock (a GS frame: readout 0).
    pub timing: Option<RowTiming>,
    pub events: EventBuffer,
    pub settings: Settings,
    pub complete_at: Instant,
    /// Events before the frame's end were still missing (the stream stalled).
    pub incomplete: bool,
}

struct Pending {
    info: FrameInfo,
    image: Image,
    arrived: Instant,
}

/// How long a frame waits for its events or edges before it goes with what is there.
const MAX_WAIT: Duration = Duration::from_millis(500);
/// Event time kept behind the newest event, µs (at least; frames' spans widen it).
const KEEP_US: i64 = 600_000;
/// Event time kept behind the newest event while frames lag behind it, µs at the most: the
/// events a frame still to come may need (from the start of the last frame's window on) stay
/// until then. A frame's source can fall behind its event stream when the two share starved
/// cores: replaying a 970×625 sequence with 380 k events per frame while `warp` ran, frames
/// arrived 0.6 s behind their events, and with [`KEEP_US`] alone three frames of 60 lost the
/// start of their windows (or all of it) yet counted as complete. A frame arriving further
/// behind than this finds the start of its events dropped and is marked incomplete.
const MAX_KEEP_US: i64 = 2_000_000;
/// Events-only sources: one event image per this much event time.
const EVENT_FRAME_US: i64 = 33_333;

pub fn assemble(
    info: &StreamInfo,
    rx: Receiver<TapMsg>,
    drops: &TapDrops,
    queue: &DropOldest<Job>,
    hub: &Hub,
) {
    let mut sync = LiveSync::new(
        info.clock.clone(),
        info.frame.as_ref().map_or(0, |f| {
            let e = f.exposure_us.unwrap_or(0);
            if e > 0 {
                e + f.readout_us.unwrap_or(0)
            } else {
                0
            }
        }),
    );
    let mut events = EventWindow::default();
    let mut watermark = i64::MIN;
    let mut pending: VecDeque<Pending> = VecDeque::new();
    let mut arrivals: VecDeque<Instant> = VecDeque::new();
    let mut ended = false;
    let mut seq = 0u64;
    let mut next_event_frame: Option<i64> = None;
    // The start of the last frame's window: no later frame needs an earlier event.
    let mut last_lo: Option<i64> = None;
    let span_us = info.frame.as_ref().map_or(EVENT_FRAME_US, |f| {
        f.readout_us.unwrap_or(0) + f.exposure_us.unwrap_or(0) + 50_000
    });
    loop {
        match rx.recv_timeout(Duration::from_millis(20)) {
            Ok(TapMsg::Events {
                events: e,
                triggers,
            }) => {
                lock(&hub.stats).events.add(e.len() as u64);
                sync.add_triggers(&triggers);
                if let Some(&t) = e.t.last() {
                    watermark = watermark.max(t);
                }
                if let Some(t) = triggers.iter().map(|t| t.t).max() {
                    watermark = watermark.max(t);
                }
                events.push(e);
            }
            Ok(TapMsg::Frame { info: fi, image }) => {
                lock(&hub.stats).frames_in.add(1);
                let now = Instant::now();
                arrivals.push_back(now);
                if arrivals.len() > 16 {
                    arrivals.pop_front();
                }
                hub.frame_interval_us
                    .store(median_interval_us(&arrivals), Relaxed);
                sync.add_frame(fi.id, fi.device_ns);
                pending.push_back(Pending {
                    info: fi,
                    image,
                    arrived: now,
                });
            }
            Ok(TapMsg::End { why }) => {
                ended = true;
                tracing::info!("preview: the stream ended ({why})");
            }
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => ended = true,
        }
        {
            let mut s = lock(&hub.stats);
            s.tap_dropped_batches = drops.event_batches.load(Relaxed);
            s.tap_dropped_events = drops.events.load(Relaxed);
            s.tap_dropped_frames = drops.frames.load(Relaxed);
        }
        let recent = watermark.saturating_sub(KEEP_US.max(2 * span_us));
        let mut oldest_needed = match &info.frame {
            // Until the next frame comes, keep what it may need (none has come yet: as much
            // as is ever kept).
            Some(_) => recent
                .min(last_lo.unwrap_or(i64::MIN))
                .max(watermark.saturating_sub(MAX_KEEP_US.max(2 * span_us))),
            None => recent,
        };
        match &info.frame {
            None => {
                // Events only: one event image per EVENT_FRAME_US of event time.
                let Some(first) = events.first_t() else {
                    if ended {
                        break;
                    }
                    continue;
                };
                let mut t = *next_event_frame.get_or_insert(first + EVENT_FRAME_US);
                while t <= watermark || (ended && t <= watermark + EVENT_FRAME_US) {
                    seq += 1;
                    let ev = events.time_range(t - EVENT_FRAME_US, t);
                    let job = Job {
                        seq,
                        info: FrameInfo {
                            id: seq,
                            device_ns: t * 1000,
                            host_ns: 0,
                            layout: evshutter_rig::device::ImageLayout::new(
                                0,
                                0,
                                evshutter_rig::device::PixelFormat::Mono8,
                            ),
                            lost_before: 0,
                        },
                        image: None,
                        timing: None,
                        events: ev,
                        settings: hub.settings(),
                        complete_at: Instant::now(),
                        incomplete: false,
                    };
                    enqueue(queue, job, hub);
                    t += EVENT_FRAME_US;
                }
                next_event_frame = Some(t);
                if ended {
                    break;
                }
            }
            Some(desc) => {
                while let Some(front) = pending.front() {
                    let waited = front.arrived.elapsed() > MAX_WAIT;
                    let decision =
                        sync.decide(front.info.id, front.info.device_ns, watermark, ended);
                    let window = match decision {
                        Decision::Ready(w) => w,
                        Decision::Wait if !waited => break,
                        Decision::Wait | Decision::Unsynced => {
                            lock(&hub.stats).skipped_unsynced += 1;
                            pending.pop_front();
                            continue;
                        }
                    };
                    let timing = match desc.readout_us {
                        Some(r) => {
                            // Live windows are strobe spans, or built like them
                            // (`LiveSync`: exposure + readout, 0 for a sharp frame).
                            crate::acquire::sequence_setup::frame_timing(
                                &window,
                                desc.height as u32,
                                r,
                                crate::acquire::sequence_setup::WindowMeaning::StrobeSpan,
                            )
                        }
                        None => {
                            RowTiming::global(desc.height as u32, window.mid_t(), window.len_us())
                                .map_err(crate::acquire::sequence_setup::SetupError::from)
                        }
                    };
                    let timing = match timing {
                        Ok(t) => t,
                        Err(e) => {
                            let mut s = lock(&hub.stats);
                            s.skipped_unsynced += 1;
                            s.last_error = Some(format!("frame {}: {e}", front.info.id));
                            drop(s);
                            pending.pop_front();
                            continue;
                        }
                    };
                    // The span `evshutter correct` reads: every row's exposure, and t_ref
                    // (always between the first and the last row's mid-exposure).
                    let (s0, s1) = timing.span_us();
                    let lo = s0.min(timing.first_row_mid_us);
                    let mut hi = s1.max(timing.last_row_mid_us());
                    let (lo, hi) = if desc.readout_us.is_none() {
                        // A GS overlay: at least 10 ms of events around the exposure.
                        let pad = (10_000 - (hi - lo)).max(0) / 2;
                        hi += pad;
                        (lo - pad, hi)
                    } else {
                        (lo, hi)
                    };
                    let complete = watermark > hi;
                    if !(complete || ended || waited) {
                        oldest_needed = oldest_needed.min(lo);
                        break;
                    }
                    // Events of this window already dropped: it arrived more than
                    // MAX_KEEP_US behind them.
                    let truncated = events.dropped_through().is_some_and(|t| t >= lo);
                    let p = pending.pop_front().expect("front exists");
                    last_lo = Some(lo);
                    seq += 1;
                    let job = Job {
                        seq,
                        info: p.info,
                        image: Some(p.image),
                        timing: Some(timing),
                        events: events.time_range(lo, hi + 1),
                        settings: hub.settings(),
                        complete_at: Instant::now(),
                        incomplete: !complete || truncated,
                    };
                    if job.incomplete {
                        lock(&hub.stats).events_incomplete += 1;
                    }
                    enqueue(queue, job, hub);
                }
                if ended && pending.is_empty() {
                    break;
                }
            }
        }
        lock(&hub.stats).sync = sync.state();
        // Drop the packets no frame still needs ([`EventWindow`]: nothing is moved).
        events.drop_before(oldest_needed);
    }
    lock(&hub.stats).sync = sync.state();
    queue.close();
}

fn enqueue(queue: &DropOldest<Job>, job: Job, hub: &Hub) {
    let dropped = queue.push(job);
    if !dropped.is_empty() {
        let mut s = lock(&hub.stats);
        s.skipped_queue += dropped.len() as u64;
        tracing::debug!(
            frames = dropped.len(),
            "preview: correction behind, oldest frames skipped"
        );
    }
}

fn median_interval_us(arrivals: &VecDeque<Instant>) -> u64 {
    let mut d: Vec<u64> = arrivals
        .iter()
        .zip(arrivals.iter().skip(1))
        .map(|(a, b)| b.duration_since(*a).as_micros() as u64)
        .collect();
    if d.is_empty() {
        return 0;
    }
    let mid = d.len() / 2;
    *d.select_nth_unstable(mid).1
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::acquire::preview::settings::{MethodChoice, TRef};
    use crate::acquire::recorder::tap;
    use crate::correct::Method;
    use evshutter_rig::device::{ImageLayout, PixelFormat};

    const W: usize = 16;
    const H: usize = 8;

    /// An event every ms of `[0, to_us)` (10 ms packets), then a frame whose exposure starts at
    /// `frame_us` (10 ms readout, 2 ms exposure), then the end: the frame comes `to_us −
    /// frame_us` behind its events, as from a starved frame source. Returns the frame's job and
    /// the frames counted incomplete.
    fn late_frame(frame_us: i64, to_us: i64) -> (Job, u64) {
        let geometry = Geometry::new(W as u16, H as u16);
        let info = StreamInfo {
            event_geometry: geometry,
            frame: Some(FrameDesc {
                width: W,
                height: H,
                readout_us: Some(10_000),
                exposure_us: Some(2_000),
                transfer: Transfer::Linear,
                alignment: EventToFrame::identity(geometry, W, H).unwrap(),
                contrast: Some((Contrast::symmetric(0.2), 1e-3)),
            }),
            clock: ClockSource::DeviceIsEvent,
        };
        let (tx, rx, drops) = tap(1024);
        for start in (0..to_us).step_by(10_000) {
            let mut packet = EventBuffer::new();
            for t in (start..(start + 10_000).min(to_us)).step_by(1000) {
                packet.push(1, 1, t, true);
            }
            tx.offer_events(&packet, &[]);
        }
        let layout = ImageLayout::new(W as u32, H as u32, PixelFormat::Mono8);
        let image = Image::new(layout, vec![0; W * H]).unwrap();
        let frame = FrameInfo {
            id: 0,
            device_ns: frame_us * 1000,
            host_ns: 0,
            layout,
            lost_before: 0,
        };
        tx.offer_image(frame, image);
        tx.end("done".into());
        let settings = Settings {
            method: MethodChoice::Fixed(Method::Integrate),
            t_ref: TRef::Middle,
        };
        let hub = Hub::new(settings, H as u32, 1, serde_json::json!({}));
        let queue = DropOldest::new(4);
        assemble(&info, rx, &drops, &queue, &hub);
        let job = queue.pop().expect("the frame is handed on");
        let incomplete = lock(&hub.stats).events_incomplete;
        (job, incomplete)
    }

    #[test]
    fn a_frame_behind_its_events_gets_them_all() {
        // 1.4 s behind: more than the 600 ms kept behind the newest event when frames are on
        // time (which left this frame without a single event, counted complete).
        let (job, incomplete) = late_frame(100_000, 1_500_000);
        let timing = job.timing.unwrap();
        let (s0, s1) = timing.span_us();
        let (lo, hi) = (
            s0.min(timing.first_row_mid_us),
            s1.max(timing.last_row_mid_us()),
        );
        let expected: Vec<i64> = (0..1_500_000)
            .step_by(1000)
            .filter(|t| (lo..=hi).contains(t))
            .collect();
        assert!(expected.len() >= 12, "{lo}..={hi}");
        assert_eq!(job.events.t, expected);
        assert!(!job.incomplete);
        assert_eq!(incomplete, 0);
    }

    #[test]
    fn a_frame_further_behind_than_the_window_keeps_is_marked_incomplete() {
        let (job, incomplete) = late_frame(100_000, 100_000 + MAX_KEEP_US + 500_000);
        assert!(job.incomplete, "{} events", job.events.len());
        assert_eq!(incomplete, 1);
    }
}
