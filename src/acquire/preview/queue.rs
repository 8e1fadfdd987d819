//! The bounded hand-off between the assembler and the correction workers: when it is full, the
//! oldest pending frame is dropped (and counted by the caller) — the preview shows the newest
//! frames late rather than every frame later and later.
use std::collections::VecDeque;
use std::sync::{Condvar, Mutex};

pub struct DropOldest<T> {
    state: Mutex<State<T>>,
    ready: Condvar,
    capacity: usize,
}

struct State<T> {
    items: VecDeque<T>,
    closed: bool,
}

impl<T> DropOldest<T> {
    pub fn new(capacity: usize) -> Self {
        Self {
            state: Mutex::new(State {
                items: VecDeque::new(),
                closed: false,
            }),
            ready: Condvar::new(),
            capacity: capacity.max(1),
        }
    }

    /// Queues `item`; returns the items dropped to make room (oldest first).
    pub fn push(&self, item: T) -> Vec<T> {
        let mut s = self.state.lock().unwrap_or_else(|e| e.into_inner());
        let mut dropped = Vec::new();
        while s.items.len() >= self.capacity {
            dropped.extend(s.items.pop_front());
        }
        s.items.push_back(item);
        self.ready.notify_one();
        dropped
    }

    /// The oldest item, waiting for one; `None` once closed and empty.
    pub fn pop(&self) -> Option<T> {
        let mut s = self.state.lock().unwrap_or_else(|e| e.into_inner());
        loop {
            if let Some(v) = s.items.pop_front() {
                return Some(v);
            }
            if s.closed {
                return None;
            }
            s = self.ready.wait(s).unwrap_or_else(|e| e.into_inner());
        }
    }

    /// No more items will be pushed; waiting workers finish what is queued, then stop.
    pub fn close(&self) {
        self.state.lock().unwrap_or_else(|e| e.into_inner()).closed = true;
        self.ready.notify_all();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn full_queue_drops_the_oldest() {
        let q = DropOldest::new(2);
        assert!(q.push(1).is_empty());
        assert!(q.push(2).is_empty());
        assert_eq!(q.push(3), vec![1]);
        q.close();
        assert_eq!((q.pop(), q.pop(), q.pop()), (Some(2), Some(3), None));
    }
}
