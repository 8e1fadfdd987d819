//! Bounded crossbeam channels that account for back-pressure: each send records the queue's
//! depth and, when the queue is full, how long the producer blocked. Blocking (not dropping) is
//! the rule inside the recorder; the only place data may be dropped is a device's own buffer
//! pool, and the device reports that as a counted loss.
use std::sync::Arc;
use std::time::Instant;

use crossbeam_channel::{bounded, Receiver, SendError, Sender, TrySendError};

use super::counters::QueueStats;

/// The sending end of an instrumented queue.
pub struct Tx<T> {
    tx: Sender<T>,
    stats: Arc<QueueStats>,
}

/// The receiving end of an instrumented queue.
pub struct Rx<T> {
    pub(crate) rx: Receiver<T>,
    stats: Arc<QueueStats>,
}

/// A bounded queue of `capacity` items named `name` in reports.
pub fn queue<T>(name: &'static str, capacity: usize) -> (Tx<T>, Rx<T>, Arc<QueueStats>) {
    let (tx, rx) = bounded(capacity);
    let stats = QueueStats::new(name, capacity);
    (
        Tx {
            tx,
            stats: Arc::clone(&stats),
        },
        Rx {
            rx,
            stats: Arc::clone(&stats),
        },
        stats,
    )
}

impl<T> Tx<T> {
    /// Sends, blocking while the queue is full (the time blocked is counted). Fails only when
    /// the receiver is gone.
    pub fn send(&self, value: T) -> Result<(), SendError<T>> {
        match self.tx.try_send(value) {
            Ok(()) => {}
            Err(TrySendError::Disconnected(v)) => return Err(SendError(v)),
            Err(TrySendError::Full(v)) => {
                let since = Instant::now();
                let r = self.tx.send(v);
                self.stats.blocked(since);
                r?;
            }
        }
        self.stats.sent(self.tx.len());
        Ok(())
    }
}

impl<T> Rx<T> {
    /// The next item, or `None` when every sender is gone and the queue is empty.
    pub fn recv(&self) -> Option<T> {
        let v = self.rx.recv().ok();
        self.stats.received(self.rx.len());
        v
    }

    pub(crate) fn note_received(&self) {
        self.stats.received(self.rx.len());
    }
}

impl<T> IntoIterator for Rx<T> {
    type Item = T;
    type IntoIter = RxIter<T>;
    fn into_iter(self) -> RxIter<T> {
        RxIter(self)
    }
}

/// Drains an [`Rx`] until its senders are gone.
pub struct RxIter<T>(Rx<T>);

impl<T> Iterator for RxIter<T> {
    type Item = T;
    fn next(&mut self) -> Option<T> {
        self.0.recv()
    }
}
