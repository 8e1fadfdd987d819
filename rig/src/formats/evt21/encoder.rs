use super::to_bytes;
use crate::events::{EventSlice, TriggerEvent};
use crate::formats::common::{check_fits, EncodeError, StreamEncoder};
use crate::formats::evt2::{word, Evt2TimeEncoder};

/// Streaming EVT 2.1 encoder. Consecutive events with the same time, row and polarity and
/// increasing x within 32 pixels share one vector word; stream order is kept exactly.
#[derive(Debug, Default)]
pub struct Evt21Encoder {
    legacy: bool,
    time: Evt2TimeEncoder,
    events_written: u64,
}

impl Evt21Encoder {
    pub fn new(legacy: bool) -> Self {
        Self {
            legacy,
            ..Self::default()
        }
    }
}

impl StreamEncoder for Evt21Encoder {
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
        let legacy = self.legacy;
        let mut push = |head: u32, mask: u32| out.extend_from_slice(&to_bytes(head, mask, legacy));
        let mut k = 0;
        let mut i = 0;
        while i < events.len() || k < triggers.len() {
            if k < triggers.len() && (i == events.len() || triggers[k].t <= events.t[i]) {
                let trig = triggers[k];
                check_fits(
                    k as u64,
                    "trigger channel",
                    trig.channel as u64,
                    31,
                    "EVT 2.1",
                )?;
                self.time.advance(trig.t, k as u64, "EVT 2.1", |th| {
                    push(word::TIME_HIGH << 28 | th, 0)
                })?;
                let head = word::EXT_TRIGGER << 28
                    | ((trig.t & 0x3F) as u32) << 22
                    | (trig.channel as u32) << 8
                    | trig.rising as u32;
                push(head, 0);
                k += 1;
                continue;
            }
            let index = self.events_written + i as u64;
            let (t, x, y, on) = (events.t[i], events.x[i], events.y[i], events.on[i]);
            check_fits(index, "x", x as u64, 2047, "EVT 2.1")?;
            check_fits(index, "y", y as u64, 2047, "EVT 2.1")?;
            self.time.advance(t, index, "EVT 2.1", |th| {
                push(word::TIME_HIGH << 28 | th, 0)
            })?;
            let mut mask = 1u32;
            let mut j = i + 1;
            while j < events.len()
                && events.t[j] == t
                && events.y[j] == y
                && events.on[j] == on
                && events.x[j] > events.x[j - 1]
                && events.x[j] - x < 32
            {
                mask |= 1 << (events.x[j] - x);
                j += 1;
            }
            let kind = if on { word::CD_ON } else { word::CD_OFF };
            push(
                kind << 28 | ((t & 0x3F) as u32) << 22 | (x as u32) << 11 | y as u32,
                mask,
            );
            i = j;
        }
        self.events_written += events.len() as u64;
        Ok(())
    }
}
