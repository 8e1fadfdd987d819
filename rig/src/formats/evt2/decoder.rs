use super::{other_word, word, Evt2Clock};
use crate::events::{EventBuffer, Geometry, TriggerEvent};
use crate::formats::carry::WordCarry;
use crate::formats::common::{DecodeStats, StreamDecoder, TimePolicy};

/// Streaming EVT 2.0 decoder.
///
/// Like OpenEB, words before the first TIME_HIGH are skipped (their time is unknown) and a
/// TIME_HIGH that steps back by nearly a whole 2³⁴ µs period unrolls a wrap. OTHERS, IMU and
/// CONTINUED words are skipped and counted; events outside the geometry are dropped and counted.
pub struct Evt2Decoder {
    width: u32,
    height: u32,
    clock: Evt2Clock,
    /// A TIME_HIGH has arrived since the start or the last reset.
    time_known: bool,
    stats: DecodeStats,
    carry: WordCarry<4>,
}

impl Evt2Decoder {
    pub fn new(geometry: Option<Geometry>, policy: TimePolicy) -> Self {
        let (width, height) = geometry.map_or((2048, 2048), |g| (g.width as u32, g.height as u32));
        Self {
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
    fn word(&mut self, w: u32, events: &mut EventBuffer, triggers: &mut Vec<TriggerEvent>) {
        let kind = w >> 28;
        if kind == word::TIME_HIGH {
            self.clock.time_high(w & 0x0FFF_FFFF, &mut self.stats);
            self.time_known = true;
            return;
        }
        if !self.time_known {
            self.stats.words_before_time += 1;
            if kind <= word::CD_ON {
                self.stats.events_before_time += 1;
            }
            return;
        }
        let ts6 = (w >> 22) & 0x3F;
        match kind {
            word::CD_OFF | word::CD_ON => {
                let x = (w >> 11) & 0x7FF;
                let y = w & 0x7FF;
                if x >= self.width || y >= self.height {
                    self.stats.out_of_bounds_events += 1;
                    return;
                }
                let t = self.clock.event_time(ts6, &mut self.stats);
                events.push(x as u16, y as u16, t, kind == word::CD_ON);
                self.stats.cd_events += 1;
            }
            _ => other_word(kind, w, &mut self.clock, &mut self.stats, triggers),
        }
    }
}

impl StreamDecoder for Evt2Decoder {
    fn decode(&mut self, bytes: &[u8], events: &mut EventBuffer, triggers: &mut Vec<TriggerEvent>) {
        let (first, rest) = self.carry.complete(bytes);
        if let Some(b) = first {
            self.stats.words += 1;
            self.word(u32::from_le_bytes(b), events, triggers);
        }
        let whole = self.carry.split_tail(rest);
        self.stats.words += (whole.len() / 4) as u64;
        events.reserve(whole.len() / 4);
        for quad in whole.chunks_exact(4) {
            self.word(
                u32::from_le_bytes([quad[0], quad[1], quad[2], quad[3]]),
                events,
                triggers,
            );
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
