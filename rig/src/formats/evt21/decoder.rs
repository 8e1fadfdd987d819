use super::halves;
use crate::events::{EventBuffer, Geometry, TriggerEvent};
use crate::formats::carry::WordCarry;
use crate::formats::common::{DecodeStats, StreamDecoder, TimePolicy};
use crate::formats::evt2::{other_word, word, Evt2Clock};
use crate::formats::vector::append_mask;

/// Streaming EVT 2.1 decoder. Time works as in EVT 2.0 (TIME_HIGH << 6 | ts6, 34-bit wraps);
/// a CD word fires pixel `x + i` for each set bit `i` of its mask, all with one polarity.
pub struct Evt21Decoder {
    legacy: bool,
    width: u32,
    height: u32,
    clock: Evt2Clock,
    time_known: bool,
    stats: DecodeStats,
    carry: WordCarry<8>,
}

impl Evt21Decoder {
    /// `legacy`: the IMX636/EVK4 byte order (header half first); `false` for "little" (GenX320).
    pub fn new(geometry: Option<Geometry>, policy: TimePolicy, legacy: bool) -> Self {
        let (width, height) = geometry.map_or((2048, 2048), |g| (g.width as u32, g.height as u32));
        Self {
            legacy,
            width,
            height,
            clock: Evt2Clock::new(policy),
            time_known: false,
            stats: DecodeStats::default(),
            carry: WordCarry::default(),
        }
    }

    /// Adds `base_us` (a stream's [`TIME_BASE_KEY`](crate::formats::raw_header::TIME_BASE_KEY),
    /// a multiple of the 2³⁴ µs clock period) to every time: the wrap count starts there.
    pub fn with_time_base(mut self, base_us: i64) -> Self {
        self.clock.set_shift(base_us);
        self
    }

    #[inline(always)]
    fn word(&mut self, bytes: [u8; 8], events: &mut EventBuffer, triggers: &mut Vec<TriggerEvent>) {
        let (head, mask) = halves(bytes, self.legacy);
        let kind = head >> 28;
        if kind == word::TIME_HIGH {
            self.clock.time_high(head & 0x0FFF_FFFF, &mut self.stats);
            self.time_known = true;
            return;
        }
        if !self.time_known {
            self.stats.words_before_time += 1;
            if kind <= word::CD_ON {
                self.stats.events_before_time += mask.count_ones() as u64;
            }
            return;
        }
        let ts6 = (head >> 22) & 0x3F;
        match kind {
            word::CD_OFF | word::CD_ON => {
                let n = mask.count_ones() as u64;
                if n == 0 {
                    return;
                }
                let x0 = (head >> 11) & 0x7FF;
                let y = head & 0x7FF;
                if y >= self.height {
                    self.stats.out_of_bounds_events += n;
                    return;
                }
                let room = self.width.saturating_sub(x0);
                let m = if room >= 32 {
                    mask
                } else {
                    mask & ((1u32 << room) - 1)
                };
                self.stats.out_of_bounds_events += n - m.count_ones() as u64;
                let t = self.clock.event_time(ts6, &mut self.stats);
                self.stats.cd_events += m.count_ones() as u64;
                append_mask::<4>(events, m, x0 as u16, y as u16, t, kind == word::CD_ON);
            }
            _ => other_word(kind, head, &mut self.clock, &mut self.stats, triggers),
        }
    }
}

impl StreamDecoder for Evt21Decoder {
    fn decode(&mut self, bytes: &[u8], events: &mut EventBuffer, triggers: &mut Vec<TriggerEvent>) {
        let (first, rest) = self.carry.complete(bytes);
        if let Some(b) = first {
            self.stats.words += 1;
            self.word(b, events, triggers);
        }
        let whole = self.carry.split_tail(rest);
        self.stats.words += (whole.len() / 8) as u64;
        for chunk in whole.chunks_exact(8) {
            let mut b = [0u8; 8];
            b.copy_from_slice(chunk);
            self.word(b, events, triggers);
        }
    }

    fn finish(&mut self) {
        self.carry.finish(&mut self.stats);
    }

    fn stats(&self) -> &DecodeStats {
        &self.stats
    }

    fn reset_state(&mut self) {
        self.time_known = false;
        self.carry.clear();
    }
}
