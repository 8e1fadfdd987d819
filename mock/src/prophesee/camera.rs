//! The emulated EVK4: a USB device model behind the driver's transport traits.
//!
//! Commands on 0x02 go to the [`RegisterFile`], which answers on 0x82 like the sensor's
//! firmware. The data endpoint 0x81 streams a recorded EVT 3.0 file — only while the registers
//! say the sensor streams (output enabled, time base running), cut at the recorded packet
//! sizes, paced as configured, with trigger words removed while trigger-in is disabled — and
//! the configured faults happen at exact transfer numbers. Waits of register sequences are
//! recorded, not slept, so opening an emulated camera is instant.
use std::collections::VecDeque;
use std::path::Path;
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use evshutter_rig::formats::raw_header::RawHeader;
use evshutter_rig::formats::FormatError;
use evshutter_rig::prophesee::ids::{CMD_READ_SYSTEM_ID, EP_ANSWER_IN, EP_COMMAND_OUT, EP_DATA_IN};
use evshutter_rig::prophesee::registers::Step;
use evshutter_rig::prophesee::{
    BulkInQueue, Completion, Listing, UsbBackend, UsbDeviceInfo, UsbError, UsbTransport,
    VendorRequest,
};

use super::config::{AtEnd, EmulatedConfig, EmulatedPacing};
use super::registers::RegisterFile;
use crate::source::ChunkedStream;

/// Transfer size a file without a chunk list is cut at (OpenEB's and the driver's default).
pub const DEFAULT_CHUNK_BYTES: usize = 128 << 10;

/// What the emulated camera did so far.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EmulatedCounters {
    /// Data transfers completed with data.
    pub transfers: u64,
    pub bytes_sent: u64,
    /// Trigger words left out because trigger-in was disabled.
    pub trigger_words_filtered: u64,
    /// Stale bytes the driver has not drained yet.
    pub stale_bytes_left: usize,
    /// How often the recording finished playing.
    pub plays_done: u32,
}

struct Stream {
    bytes: Vec<u8>,
    /// (start offset, length, recorded host ns) per chunk; empty chunks left out.
    chunks: Vec<(usize, usize, i64)>,
    /// Recorded time one play spans, ns (plus one mean gap, so plays follow each other).
    play_ns: i64,
}

#[derive(Default)]
struct Fired {
    halt: bool,
    pause: bool,
    timeout: bool,
    disconnect: bool,
}

struct State {
    regs: RegisterFile,
    answers: VecDeque<Vec<u8>>,
    disconnected: bool,
    halted: bool,
    stale: usize,
    play: u32,
    chunk: usize,
    offset: usize,
    counters: EmulatedCounters,
    /// Pacing origin: when streaming started, and the bytes / recorded time at that moment.
    origin: Option<(Instant, u64, i64)>,
    /// Pauses injected so far (paced modes shift their schedule by this much).
    delay: Duration,
    /// An injected pause: no data before this instant.
    paused_until: Option<Instant>,
    fired: Fired,
}

struct Shared {
    config: EmulatedConfig,
    stream: Stream,
    state: Mutex<State>,
    changed: Condvar,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// An emulated EVK4 on an emulated bus. Cloning shares the device.
#[derive(Clone)]
pub struct EmulatedCamera {
    shared: Arc<Shared>,
}

impl std::fmt::Debug for EmulatedCamera {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EmulatedCamera")
            .field("serial", &self.shared.config.serial)
            .field("counters", &self.counters())
            .finish()
    }
}

impl EmulatedCamera {
    /// A camera streaming `stream` at its packet boundaries.
    pub fn new(stream: ChunkedStream, config: EmulatedConfig) -> Self {
        let mut chunks = Vec::with_capacity(stream.packets());
        let mut at = 0;
        for &(host, len) in stream.chunks() {
            if len > 0 {
                chunks.push((at, len, host));
            }
            at += len;
        }
        let span = match (chunks.first(), chunks.last()) {
            (Some(a), Some(b)) if chunks.len() > 1 => {
                let s = (b.2 - a.2).max(0);
                s + s / (chunks.len() as i64 - 1)
            }
            _ => 0,
        };
        let state = State {
            regs: RegisterFile::new(&config),
            answers: VecDeque::new(),
            disconnected: false,
            halted: false,
            stale: config.stale_bytes,
            play: 0,
            chunk: 0,
            offset: 0,
            counters: EmulatedCounters::default(),
            origin: None,
            delay: Duration::ZERO,
            paused_until: None,
            fired: Fired::default(),
        };
        Self {
            shared: Arc::new(Shared {
                config,
                stream: Stream {
                    bytes: stream.bytes().to_vec(),
                    chunks,
                    play_ns: span,
                },
                state: Mutex::new(state),
                changed: Condvar::new(),
            }),
        }
    }

    /// A camera streaming `file` (a headerless EVT 3.0 stream or a `.raw` file, header
    /// skipped), cut at the packet sizes of `chunks` (`host_time_ns byte_count` lines) or, without
    /// one, at [`DEFAULT_CHUNK_BYTES`].
    pub fn from_file(
        file: &Path,
        chunks: Option<&Path>,
        config: EmulatedConfig,
    ) -> Result<Self, FormatError> {
        let stream = match chunks {
            Some(c) => ChunkedStream::load(file, c)?,
            None => {
                let mut bytes = std::fs::read(file).map_err(|e| FormatError::io(file, e))?;
                let header = RawHeader::parse(&bytes);
                bytes.drain(..header.len);
                ChunkedStream::fixed_size(file, bytes, DEFAULT_CHUNK_BYTES, 0)
            }
        };
        Ok(Self::new(stream, config))
    }

    pub fn config(&self) -> &EmulatedConfig {
        &self.shared.config
    }

    /// Bytes of one play of the recording.
    pub fn recording_bytes(&self) -> u64 {
        self.shared.stream.bytes.len() as u64
    }

    /// Packets of one play of the recording.
    pub fn recording_packets(&self) -> usize {
        self.shared.stream.chunks.len()
    }

    /// A transport to the device (what opening it over USB gives).
    pub fn transport(&self) -> Box<dyn UsbTransport> {
        Box::new(EmulatedTransport {
            shared: Arc::clone(&self.shared),
        })
    }

    /// Register writes and sequence waits received so far, in order.
    pub fn log(&self) -> Vec<Step> {
        self.shared.lock().regs.log.clone()
    }

    /// The log so far, emptied (to look at the next sequence on its own).
    pub fn take_log(&self) -> Vec<Step> {
        std::mem::take(&mut self.shared.lock().regs.log)
    }

    /// Register reads received so far (addresses).
    pub fn reads(&self) -> Vec<u32> {
        self.shared.lock().regs.reads.clone()
    }

    pub fn register(&self, addr: u32) -> u32 {
        self.shared.lock().regs.get(addr)
    }

    /// Sets a register behind the driver's back, as another program (or an earlier run that
    /// crashed) would have left it. Not logged.
    pub fn poke(&self, addr: u32, value: u32) {
        self.shared.lock().regs.poke(addr, value);
    }

    /// The sensor streams (output enabled, time base running).
    pub fn is_streaming(&self) -> bool {
        self.shared.lock().regs.streaming()
    }

    pub fn counters(&self) -> EmulatedCounters {
        let st = self.shared.lock();
        EmulatedCounters {
            stale_bytes_left: st.stale,
            plays_done: st.play,
            ..st.counters
        }
    }

    /// Pulls the cable: every later USB operation fails with `Disconnected`.
    pub fn unplug(&self) {
        self.shared.lock().disconnected = true;
        self.shared.changed.notify_all();
    }
}

impl UsbBackend for EmulatedCamera {
    fn name(&self) -> &'static str {
        "emulated"
    }

    fn list(&self) -> Result<Listing, UsbError> {
        let gone = self.shared.lock().disconnected;
        Ok(Listing {
            devices: if gone {
                Vec::new()
            } else {
                vec![self.shared.config.usb.clone()]
            },
            note: None,
        })
    }

    fn open(&self, device: &UsbDeviceInfo) -> Result<Box<dyn UsbTransport>, UsbError> {
        if *device != self.shared.config.usb {
            return Err(UsbError::NotFound(format!(
                "no device at {}",
                device.location()
            )));
        }
        if self.shared.lock().disconnected {
            return Err(UsbError::Disconnected);
        }
        Ok(self.transport())
    }
}

struct EmulatedTransport {
    shared: Arc<Shared>,
}

impl EmulatedTransport {
    fn live(&self) -> Result<MutexGuard<'_, State>, UsbError> {
        let st = self.shared.lock();
        if st.disconnected {
            return Err(UsbError::Disconnected);
        }
        Ok(st)
    }
}

impl UsbTransport for EmulatedTransport {
    fn control_in(&mut self, r: VendorRequest, _timeout: Duration) -> Result<Vec<u8>, UsbError> {
        let _st = self.live()?;
        if r.request != CMD_READ_SYSTEM_ID {
            // The firmware STALLs control requests it does not know.
            return Err(UsbError::Stall);
        }
        let mut answer = vec![self.shared.config.system_id, 0];
        answer.truncate(r.length as usize);
        Ok(answer)
    }

    fn bulk_out(&mut self, endpoint: u8, data: &[u8], _timeout: Duration) -> Result<(), UsbError> {
        let mut st = self.live()?;
        if endpoint != EP_COMMAND_OUT {
            return Err(UsbError::NotFound(format!("OUT endpoint 0x{endpoint:02X}")));
        }
        let was = st.regs.streaming();
        if let Some(a) = st.regs.answer(data) {
            st.answers.push_back(a);
        }
        if !was && st.regs.streaming() {
            // Pacing restarts where the stream is now.
            let bytes = st.counters.bytes_sent;
            let vt = virtual_time(&self.shared.stream, st.play, st.chunk);
            st.origin = Some((Instant::now(), bytes, vt));
            st.delay = Duration::ZERO;
        }
        drop(st);
        self.shared.changed.notify_all();
        Ok(())
    }

    fn bulk_in(
        &mut self,
        endpoint: u8,
        max_len: usize,
        _timeout: Duration,
    ) -> Result<Vec<u8>, UsbError> {
        let mut st = self.live()?;
        match endpoint {
            // Answers are produced synchronously with their command: none queued means none
            // will come, so the (virtual) timeout has passed.
            EP_ANSWER_IN => st.answers.pop_front().ok_or(UsbError::Timeout),
            EP_DATA_IN if st.stale > 0 => {
                let n = st.stale.min(max_len);
                st.stale -= n;
                Ok(vec![0xFF; n])
            }
            // Synchronous reads of the data endpoint happen while the sensor is stopped.
            EP_DATA_IN => Err(UsbError::Timeout),
            other => Err(UsbError::NotFound(format!("IN endpoint 0x{other:02X}"))),
        }
    }

    fn bulk_in_queue(&mut self, endpoint: u8) -> Result<Box<dyn BulkInQueue>, UsbError> {
        let _st = self.live()?;
        if endpoint != EP_DATA_IN {
            return Err(UsbError::NotFound(format!("IN endpoint 0x{endpoint:02X}")));
        }
        Ok(Box::new(EmulatedQueue {
            shared: Arc::clone(&self.shared),
            pending: VecDeque::new(),
            cancelled: 0,
        }))
    }

    fn wait(&mut self, duration: Duration) {
        let us = duration.as_micros().min(u32::MAX as u128) as u32;
        self.shared.lock().regs.log.push(Step::Wait { us });
    }
}

/// Recorded time of chunk `chunk` of play `play`, ns from the first chunk of the first play.
fn virtual_time(stream: &Stream, play: u32, chunk: usize) -> i64 {
    let first = stream.chunks.first().map_or(0, |c| c.2);
    let at = stream.chunks.get(chunk).map_or(first, |c| c.2);
    play as i64 * stream.play_ns + (at - first)
}

struct EmulatedQueue {
    shared: Arc<Shared>,
    /// Submitted buffers with their requested lengths, oldest first.
    pending: VecDeque<(Vec<u8>, usize)>,
    /// How many of the oldest pending transfers were cancelled.
    cancelled: usize,
}

/// What the device does for the oldest transfer.
enum Next {
    Wait(Option<Instant>),
    Fail(UsbError),
    Data {
        at: usize,
        len: usize,
        status: Result<(), UsbError>,
        filter_triggers: bool,
    },
}

impl EmulatedQueue {
    fn complete(&mut self, status: Result<(), UsbError>) -> Completion {
        let (mut buffer, _) = self.pending.pop_front().unwrap_or_default();
        buffer.clear();
        Completion { buffer, status }
    }

    /// Decides what happens next; `len` is the transfer's requested length.
    fn next(&self, st: &mut State, len: usize) -> Next {
        let shared = &*self.shared;
        let cfg = &shared.config;
        let f = &cfg.faults;
        if st.disconnected {
            return Next::Fail(UsbError::Disconnected);
        }
        if st.halted {
            return Next::Fail(UsbError::Stall);
        }
        if !st.regs.streaming() {
            return Next::Wait(None);
        }
        let k = st.counters.transfers;
        if f.disconnect_at_transfer == Some(k) && !st.fired.disconnect {
            st.fired.disconnect = true;
            st.disconnected = true;
            return Next::Fail(UsbError::Disconnected);
        }
        if f.halt_at_transfer == Some(k) && !st.fired.halt {
            st.fired.halt = true;
            st.halted = true;
            return Next::Fail(UsbError::Stall);
        }
        if let Some((at, d)) = f.pause_at_transfer {
            if at == k && !st.fired.pause {
                st.fired.pause = true;
                st.delay += d;
                st.paused_until = Some(Instant::now() + d);
            }
        }
        if let Some(until) = st.paused_until {
            if until > Instant::now() {
                return Next::Wait(Some(until));
            }
            st.paused_until = None;
        }
        let stream = &shared.stream;
        if st.play >= cfg.repeat || stream.chunks.is_empty() {
            return match cfg.at_end {
                AtEnd::EndOfStream => Next::Fail(UsbError::EndOfStream),
                AtEnd::Idle => Next::Wait(None),
            };
        }
        let (start, clen, _) = stream.chunks[st.chunk];
        let origin = *st.origin.get_or_insert_with(|| {
            (
                Instant::now(),
                st.counters.bytes_sent,
                virtual_time(stream, st.play, st.chunk),
            )
        });
        let due = match cfg.pacing {
            EmulatedPacing::Unlimited => None,
            EmulatedPacing::BytesPerSecond(rate) => {
                let bytes = (st.counters.bytes_sent - origin.1) as f64;
                Some(origin.0 + Duration::from_secs_f64(bytes / rate.max(1.0)))
            }
            EmulatedPacing::Recorded { speed } => {
                let ns = (virtual_time(stream, st.play, st.chunk) - origin.2).max(0) as f64;
                Some(origin.0 + Duration::from_secs_f64(ns * 1e-9 / speed.max(1e-9)))
            }
        }
        .map(|d| d + st.delay);
        if let Some(d) = due.filter(|&d| d > Instant::now()) {
            return Next::Wait(Some(d));
        }
        let mut n = (clen - st.offset).min(len);
        let mut status = Ok(());
        let split = |n: usize| {
            let mps = cfg.max_packet_size.max(2);
            if n >= 2 * mps {
                n / 2 / mps * mps
            } else {
                (n / 2) & !1
            }
        };
        if f.timeout_at_transfer == Some(k) && !st.fired.timeout && n >= 4 {
            st.fired.timeout = true;
            n = split(n);
            status = Err(UsbError::Timeout);
        } else if f
            .short_every
            .is_some_and(|e| e > 0 && (k + 1).is_multiple_of(e))
            && n >= 4
        {
            n = split(n);
        }
        let at = start + st.offset;
        st.offset += n;
        if st.offset == clen {
            st.offset = 0;
            st.chunk += 1;
            if st.chunk == stream.chunks.len() {
                st.chunk = 0;
                st.play += 1;
            }
        }
        st.counters.transfers += 1;
        st.counters.bytes_sent += n as u64;
        Next::Data {
            at,
            len: n,
            status,
            filter_triggers: !st.regs.trigger_in_enabled(),
        }
    }
}

impl BulkInQueue for EmulatedQueue {
    fn max_packet_size(&self) -> usize {
        self.shared.config.max_packet_size
    }

    fn submit(&mut self, buffer: Vec<u8>, len: usize) {
        self.pending.push_back((buffer, len));
    }

    fn pending(&self) -> usize {
        self.pending.len()
    }

    fn wait_next(&mut self, timeout: Duration) -> Option<Completion> {
        let len = self.pending.front()?.1;
        if self.cancelled > 0 {
            self.cancelled -= 1;
            return Some(self.complete(Err(UsbError::Cancelled)));
        }
        let deadline = Instant::now() + timeout;
        let shared = Arc::clone(&self.shared);
        let mut st = shared.lock();
        loop {
            match self.next(&mut st, len) {
                Next::Fail(e) => return Some(self.complete(Err(e))),
                Next::Wait(until) => {
                    let now = Instant::now();
                    let until = until.map_or(deadline, |u| u.min(deadline));
                    if until <= now {
                        if now >= deadline {
                            return None;
                        }
                        continue;
                    }
                    st = shared
                        .changed
                        .wait_timeout(st, until - now)
                        .unwrap_or_else(|e| e.into_inner())
                        .0;
                    if Instant::now() >= deadline {
                        return None;
                    }
                }
                Next::Data {
                    at,
                    len,
                    status,
                    filter_triggers,
                } => {
                    drop(st);
                    let (mut buffer, _) = self.pending.pop_front().unwrap_or_default();
                    buffer.clear();
                    let bytes = &shared.stream.bytes[at..at + len];
                    let mut filtered = 0;
                    if filter_triggers && at.is_multiple_of(2) {
                        for w in bytes.chunks_exact(2) {
                            // EVT 3.0 EXT_TRIGGER words (type 0xA) are left out.
                            if w[1] >> 4 == 0xA {
                                filtered += 1;
                            } else {
                                buffer.extend_from_slice(w);
                            }
                        }
                    } else {
                        buffer.extend_from_slice(bytes);
                    }
                    if filtered > 0 {
                        shared.lock().counters.trigger_words_filtered += filtered;
                    }
                    return Some(Completion { buffer, status });
                }
            }
        }
    }

    fn cancel_all(&mut self) {
        self.cancelled = self.pending.len();
    }

    fn clear_halt(&mut self) -> Result<(), UsbError> {
        let mut st = self.shared.lock();
        if st.disconnected {
            return Err(UsbError::Disconnected);
        }
        st.halted = false;
        Ok(())
    }
}
