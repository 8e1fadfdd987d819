//! A tap on the synchroniser: a copy of every event batch and frame for a live consumer (the
//! preview), offered without ever blocking the recording. When the consumer falls behind and
//! the tap's queue is full, the copy is dropped and counted — the recording itself is never
//! slowed and never loses anything because of the tap.
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
use std::sync::Arc;

use crossbeam_channel::{bounded, Receiver, Sender, TrySendError};
use evshutter_rig::device::{Frame, FrameInfo, Image};
use evshutter_rig::events::{EventBuffer, TriggerEvent};

/// What the tap delivers.
pub enum TapMsg {
    /// Decoded events and trigger edges, in stream order.
    Events {
        events: EventBuffer,
        triggers: Vec<TriggerEvent>,
    },
    /// A frame (its pixels copied out of the camera's buffer pool).
    Frame { info: FrameInfo, image: Image },
    /// The devices ended (or the recording stopped): nothing more will come.
    End { why: String },
}

/// Copies dropped because the consumer's queue was full.
#[derive(Debug, Default)]
pub struct TapDrops {
    pub event_batches: AtomicU64,
    pub events: AtomicU64,
    pub frames: AtomicU64,
}

/// The sending side, held by the recording (in [`super::RecordConfig::tap`]).
#[derive(Clone)]
pub struct Tap {
    tx: Sender<TapMsg>,
    drops: Arc<TapDrops>,
}

impl std::fmt::Debug for Tap {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Tap")
            .field("capacity", &self.tx.capacity())
            .field("drops", &self.drops)
            .finish()
    }
}

/// A tap holding up to `capacity` messages, and its receiving end.
pub fn tap(capacity: usize) -> (Tap, Receiver<TapMsg>, Arc<TapDrops>) {
    let (tx, rx) = bounded(capacity.max(1));
    let drops = Arc::new(TapDrops::default());
    (
        Tap {
            tx,
            drops: Arc::clone(&drops),
        },
        rx,
        drops,
    )
}

impl Tap {
    /// Offers a copy of an event batch; never blocks.
    pub fn offer_events(&self, events: &EventBuffer, triggers: &[TriggerEvent]) {
        if events.is_empty() && triggers.is_empty() {
            return;
        }
        if self.tx.is_full() {
            self.count_dropped_events(events.len());
            return;
        }
        let msg = TapMsg::Events {
            events: events.clone(),
            triggers: triggers.to_vec(),
        };
        if let Err(TrySendError::Full(_)) = self.tx.try_send(msg) {
            self.count_dropped_events(events.len());
        }
    }

    /// Offers a copy of a frame; never blocks.
    pub fn offer_frame(&self, frame: &Frame) {
        if self.tx.is_full() {
            self.drops.frames.fetch_add(1, Relaxed);
            return;
        }
        let Ok(view) = frame.image() else {
            self.drops.frames.fetch_add(1, Relaxed);
            return;
        };
        let msg = TapMsg::Frame {
            info: frame.info,
            image: view.to_image(),
        };
        if let Err(TrySendError::Full(_)) = self.tx.try_send(msg) {
            self.drops.frames.fetch_add(1, Relaxed);
        }
    }

    /// Offers a frame already copied out of its camera (benchmarks, tests); never blocks.
    pub fn offer_image(&self, info: FrameInfo, image: Image) {
        if let Err(TrySendError::Full(_)) = self.tx.try_send(TapMsg::Frame { info, image }) {
            self.drops.frames.fetch_add(1, Relaxed);
        }
    }

    /// Says the stream ended; waits for room (the recording is over by then).
    pub fn end(&self, why: String) {
        let _ = self.tx.send(TapMsg::End { why });
    }

    fn count_dropped_events(&self, n: usize) {
        self.drops.event_batches.fetch_add(1, Relaxed);
        self.drops.events.fetch_add(n as u64, Relaxed);
    }
}
