use super::{delegate_to_evt2_state, other_word, word, Evt2State};
use crate::events::{EventBuffer, Geometry, TriggerEvent};
use crate::formats::common::{DecodeStats, StreamDecoder, TimePolicy};

/// Streaming EVT 2.0 decoder.
///
/// Like OpenEB, words before the first TIME_HIGH are skipped (their time is unknown) and a
/// TIME_HIGH that steps back by nearly a whole 2³⁴ µs period unrolls a wrap. OTHERS, IMU and
/// CONTINUED words are skipped and counted; events outside the geometry are dropped and counted.
pub struct Evt2Decoder {
    s: Evt2State<4>,
}

impl Evt2Decoder {
    pub fn new(geometry: Option<Geometry>, policy: TimePolicy) -> Self {
        Self {
            s: Evt2State::new(geometry, policy),
        }
    }

    /// Adds `base_us` (a stream's [`TIME_BASE_KEY`](crate::formats::raw_header::TIME_BASE_KEY),
    /// a multiple of the 2³⁴ µs clock period) to every time: the wrap count starts there.
    pub fn with_time_base(mut self, base_us: i64) -> Self {
        self.s.clock.set_shift(base_us);
        self
    }

    #[inline(always)]
    fn word(&mut self, w: u32, events: &mut EventBuffer, triggers: &mut Vec<TriggerEvent>) {
        let kind = w >> 28;
        if !self.s.timed(kind, w, || 1) {
            return;
        }
        let s = &mut self.s;
        let ts6 = (w >> 22) & 0x3F;
        match kind {
            word::CD_OFF | word::CD_ON => {
                let x = (w >> 11) & 0x7FF;
                let y = w & 0x7FF;
                if x >= s.width || y >= s.height {
                    s.stats.out_of_bounds_events += 1;
                    return;
                }
                let t = s.clock.event_time(ts6, &mut s.stats);
                events.push(x as u16, y as u16, t, kind == word::CD_ON);
                s.stats.cd_events += 1;
            }
            _ => other_word(kind, w, &mut s.clock, &mut s.stats, triggers),
        }
    }
}

impl StreamDecoder for Evt2Decoder {
    fn decode(&mut self, bytes: &[u8], events: &mut EventBuffer, triggers: &mut Vec<TriggerEvent>) {
        let (first, whole) = self.s.carry.words(bytes, &mut self.s.stats.words);
        if let Some(b) = first {
            self.word(u32::from_le_bytes(b), events, triggers);
        }
        events.reserve(whole.len() / 4);
        for quad in whole.chunks_exact(4) {
            self.word(
                u32::from_le_bytes([quad[0], quad[1], quad[2], quad[3]]),
                events,
                triggers,
            );
        }
    }

    delegate_to_evt2_state!();
}
