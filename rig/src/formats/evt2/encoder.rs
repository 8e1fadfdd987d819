use super::word;
use crate::events::{EventSlice, TriggerEvent};
use crate::formats::common::{check_fits, EncodeError, StreamEncoder};

/// Tracks which TIME_HIGH an EVT 2.x reader holds and emits the TIME_HIGH words that move it to a
/// new time. Shared by the EVT 2.0 and EVT 2.1 encoders.
///
/// The stream's time starts at its first event: the time base ([`Evt2TimeEncoder::time_base_us`],
/// written to the header as `% evshutter_time_base_us`) is the multiple of 2³⁴ µs at or below
/// the first time, so the output's size follows the events, not their absolute time. Crossing a
/// 2³⁴ µs period later is written as TIME_HIGH(max), TIME_HIGH(0), which every reader that
/// follows OpenEB's loop rule unrolls; gaps over [`MAX_GAP_US`] are refused.
#[derive(Debug, Default)]
pub(crate) struct Evt2TimeEncoder {
    started: bool,
    /// Absolute time of the stream's time 0, set by the first time.
    time_base: Option<i64>,
    /// Absolute `t >> 6` of the last TIME_HIGH written.
    high: i64,
    last_t: i64,
}

/// Longest gap between consecutive times the EVT 2.x encoders bridge: 2⁵⁰ µs (35.7 years) takes
/// 65 536 periods of two TIME_HIGH words (512 KiB in EVT 2.0, 1 MiB in EVT 2.1).
pub const MAX_GAP_US: i64 = 1 << 50;

impl Evt2TimeEncoder {
    /// The absolute time of the stream's time 0 (`None` before the first time).
    pub fn time_base_us(&self) -> Option<i64> {
        self.time_base
    }

    /// Emits (through `emit`, as 28-bit TIME_HIGH payloads) what is needed before an event at `t`.
    pub fn advance(
        &mut self,
        t: i64,
        index: u64,
        format: &'static str,
        mut emit: impl FnMut(u32),
    ) -> Result<(), EncodeError> {
        if t < 0 {
            return Err(EncodeError::NegativeTime { index, t });
        }
        if self.started && t < self.last_t {
            return Err(EncodeError::Unsorted {
                index,
                t,
                previous: self.last_t,
            });
        }
        if self.started && t - self.last_t > MAX_GAP_US {
            return Err(EncodeError::GapTooLong {
                index,
                t,
                previous: self.last_t,
                max_gap: MAX_GAP_US,
                format,
            });
        }
        self.last_t = t;
        let high = t >> 6;
        if self.started && high == self.high {
            return Ok(());
        }
        let period = |h: i64| h >> 28;
        if !self.started {
            // The time base: the first TIME_HIGH is the first time's, with no periods before.
            self.started = true;
            let base = t - t % super::TIME_LOOP_US;
            self.time_base = Some(base);
            self.high = base >> 6;
        }
        while period(self.high) < period(high) {
            emit(0x0FFF_FFFF);
            emit(0);
            self.high = (period(self.high) + 1) << 28;
        }
        emit((high & 0x0FFF_FFFF) as u32);
        self.high = high;
        Ok(())
    }
}

/// Streaming EVT 2.0 encoder: one word per CD event and per trigger, TIME_HIGH when `t >> 6`
/// changes. Input must be time-sorted (events and triggers together, across calls).
#[derive(Debug, Default)]
pub struct Evt2Encoder {
    time: Evt2TimeEncoder,
    events_written: u64,
}

impl Evt2Encoder {
    pub fn new() -> Self {
        Self::default()
    }
}

impl StreamEncoder for Evt2Encoder {
    /// The absolute time of the stream's time 0: the multiple of 2³⁴ µs at or below the first
    /// time encoded (`None` before it). A reader adds it to every time (header key
    /// [`TIME_BASE_KEY`](crate::formats::raw_header::TIME_BASE_KEY)).
    fn time_base_us(&self) -> Option<i64> {
        self.time.time_base_us()
    }

    fn encode(
        &mut self,
        events: EventSlice<'_>,
        triggers: &[TriggerEvent],
        out: &mut Vec<u8>,
    ) -> Result<(), EncodeError> {
        out.reserve(events.len() * 4 + triggers.len() * 4 + 16);
        let mut push = |w: u32| out.extend_from_slice(&w.to_le_bytes());
        let mut k = 0;
        for i in 0..events.len() {
            let t = events.t[i];
            while k < triggers.len() && triggers[k].t <= t {
                encode_trigger(&mut self.time, &triggers[k], k as u64, &mut push)?;
                k += 1;
            }
            let index = self.events_written + i as u64;
            let (x, y) = (events.x[i], events.y[i]);
            check_fits(index, "x", x as u64, 2047, "EVT 2.0")?;
            check_fits(index, "y", y as u64, 2047, "EVT 2.0")?;
            self.time
                .advance(t, index, "EVT 2.0", |th| push(word::TIME_HIGH << 28 | th))?;
            let kind = if events.on[i] {
                word::CD_ON
            } else {
                word::CD_OFF
            };
            push(kind << 28 | ((t & 0x3F) as u32) << 22 | (x as u32) << 11 | y as u32);
        }
        for (k, trig) in triggers.iter().enumerate().skip(k) {
            encode_trigger(&mut self.time, trig, k as u64, &mut push)?;
        }
        self.events_written += events.len() as u64;
        Ok(())
    }
}

fn encode_trigger(
    time: &mut Evt2TimeEncoder,
    trig: &TriggerEvent,
    index: u64,
    push: &mut impl FnMut(u32),
) -> Result<(), EncodeError> {
    check_fits(index, "trigger channel", trig.channel as u64, 31, "EVT 2.0")?;
    time.advance(trig.t, index, "EVT 2.0", |th| {
        push(word::TIME_HIGH << 28 | th)
    })?;
    push(
        word::EXT_TRIGGER << 28
            | ((trig.t & 0x3F) as u32) << 22
            | (trig.channel as u32) << 8
            | trig.rising as u32,
    );
    Ok(())
}
