//! The streaming ring: N bulk-IN transfers always in flight on the data endpoint, completed
//! buffers handed to the consumer in order, loss made visible (reference notes §6).
//!
//! One thread owns the [`BulkInQueue`]. Every completion is stamped with the host time and
//! sent to the consumer, and a fresh buffer from a bounded [`BufferPool`] is submitted in its
//! place, so the device never waits for the host. When the consumer holds every buffer (it is
//! too slow), there is nowhere to put the data: the completed transfer is resubmitted as is,
//! its bytes dropped and counted (neuromorphic-drivers' "clutch"), and the next packet handed
//! out carries the loss, so the consumer reports an overflow *where* the gap is and resets its
//! decoder. Nothing is ever dropped silently and the ring never blocks on the consumer.
//!
//! Transfer endings: a timeout keeps the bytes received and resubmits (OpenEB); a zero-length
//! transfer is resubmitted and not delivered; a STALL clears the halt and resubmits every
//! transfer; a disconnect or any other error delivers the data already received, then ends
//! the stream with that error, so nothing delivered before it is lost.
use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use super::transport::{BulkInQueue, UsbError};
use crate::device::{host_now_ns, BufferPool, PooledBuffer};

/// How often the ring thread looks at its stop flag while no transfer completes.
const POLL: Duration = Duration::from_millis(50);
/// How long shutdown waits for cancelled transfers to come back before giving up on them.
const CANCEL_GRACE: Duration = Duration::from_secs(2);
/// STALLs in a row (no data between them) before the stream is given up.
const MAX_STALLS_IN_A_ROW: u32 = 3;

/// Data lost before a packet (or before the end).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Loss {
    pub packets: u64,
    pub bytes: u64,
}

/// What the ring hands the consumer, in stream order.
#[derive(Debug)]
pub enum RingItem {
    Packet {
        /// Transfer number since start, counting discarded transfers (zero-length ones are
        /// not counted).
        index: u64,
        host_ns: i64,
        data: PooledBuffer,
        /// Data discarded since the previous packet (the consumer was too slow).
        lost_before: Option<Loss>,
    },
    /// The last item. `error`: why the stream ended (`None`: it was stopped).
    End {
        lost_before: Option<Loss>,
        error: Option<UsbError>,
    },
}

/// The ring's sizes (from [`crate::device::TransferSettings`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RingConfig {
    pub in_flight: usize,
    pub ring_buffers: usize,
    pub buffer_bytes: usize,
}

/// Counters of the transport side, for diagnostics.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RingStats {
    /// Transfers completed with data.
    pub transfers: u64,
    pub bytes: u64,
    /// Transfers that completed empty (resubmitted, not delivered).
    pub zero_length: u64,
    /// Transfers that ended by timeout (their data kept).
    pub timed_out: u64,
    /// Transfers shorter than requested (normal at the end of a burst).
    pub short: u64,
    /// STALLs recovered by a clear-halt.
    pub halts_cleared: u64,
    /// Transfers whose data was discarded because the consumer held every buffer.
    pub discarded_transfers: u64,
    pub discarded_bytes: u64,
    /// Cancelled transfers that never came back at shutdown (left to the OS).
    pub abandoned: u64,
}

/// A running ring: the consumer side.
pub struct Ring {
    rx: Receiver<RingItem>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    stats: Arc<Mutex<RingStats>>,
    pool: BufferPool,
}

impl std::fmt::Debug for Ring {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Ring")
            .field("pool", &self.pool)
            .field("stats", &self.stats())
            .finish()
    }
}

impl Ring {
    /// Clears a halt left on the endpoint (OpenEB does this before every stream), submits
    /// `in_flight` transfers and starts the ring thread.
    pub fn start(mut queue: Box<dyn BulkInQueue>, config: RingConfig) -> Result<Self, UsbError> {
        queue.clear_halt()?;
        let mps = queue.max_packet_size().max(1);
        let len = config.buffer_bytes.max(1).div_ceil(mps) * mps;
        let in_flight = config.in_flight.max(1);
        let pool = BufferPool::new(config.ring_buffers.max(1) + in_flight, len);
        let (tx, rx) = mpsc::channel();
        let stop = Arc::new(AtomicBool::new(false));
        let stats = Arc::new(Mutex::new(RingStats::default()));
        let mut worker = Worker {
            queue,
            pool: pool.clone(),
            tx,
            stop: Arc::clone(&stop),
            stats: Arc::clone(&stats),
            len,
            in_flight,
            inflight: VecDeque::new(),
            index: 0,
            loss: None,
            stalls_in_a_row: 0,
        };
        worker.submit_all();
        let thread = std::thread::Builder::new()
            .name("prophesee-usb-ring".into())
            .spawn(move || worker.run())
            .map_err(|e| UsbError::Other(format!("cannot start the transfer thread: {e}")))?;
        Ok(Self {
            rx,
            stop,
            thread: Some(thread),
            stats,
            pool,
        })
    }

    /// The next item, waiting at most `timeout`. `Err(Disconnected)` only after the end item
    /// was taken (the thread is gone).
    pub fn recv(&self, timeout: Duration) -> Result<RingItem, RecvTimeoutError> {
        self.rx.recv_timeout(timeout)
    }

    /// Stops the ring thread: pending transfers are cancelled, data they had is still
    /// delivered, then the end item. Items already queued stay readable.
    pub fn shutdown(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }

    pub fn stats(&self) -> RingStats {
        *self.stats.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The buffers of the ring (in flight + waiting for the consumer).
    pub fn pool(&self) -> &BufferPool {
        &self.pool
    }
}

impl Drop for Ring {
    fn drop(&mut self) {
        self.shutdown();
    }
}

struct Worker {
    queue: Box<dyn BulkInQueue>,
    pool: BufferPool,
    tx: Sender<RingItem>,
    stop: Arc<AtomicBool>,
    stats: Arc<Mutex<RingStats>>,
    len: usize,
    in_flight: usize,
    /// The pool slots of the transfers in flight, oldest first (their bytes are with the
    /// transport until they complete).
    inflight: VecDeque<PooledBuffer>,
    index: u64,
    loss: Option<Loss>,
    stalls_in_a_row: u32,
}

impl Worker {
    fn stats(&self) -> std::sync::MutexGuard<'_, RingStats> {
        self.stats.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn submit(&mut self, mut slot: PooledBuffer) {
        let buffer = std::mem::take(slot.as_mut_vec());
        self.queue.submit(buffer, self.len);
        self.inflight.push_back(slot);
    }

    fn submit_all(&mut self) {
        while self.inflight.len() < self.in_flight {
            let Some(slot) = self.pool.take() else { break };
            self.submit(slot);
        }
    }

    fn run(mut self) {
        let error = loop {
            if self.stop.load(Ordering::Acquire) {
                break None;
            }
            if self.queue.pending() == 0 {
                // Every buffer is with the consumer and none could be resubmitted (only when
                // in_flight exceeds the pool); wait for one to come back.
                std::thread::sleep(Duration::from_millis(1));
                self.submit_all();
                continue;
            }
            let Some(c) = self.queue.wait_next(POLL) else {
                // Idle: top up transfers a STALL recovery could not resubmit.
                self.submit_all();
                continue;
            };
            let Some(mut slot) = self.inflight.pop_front() else {
                break Some(UsbError::Other(
                    "the transport returned a transfer that was not submitted".into(),
                ));
            };
            *slot.as_mut_vec() = c.buffer;
            match c.status {
                Ok(()) => self.completed(slot),
                Err(UsbError::Timeout) => {
                    self.stats().timed_out += 1;
                    self.completed(slot);
                }
                Err(UsbError::Stall) => {
                    self.deliver(slot);
                    if let Err(e) = self.recover_from_stall() {
                        break Some(e);
                    }
                }
                Err(UsbError::Cancelled) if self.stop.load(Ordering::Acquire) => {
                    self.deliver(slot);
                    break None;
                }
                Err(e) => {
                    self.deliver(slot);
                    break Some(e);
                }
            }
        };
        self.drain_pending();
        let lost_before = self.loss.take();
        let _ = self.tx.send(RingItem::End { lost_before, error });
    }

    /// A transfer that ended normally (or by timeout): hand it on and put a fresh buffer in
    /// flight, or, with no free buffer, discard its data and resubmit it.
    fn completed(&mut self, mut slot: PooledBuffer) {
        if slot.is_empty() {
            self.stats().zero_length += 1;
            self.submit(slot);
            return;
        }
        self.stalls_in_a_row = 0;
        match self.pool.take() {
            Some(fresh) => {
                self.deliver(slot);
                self.submit(fresh);
            }
            None => {
                let n = slot.len() as u64;
                {
                    let mut s = self.stats();
                    s.discarded_transfers += 1;
                    s.discarded_bytes += n;
                    s.transfers += 1;
                    s.bytes += n;
                }
                self.index += 1;
                let l = self.loss.get_or_insert_with(Loss::default);
                l.packets += 1;
                l.bytes += n;
                slot.as_mut_vec().clear();
                self.submit(slot);
            }
        }
    }

    /// Sends a filled buffer to the consumer (empty ones are dropped).
    fn deliver(&mut self, slot: PooledBuffer) {
        if slot.is_empty() {
            return;
        }
        let n = slot.len();
        {
            let mut s = self.stats();
            s.transfers += 1;
            s.bytes += n as u64;
            s.short += (n < self.len) as u64;
        }
        let index = self.index;
        self.index += 1;
        let item = RingItem::Packet {
            index,
            host_ns: host_now_ns(),
            data: slot,
            lost_before: self.loss.take(),
        };
        if self.tx.send(item).is_err() {
            // The consumer is gone: stop streaming.
            self.stop.store(true, Ordering::Release);
        }
    }

    /// After a STALL: collect the other pending transfers (delivering what they hold),
    /// clear the halt, put every transfer back in flight.
    fn recover_from_stall(&mut self) -> Result<(), UsbError> {
        self.stalls_in_a_row += 1;
        if self.stalls_in_a_row > MAX_STALLS_IN_A_ROW {
            return Err(UsbError::Other(format!(
                "the data endpoint stalled {} times in a row, even after clear-halt",
                self.stalls_in_a_row
            )));
        }
        self.drain_pending();
        self.queue.clear_halt()?;
        self.stats().halts_cleared += 1;
        self.submit_all();
        Ok(())
    }

    /// Cancels every pending transfer and collects them, delivering their data.
    fn drain_pending(&mut self) {
        self.queue.cancel_all();
        let deadline = Instant::now() + CANCEL_GRACE;
        while self.queue.pending() > 0 {
            let left = deadline.saturating_duration_since(Instant::now());
            let Some(c) = self.queue.wait_next(left.min(POLL)) else {
                if left.is_zero() {
                    self.stats().abandoned += self.queue.pending() as u64;
                    break;
                }
                continue;
            };
            if let Some(mut slot) = self.inflight.pop_front() {
                *slot.as_mut_vec() = c.buffer;
                self.deliver(slot);
            }
        }
        self.inflight.clear();
    }
}
