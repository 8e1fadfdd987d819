use super::word;
use crate::events::{EventSlice, TriggerEvent};
use crate::formats::common::EncodeError;

/// Tracks which TIME_HIGH an EVT 2.x reader holds and emits the TIME_HIGH words that move it to a
/// new time. Shared by the EVT 2.0 and EVT 2.1 encoders.
///
/// Crossing a 2³⁴ µs period is written as TIME_HIGH(max), TIME_HIGH(0), which every reader that
/// follows OpenEB's loop rule unrolls, so absolute times of any size survive a round trip.
#[derive(Debug, Default)]
pub(crate) struct Evt2TimeEncoder {
    started: bool,
    /// Absolute `t >> 6` of the last TIME_HIGH written.
    high: i64,
    last_t: i64,
}

impl Evt2TimeEncoder {
    /// Emits (through `emit`, as 28-bit TIME_HIGH payloads) what is needed before an event at `t`.
    pub fn advance(
        &mut self,
        t: i64,
        index: u64,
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
        self.last_t = t;
        let high = t >> 6;
        if self.started && high == self.high {
            return Ok(());
        }
        let period = |h: i64| h >> 28;
        if !self.started {
            self.started = true;
            if period(high) > 0 {
                emit(0);
                self.high = 0;
            }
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

    pub fn encode(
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
            for (field, value) in [("x", x), ("y", y)] {
                if value > 2047 {
                    return Err(EncodeError::FieldTooLarge {
                        index,
                        field,
                        value: value as u64,
                        max: 2047,
                        format: "EVT 2.0",
                    });
                }
            }
            self.time
                .advance(t, index, |th| push(word::TIME_HIGH << 28 | th))?;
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
    if trig.channel > 31 {
        return Err(EncodeError::FieldTooLarge {
            index,
            field: "trigger channel",
            value: trig.channel as u64,
            max: 31,
            format: "EVT 2.0",
        });
    }
    time.advance(trig.t, index, |th| push(word::TIME_HIGH << 28 | th))?;
    push(
        word::EXT_TRIGGER << 28
            | ((trig.t & 0x3F) as u32) << 22
            | (trig.channel as u32) << 8
            | trig.rising as u32,
    );
    Ok(())
}
