use super::halves;
use crate::events::{EventBuffer, Geometry, TriggerEvent};
use crate::formats::common::{DecodeStats, StreamDecoder, TimePolicy};
use crate::formats::evt2::{delegate_to_evt2_state, other_word, word, Evt2State};
use crate::formats::vector::append_mask;

/// Streaming EVT 2.1 decoder. Time works as in EVT 2.0 (TIME_HIGH << 6 | ts6, 34-bit wraps);
/// a CD word fires pixel `x + i` for each set bit `i` of its mask, all with one polarity.
pub struct Evt21Decoder {
    legacy: bool,
    s: Evt2State<8>,
}

impl Evt21Decoder {
    /// `legacy`: the IMX636/EVK4 byte order (header half first); `false` for "little" (GenX320).
    pub fn new(geometry: Option<Geometry>, policy: TimePolicy, legacy: bool) -> Self {
        Self {
            legacy,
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
    fn word(&mut self, bytes: [u8; 8], events: &mut EventBuffer, triggers: &mut Vec<TriggerEvent>) {
        let (head, mask) = halves(bytes, self.legacy);
        let kind = head >> 28;
        if !self.s.timed(kind, head, || mask.count_ones() as u64) {
            return;
        }
        let s = &mut self.s;
        let ts6 = (head >> 22) & 0x3F;
        match kind {
            word::CD_OFF | word::CD_ON => {
                let n = mask.count_ones() as u64;
                if n == 0 {
                    return;
                }
                let x0 = (head >> 11) & 0x7FF;
                let y = head & 0x7FF;
                if y >= s.height {
                    s.stats.out_of_bounds_events += n;
                    return;
                }
                let room = s.width.saturating_sub(x0);
                let m = if room >= 32 {
                    mask
                } else {
                    mask & ((1u32 << room) - 1)
                };
                s.stats.out_of_bounds_events += n - m.count_ones() as u64;
                let t = s.clock.event_time(ts6, &mut s.stats);
                s.stats.cd_events += m.count_ones() as u64;
                append_mask::<4>(events, m, x0 as u16, y as u16, t, kind == word::CD_ON);
            }
            _ => other_word(kind, head, &mut s.clock, &mut s.stats, triggers),
        }
    }
}

impl StreamDecoder for Evt21Decoder {
    fn decode(&mut self, bytes: &[u8], events: &mut EventBuffer, triggers: &mut Vec<TriggerEvent>) {
        let (first, whole) = self.s.carry.words(bytes, &mut self.s.stats.words);
        if let Some(b) = first {
            self.word(b, events, triggers);
        }
        for chunk in whole.chunks_exact(8) {
            let mut b = [0u8; 8];
            b.copy_from_slice(chunk);
            self.word(b, events, triggers);
        }
    }

    delegate_to_evt2_state!();
}
