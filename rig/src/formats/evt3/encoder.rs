use super::{word, TIME_LOOP_US};
use crate::events::{EventSlice, TriggerEvent};
use crate::formats::common::{check_fits, EncodeError, StreamEncoder};

/// Largest forward TIME_HIGH step the encoder takes in one word. Any decoder (OpenEB's wrap rule,
/// neuromorphic-drivers' "forward jump < 2048" rule) follows steps this small.
const MAX_HIGH_STEP: i64 = 2047;
/// Longest gap between consecutive times the encoder bridges: 2⁴⁰ µs (12.7 days) takes 65 536
/// wraps of 4 TIME_HIGH words, 512 KiB. Longer gaps are refused (`EncodeError::GapTooLong`).
pub const MAX_GAP_US: i64 = 1 << 40;
/// Vectors are considered for runs whose x span stays below this many pixels.
const MAX_VECTOR_SPAN: u32 = 96;

/// Streaming EVT 3.0 encoder.
///
/// Input must be sorted by time (events and triggers together, across calls). The encoder writes
/// TIME_HIGH/TIME_LOW only when the time changes, EVT_ADDR_Y only when the row changes, and uses
/// VECT_BASE_X + VECT_12/VECT_8 for runs of same-time, same-row, same-polarity events with
/// increasing x whenever that takes fewer words than one EVT_ADDR_X per event. Stream order is
/// kept exactly, so decode(encode(events)) == events.
///
/// The stream's time starts at its first event: its time base ([`Evt3Encoder::time_base_us`])
/// is the multiple of 2²⁴ µs at or below the first time, which the file's header carries
/// (`% evshutter_time_base_us`), and the first TIME_HIGH holds the rest (reached in steps of
/// ≤ 2047 units from TIME_HIGH 0 where it is larger: at most 3 more words). So the output's size
/// follows the events, not their absolute time. Gaps longer than 2047 × 4096 µs are bridged
/// with intermediate TIME_HIGH words (each step < 2048 units, each wrap written as 4095 → 0, see
/// `step_high_to`), so every reader counts every wrap of the 24-bit clock (4 words per 16.8 s of
/// gap); gaps over [`MAX_GAP_US`] are refused.
#[derive(Debug, Default)]
pub struct Evt3Encoder {
    started: bool,
    /// Absolute time of the stream's time 0 (a multiple of 2²⁴ µs), set by the first time.
    time_base: Option<i64>,
    /// Absolute `t >> 12` the decoder currently holds.
    high: i64,
    /// Absolute time the decoder currently holds.
    t: i64,
    y: Option<u16>,
    events_written: u64,
    /// The next time set re-emits TIME_HIGH and TIME_LOW even if the time did not change.
    resync: bool,
}

impl Evt3Encoder {
    pub fn new() -> Self {
        Self::default()
    }

    /// Makes the encoder restate its whole state before the next word it writes: TIME_HIGH and
    /// TIME_LOW before the next event or trigger, EVT_ADDR_Y before the next CD event.
    ///
    /// This is legal EVT 3.0 (a repeated TIME_HIGH only sets the time), and it makes the current
    /// end of the output a resume point: a decoder created with
    /// [`Evt3Decoder::resume_at`](super::Evt3Decoder::resume_at) at that byte offset, given
    /// [`Evt3Encoder::time_us`], decodes the rest of the stream exactly as a decoder that read
    /// everything before it. Seek indexes (the sequence format's `events.idx`) are built on this.
    pub fn force_resync(&mut self) {
        self.y = None;
        self.resync = self.started;
    }

    /// Continues a stream whose earlier words were written by someone else (a camera's bytes
    /// stored as they came) and after which a decoder holds the time `t_us`: the next event
    /// restates TIME_HIGH (stepping forward from `t_us`'s), TIME_LOW and EVT_ADDR_Y, and the
    /// encoder's own row and time state are forgotten.
    pub fn continue_at(&mut self, t_us: i64) {
        let t = t_us.max(0);
        // Bytes stored as they came count their time from the file's time base (0 unless this
        // encoder set one before).
        self.time_base.get_or_insert(0);
        self.started = true;
        self.high = t >> 12;
        self.t = t;
        self.y = None;
        self.resync = true;
    }

    /// The time the decoder holds after everything encoded so far, µs (`None` before the first
    /// event or trigger).
    pub fn time_us(&self) -> Option<i64> {
        self.started.then_some(self.t)
    }

    /// Encodes the event at `i` and, if a vector pays off, the run that follows it. Returns the
    /// index of the next event to encode.
    #[inline]
    fn encode_run(
        &mut self,
        ev: EventSlice<'_>,
        i: usize,
        out: &mut Vec<u8>,
    ) -> Result<usize, EncodeError> {
        let index = self.events_written + i as u64;
        let (t, x, y, on) = (ev.t[i], ev.x[i], ev.y[i], ev.on[i]);
        check_coordinate(index, "x", x)?;
        check_coordinate(index, "y", y)?;
        self.set_time(t, index, out)?;
        if self.y != Some(y) {
            push(out, word::ADDR_Y << 12 | y);
            self.y = Some(y);
        }
        let mut j = i + 1;
        while j < ev.len()
            && ev.t[j] == t
            && ev.y[j] == y
            && ev.on[j] == on
            && ev.x[j] > ev.x[j - 1]
            && ((ev.x[j] - x) as u32) < MAX_VECTOR_SPAN
        {
            j += 1;
        }
        let count = j - i;
        let span = (ev.x[j - 1] - x) as u32 + 1;
        let vector_words = 1 + span.div_ceil(12) as usize;
        if count < 2 || vector_words >= count {
            push(out, word::ADDR_X << 12 | (on as u16) << 11 | x);
            return Ok(i + 1);
        }
        push(out, word::VECT_BASE_X << 12 | (on as u16) << 11 | x);
        let mut mask: u128 = 0;
        for &xi in &ev.x[i..j] {
            mask |= 1u128 << (xi - x);
        }
        let mut offset = 0;
        while offset < span {
            if span - offset <= 8 {
                push(out, word::VECT_8 << 12 | ((mask >> offset) & 0xFF) as u16);
                offset += 8;
            } else {
                push(out, word::VECT_12 << 12 | ((mask >> offset) & 0xFFF) as u16);
                offset += 12;
            }
        }
        Ok(j)
    }

    /// Brings the decoder's time to `t`: usually nothing or one TIME_LOW (fast path inline).
    #[inline]
    fn set_time(&mut self, t: i64, index: u64, out: &mut Vec<u8>) -> Result<(), EncodeError> {
        if self.started && !self.resync && t >= self.t && t >> 12 == self.high {
            if t != self.t {
                self.emit_low(t, out);
            }
            return Ok(());
        }
        self.set_time_general(t, index, out)
    }

    /// First time, TIME_HIGH changes, forced resync, and the errors.
    #[cold]
    fn set_time_general(
        &mut self,
        t: i64,
        index: u64,
        out: &mut Vec<u8>,
    ) -> Result<(), EncodeError> {
        if t < 0 {
            return Err(EncodeError::NegativeTime { index, t });
        }
        let high = t >> 12;
        if !self.started {
            // The time base: the stream starts in the first time's loop of the 24-bit clock.
            self.started = true;
            let base = t - t % TIME_LOOP_US;
            self.time_base = Some(base);
            if high - (base >> 12) > MAX_HIGH_STEP {
                // Readers that start at TIME_HIGH 0 and follow only small forward steps (faery
                // 0.7.1 ignores a first TIME_HIGH of 4094 or more) get there in steps.
                self.emit_high(base >> 12, out);
                self.step_high_to(high, out);
            } else {
                self.emit_high(high, out);
            }
            self.emit_low(t, out);
            return Ok(());
        } else if t < self.t {
            return Err(EncodeError::Unsorted {
                index,
                t,
                previous: self.t,
            });
        } else if t - self.t > MAX_GAP_US {
            return Err(EncodeError::GapTooLong {
                index,
                t,
                previous: self.t,
                max_gap: MAX_GAP_US,
                format: "EVT 3.0",
            });
        }
        if high != self.high || self.resync {
            self.resync = false;
            self.step_high_to(high, out);
            // Always follow a TIME_HIGH with TIME_LOW: not every reader resets TIME_LOW itself.
            self.emit_low(t, out);
        } else if t != self.t {
            self.emit_low(t, out);
        }
        Ok(())
    }

    /// Moves the decoder's TIME_HIGH forward to the absolute `high` (loops · 4096 + high).
    ///
    /// Readers disagree on what a wrap of the 24-bit clock looks like: OpenEB takes any step back
    /// by ≥ 2048 units, faery 0.7.1 only 4095 → 0 (what a camera sends), neuromorphic-drivers
    /// ignores forward steps of 2048 or more. So every step forward is < 2048 units and every
    /// wrap is written as TIME_HIGH 4095 followed by TIME_HIGH 0, which all of them follow.
    fn step_high_to(&mut self, high: i64, out: &mut Vec<u8>) {
        if high == self.high {
            self.emit_high(high, out);
            return;
        }
        while self.high < high {
            let loop_end = self.high | 0xFFF;
            let goal = high.min(loop_end);
            while goal - self.high > MAX_HIGH_STEP {
                let next = self.high + MAX_HIGH_STEP;
                self.emit_high(next, out);
            }
            if goal != self.high {
                self.emit_high(goal, out);
            }
            if goal < high {
                // Wrap: 4095 → 0.
                self.emit_high(loop_end + 1, out);
            }
        }
    }

    fn emit_high(&mut self, high: i64, out: &mut Vec<u8>) {
        push(out, word::TIME_HIGH << 12 | (high & 0xFFF) as u16);
        self.high = high;
        self.t = high << 12;
    }

    fn emit_low(&mut self, t: i64, out: &mut Vec<u8>) {
        push(out, word::TIME_LOW << 12 | (t & 0xFFF) as u16);
        self.t = t;
    }
}

impl StreamEncoder for Evt3Encoder {
    /// The absolute time of the stream's time 0, µs: the multiple of 2²⁴ µs at or below the
    /// first time encoded (`None` before it). A reader adds it to every time (header key
    /// [`TIME_BASE_KEY`](crate::formats::raw_header::TIME_BASE_KEY)).
    fn time_base_us(&self) -> Option<i64> {
        self.time_base
    }

    /// Encodes events and triggers, merged by time (a trigger goes before CD events of the same
    /// time), appending to `out`.
    fn encode(
        &mut self,
        events: EventSlice<'_>,
        triggers: &[TriggerEvent],
        out: &mut Vec<u8>,
    ) -> Result<(), EncodeError> {
        // A sparse stream takes up to three words (TIME_LOW, EVT_ADDR_Y, EVT_ADDR_X) per event.
        out.reserve(events.len() * 6 + triggers.len() * 6 + 64);
        let mut k = 0;
        let mut i = 0;
        let n = events.len();
        while i < n || k < triggers.len() {
            if k < triggers.len() && (i == n || triggers[k].t <= events.t[i]) {
                let trig = triggers[k];
                check_fits(
                    k as u64,
                    "trigger channel",
                    trig.channel as u64,
                    15,
                    "EVT 3.0",
                )?;
                self.set_time(trig.t, k as u64, out)?;
                push(
                    out,
                    word::EXT_TRIGGER << 12 | (trig.channel as u16) << 8 | trig.rising as u16,
                );
                k += 1;
                continue;
            }
            i = self.encode_run(events, i, out)?;
        }
        self.events_written += n as u64;
        Ok(())
    }
}

#[inline]
fn check_coordinate(index: u64, field: &'static str, value: u16) -> Result<(), EncodeError> {
    check_fits(index, field, value as u64, 2047, "EVT 3.0")
}

#[inline]
fn push(out: &mut Vec<u8>, w: u16) {
    out.extend_from_slice(&w.to_le_bytes());
}
