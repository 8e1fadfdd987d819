//! The durability watermark between the two writer threads.
//!
//! A frame is committed only after every event that reached the recorder before it is durable,
//! so a crash leaves a sequence whole up to its last frame (docs/format.md §7). The synchroniser
//! numbers a checkpoint per frame; the events writer raises the watermark after syncing that
//! checkpoint, and the frames writer waits for it (while the frame is encoded meanwhile).
use std::sync::{Condvar, Mutex};

#[derive(Debug, Default)]
pub struct Watermark {
    state: Mutex<State>,
    changed: Condvar,
}

#[derive(Debug, Default)]
struct State {
    reached: u64,
    /// The events writer stopped (finished or failed): nothing will be raised any more.
    closed: bool,
}

impl Watermark {
    /// Checkpoint `seq` is durable.
    pub fn raise(&self, seq: u64) {
        let mut s = self.state.lock().unwrap_or_else(|e| e.into_inner());
        s.reached = s.reached.max(seq);
        self.changed.notify_all();
    }

    /// No checkpoint will be raised any more.
    pub fn close(&self) {
        let mut s = self.state.lock().unwrap_or_else(|e| e.into_inner());
        s.closed = true;
        self.changed.notify_all();
    }

    /// Waits until checkpoint `seq` is durable; `false` if it never will be.
    pub fn wait_for(&self, seq: u64) -> bool {
        let mut s = self.state.lock().unwrap_or_else(|e| e.into_inner());
        while s.reached < seq && !s.closed {
            s = self.changed.wait(s).unwrap_or_else(|e| e.into_inner());
        }
        s.reached >= seq
    }
}
