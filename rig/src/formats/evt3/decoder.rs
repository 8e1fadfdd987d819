use super::word;
use super::{TIME_LOOP_US, WRAP_THRESHOLD_HIGH};
use crate::events::{EventBuffer, Geometry, TriggerEvent};
use crate::formats::carry::WordCarry;
use crate::formats::common::{DecodeStats, Restatement, ResyncPoint, StreamDecoder, TimePolicy};
use crate::formats::vector::append_mask;

/// Streaming EVT 3.0 decoder.
///
/// Time follows OpenEB: nothing is emitted before the first TIME_HIGH; a TIME_HIGH that steps
/// back by ≥ 2048 units is a wrap of the 24-bit clock (`loop += 1`); a change of TIME_HIGH resets
/// TIME_LOW to 0; repeated identical TIME_HIGH words only set the time. Small backward steps are
/// handled by the [`TimePolicy`]. Vectors (VECT_BASE_X + VECT_12/VECT_8) expand to one event per
/// set bit; OTHERS and CONTINUED words are skipped and counted. Events outside the geometry (if
/// one is given) are dropped and counted.
pub struct Evt3Decoder {
    pub(super) policy: TimePolicy,
    pub(super) width: u32,
    pub(super) height: u32,
    pub(super) stats: DecodeStats,
    pub(super) carry: WordCarry<2>,
    /// A TIME_HIGH has been seen since the start or the last reset: times are known.
    pub(super) started: bool,
    /// A TIME_HIGH has ever been seen (wraps are detected against it).
    pub(super) seen_high: bool,
    pub(super) high: u32,
    pub(super) low: u32,
    pub(super) loops: i64,
    /// Time given to events now (after the policy).
    pub(super) t: i64,
    /// Largest sensor time seen so far.
    pub(super) t_max: i64,
    pub(super) y: u16,
    pub(super) have_y: bool,
    pub(super) base_x: u32,
    pub(super) vector_on: bool,
    pub(super) have_base: bool,
    /// How the words are walked.
    pub(super) path: Evt3Path,
}

/// How the EVT 3.0 decoder walks the words. All give the same events, triggers and counters: the
/// per-word loop defines them, and the block paths hand every block they cannot decode exactly
/// to it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Evt3Path {
    /// AVX-512 blocks of 32 words (x86-64 CPUs with AVX-512 F, BW, VL, VBMI2 and BITALG, and
    /// BMI2): the default there, unless `EVSHUTTER_NO_AVX512` or `EVSHUTTER_NO_SIMD` is set.
    Avx512,
    /// SSE2 blocks of 32 words (x86-64 CPUs with `popcnt`): the default on other x86-64 CPUs,
    /// unless `EVSHUTTER_NO_SIMD` is set.
    Sse2,
    /// One `match` per word: the reference, and the default on other architectures.
    PerWord,
}

impl Evt3Path {
    /// The fastest path this CPU runs.
    fn fastest() -> Self {
        Self::Avx512.or_slower()
    }

    /// `self`, or the next slower path where this CPU cannot run it.
    fn or_slower(self) -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if self == Self::Avx512 && super::simd::available() {
                return Self::Avx512;
            }
            if self != Self::PerWord && super::sse2::available() {
                return Self::Sse2;
            }
        }
        Self::PerWord
    }
}

impl Evt3Decoder {
    /// `geometry`: the sensor size, if known; events outside it are dropped and counted.
    pub fn new(geometry: Option<Geometry>, policy: TimePolicy) -> Self {
        let (width, height) = geometry.map_or((2048, 2048), |g| (g.width as u32, g.height as u32));
        Self {
            policy,
            width,
            height,
            stats: DecodeStats::default(),
            carry: WordCarry::default(),
            started: false,
            seen_high: false,
            high: 0,
            low: 0,
            loops: 0,
            t: 0,
            t_max: i64::MIN,
            y: 0,
            have_y: false,
            base_x: 0,
            vector_on: false,
            have_base: false,
            path: Evt3Path::fastest(),
        }
    }

    /// Adds `base_us` (a stream's [`TIME_BASE_KEY`](crate::formats::raw_header::TIME_BASE_KEY),
    /// a multiple of 2²⁴ µs) to every time: the 24-bit clock's wraps are counted from there.
    /// (A decoder made by [`Evt3Decoder::resume_at`] needs none: its absolute time has it.)
    pub fn with_time_base(mut self, base_us: i64) -> Self {
        self.loops = base_us.max(0) / TIME_LOOP_US;
        self
    }

    /// Walks the words by `path` instead of the fastest this CPU runs (for comparisons); a path
    /// the CPU cannot run gives the next slower one.
    pub fn with_path(mut self, path: Evt3Path) -> Self {
        self.path = path.or_slower();
        self
    }

    /// How this decoder walks the words.
    pub fn path(&self) -> Evt3Path {
        self.path
    }

    /// A block decoder may take over when the time is known and consistent (no held-back
    /// regression) and a row inside the geometry is set (they check only the rows they read).
    #[cfg(target_arch = "x86_64")]
    fn block_ready(&self) -> bool {
        let raw = self.loops * TIME_LOOP_US + ((self.high as i64) << 12) + self.low as i64;
        self.started
            && self.have_y
            && (self.y as u32) < self.height
            && self.t == raw
            && self.t_max == raw
    }

    /// Decodes whole 32-word blocks, each with the SIMD block decoder where it applies and per
    /// word otherwise. Returns the words left (fewer than a block).
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn decode_blocks<'a>(
        &mut self,
        mut words: &'a [u8],
        events: &mut EventBuffer,
        triggers: &mut Vec<TriggerEvent>,
    ) -> &'a [u8] {
        use super::simd::{decode_block, BlockState, BLOCK};
        while words.len() >= 2 * BLOCK {
            if self.block_ready() {
                // A run of SIMD blocks: each consumes at most BLOCK elements of spare capacity,
                // so capacity is checked once per run, and the state stays in `state`.
                let run = (words.len() / (2 * BLOCK)).min(super::simd::MAX_RUN_BLOCKS);
                events.reserve(run * BLOCK + 2 * BLOCK);
                // SAFETY: `Avx512` is set only where `simd::available()` found the CPU features.
                let mut state = unsafe { BlockState::new(self.run_start(), events) };
                let mut decoded = 0;
                // SAFETY: `Avx512` is set only where `simd::available()` found the features; each
                // block holds 64 bytes; capacity covers len + BLOCK per block + 2·BLOCK slack.
                while decoded < run && unsafe { decode_block(words.as_ptr(), &mut state) } {
                    words = &words[2 * BLOCK..];
                    decoded += 1;
                }
                // SAFETY: as above.
                (self.y, self.high, self.low) = unsafe { state.finish(events, &mut self.stats) };
                self.resume_after_run();
                if words.len() < 2 * BLOCK {
                    break;
                }
            }
            let (block, rest) = words.split_at(2 * BLOCK);
            words = rest;
            self.decode_words(block, events, triggers);
        }
        words
    }

    /// Where a run of blocks starts from.
    #[cfg(target_arch = "x86_64")]
    fn run_start(&self) -> super::run::RunStart {
        super::run::RunStart {
            y: self.y,
            high: self.high,
            low: self.low,
            loops: self.loops,
            width: self.width.min(2048) as u16,
            height: self.height.min(2048) as u16,
        }
    }

    /// After a run of blocks has set row, TIME_HIGH and TIME_LOW: the time they give, with no
    /// held-back regression (a run stops before any backward step).
    #[cfg(target_arch = "x86_64")]
    fn resume_after_run(&mut self) {
        self.t = self.loops * TIME_LOOP_US + ((self.high as i64) << 12) + self.low as i64;
        self.t_max = self.t;
    }

    /// [`decode_blocks`](Self::decode_blocks) with the SSE2 block decoder.
    #[cfg(target_arch = "x86_64")]
    fn decode_blocks_sse2<'a>(
        &mut self,
        mut words: &'a [u8],
        events: &mut EventBuffer,
        triggers: &mut Vec<TriggerEvent>,
    ) -> &'a [u8] {
        use super::sse2::{Sse2Run, BLOCK};
        // Blocks handed back in a row make the next tries rarer (up to one in 16 blocks): in a
        // stream of vectors every try fails, and each costs a block's classification.
        let mut failures_in_a_row = 0u32;
        let mut skip = 0usize;
        while words.len() >= 2 * BLOCK {
            if skip > 0 {
                skip -= 1;
            } else if self.block_ready() {
                let run = words.len() / (2 * BLOCK);
                events.reserve(run * BLOCK);
                // SAFETY: capacity covers BLOCK events per block of the run; `events` is left
                // alone until `finish`.
                let mut state = unsafe { Sse2Run::new(self.run_start(), events) };
                let before = words.len();
                // SAFETY: `Sse2` is set only where `sse2::available()` found `popcnt`; each
                // block holds 2·BLOCK bytes.
                while words.len() >= 2 * BLOCK && unsafe { state.decode_block(words.as_ptr()) } {
                    words = &words[2 * BLOCK..];
                }
                // SAFETY: the buffer the run started with.
                (self.y, self.low) = unsafe { state.finish(events, &mut self.stats) };
                self.resume_after_run();
                if words.len() < 2 * BLOCK {
                    break;
                }
                failures_in_a_row = if words.len() < before {
                    1
                } else {
                    failures_in_a_row + 1
                };
                skip = (1 << (failures_in_a_row - 1).min(4)) - 1;
            }
            let (block, rest) = words.split_at(2 * BLOCK);
            words = rest;
            self.decode_words(block, events, triggers);
        }
        words
    }

    /// A decoder that starts reading in the middle of a stream, at a word boundary where a
    /// decoder that had read everything before would hold the time `t_us` (e.g. an entry of a
    /// seek index written after [`Evt3Encoder::force_resync`](super::Evt3Encoder::force_resync)).
    ///
    /// The row and the vector base are unknown until the stream sets them (CD events before that
    /// are dropped and counted in [`DecodeStats::events_missing_y`]); the 24-bit clock's wraps
    /// are counted from `t_us`, so absolute times continue. A negative `t_us` (which no EVT 3.0
    /// stream can hold) is taken as 0.
    pub fn resume_at(geometry: Option<Geometry>, policy: TimePolicy, t_us: i64) -> Self {
        let t = t_us.max(0);
        let mut decoder = Self::new(geometry, policy);
        decoder.started = true;
        decoder.seen_high = true;
        decoder.loops = t / TIME_LOOP_US;
        decoder.high = ((t % TIME_LOOP_US) >> 12) as u32;
        decoder.low = (t & 0xFFF) as u32;
        decoder.t = t;
        decoder.t_max = t;
        decoder
    }

    #[inline]
    fn update_time(&mut self) {
        let raw = self.loops * TIME_LOOP_US + ((self.high as i64) << 12) + self.low as i64;
        if raw < self.t_max {
            self.stats.time_regressions += 1;
            self.stats.max_time_regression_us =
                self.stats.max_time_regression_us.max(self.t_max - raw);
            self.t = match self.policy {
                TimePolicy::Monotonic => self.t_max,
                TimePolicy::Raw => raw,
            };
        } else {
            self.t = raw;
            self.t_max = raw;
        }
    }

    /// Emits the pixels of a vector mask at `base_x + i`.
    #[inline(always)]
    fn emit_vector(&mut self, mask: u32, span: u32, events: &mut EventBuffer) {
        let n = mask.count_ones() as usize;
        if n == 0 {
            return;
        }
        if !self.have_y {
            self.stats.events_missing_y += n as u64;
            return;
        }
        if self.y as u32 >= self.height {
            self.stats.out_of_bounds_events += n as u64;
            return;
        }
        let base = self.base_x;
        let mut m = mask;
        if base + span > self.width {
            // Near the right edge: keep only the in-bounds bits.
            let room = self.width.saturating_sub(base);
            let keep = if room >= 32 {
                u32::MAX
            } else {
                (1u32 << room) - 1
            };
            m &= keep;
            self.stats.out_of_bounds_events += (n - m.count_ones() as usize) as u64;
        }
        self.stats.cd_events += m.count_ones() as u64;
        if span == 12 {
            append_mask::<2>(events, m, base as u16, self.y, self.t, self.vector_on);
        } else {
            append_mask::<1>(events, m, base as u16, self.y, self.t, self.vector_on);
        }
    }

    #[inline(always)]
    pub(super) fn word(
        &mut self,
        w: u16,
        events: &mut EventBuffer,
        triggers: &mut Vec<TriggerEvent>,
    ) {
        let kind = w >> 12;
        if !self.started && kind != word::TIME_HIGH {
            self.stats.words_before_time += 1;
            match kind {
                word::ADDR_X => self.stats.events_before_time += 1,
                word::VECT_12 => self.stats.events_before_time += (w & 0xFFF).count_ones() as u64,
                word::VECT_8 => self.stats.events_before_time += (w & 0xFF).count_ones() as u64,
                _ => {}
            }
            return;
        }
        match kind {
            word::ADDR_X => {
                let x = (w & 0x7FF) as u32;
                if !self.have_y {
                    self.stats.events_missing_y += 1;
                } else if x >= self.width || self.y as u32 >= self.height {
                    self.stats.out_of_bounds_events += 1;
                } else {
                    events.push(x as u16, self.y, self.t, w & 0x800 != 0);
                    self.stats.cd_events += 1;
                }
            }
            word::ADDR_Y => {
                self.y = w & 0x7FF;
                self.have_y = true;
            }
            word::VECT_12 | word::VECT_8 => {
                let (mask, span) = if kind == word::VECT_12 {
                    ((w & 0xFFF) as u32, 12)
                } else {
                    ((w & 0xFF) as u32, 8)
                };
                if !self.have_base {
                    self.stats.events_missing_base += mask.count_ones() as u64;
                    return;
                }
                self.emit_vector(mask, span, events);
                self.base_x += span;
            }
            word::VECT_BASE_X => {
                self.base_x = (w & 0x7FF) as u32;
                self.vector_on = w & 0x800 != 0;
                self.have_base = true;
            }
            word::TIME_LOW => {
                self.low = (w & 0xFFF) as u32;
                self.update_time();
            }
            word::TIME_HIGH => {
                let new_high = (w & 0xFFF) as u32;
                self.stats.time_high_words += 1;
                if !self.started {
                    // First TIME_HIGH, or the first after a reset: a wrap is still detected
                    // against the high seen before the reset.
                    if self.seen_high && self.high >= new_high + WRAP_THRESHOLD_HIGH {
                        self.loops += 1;
                        self.stats.time_wraps += 1;
                    }
                    self.started = true;
                    self.seen_high = true;
                    self.high = new_high;
                    self.low = 0;
                } else if new_high != self.high {
                    if self.high >= new_high + WRAP_THRESHOLD_HIGH {
                        self.loops += 1;
                        self.stats.time_wraps += 1;
                    }
                    self.high = new_high;
                    self.low = 0;
                }
                self.update_time();
            }
            word::EXT_TRIGGER => {
                triggers.push(TriggerEvent {
                    t: self.t,
                    channel: ((w >> 8) & 0xF) as u8,
                    rising: w & 1 != 0,
                });
                self.stats.trigger_events += 1;
            }
            word::OTHERS => self.stats.others_words += 1,
            word::CONTINUED_4 | word::CONTINUED_12 => self.stats.continued_words += 1,
            _ => self.stats.unused_type_words += 1,
        }
    }
}

impl Evt3Decoder {
    /// The per-word loop over whole words.
    #[inline(always)]
    fn decode_words(
        &mut self,
        words: &[u8],
        events: &mut EventBuffer,
        triggers: &mut Vec<TriggerEvent>,
    ) {
        for pair in words.chunks_exact(2) {
            self.word(u16::from_le_bytes([pair[0], pair[1]]), events, triggers);
        }
    }

    /// The same loop compiled for AVX-512 machines: SIMD blocks where they apply, and the
    /// per-word path (whose vector expansion then also uses 512-bit stores) elsewhere.
    ///
    /// # Safety
    /// The CPU must have the features `simd::available()` checks.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(
        enable = "avx2,bmi1,bmi2,lzcnt,popcnt,avx512f,avx512bw,avx512vl,avx512vbmi2,avx512bitalg"
    )]
    unsafe fn decode_words_avx512(
        &mut self,
        words: &[u8],
        events: &mut EventBuffer,
        triggers: &mut Vec<TriggerEvent>,
    ) {
        let rest = self.decode_blocks(words, events, triggers);
        self.decode_words(rest, events, triggers);
    }
}

impl StreamDecoder for Evt3Decoder {
    fn decode(&mut self, bytes: &[u8], events: &mut EventBuffer, triggers: &mut Vec<TriggerEvent>) {
        let (first, whole) = self.carry.words(bytes, &mut self.stats.words);
        if let Some(b) = first {
            self.word(u16::from_le_bytes(b), events, triggers);
        }
        events.reserve(whole.len() / 2);
        match self.path {
            #[cfg(target_arch = "x86_64")]
            Evt3Path::Avx512 => {
                // SAFETY: `Avx512` is set only where `simd::available()` found these features.
                unsafe { self.decode_words_avx512(whole, events, triggers) };
            }
            #[cfg(target_arch = "x86_64")]
            Evt3Path::Sse2 => {
                let rest = self.decode_blocks_sse2(whole, events, triggers);
                self.decode_words(rest, events, triggers);
            }
            // Elsewhere `or_slower` gives only `PerWord`.
            _ => self.decode_words(whole, events, triggers),
        }
    }

    fn finish(&mut self) {
        self.carry.finish(&mut self.stats);
    }

    fn stats(&self) -> &DecodeStats {
        &self.stats
    }

    fn reset_state(&mut self) {
        self.have_y = false;
        self.have_base = false;
        self.started = false;
        self.carry.clear();
    }

    fn resync_point(&self) -> Option<ResyncPoint> {
        if !self.started {
            return None;
        }
        // A row or base off the sensor (possible after vectors ran past the right edge) is not
        // restated: it would be refused by readers that check addresses, and the events a
        // decoder drops for it are the same as those dropped for want of one.
        let y = (self.have_y && (self.y as u32) < self.height).then_some(self.y);
        let base = (self.have_base && self.base_x < self.width)
            .then_some(self.base_x as u16 | (self.vector_on as u16) << 11);
        let words = (self.carry.pending() == 0)
            .then(|| Restatement::new(self.high as u16, self.low as u16, y, base));
        Some(ResyncPoint {
            t_us: self.t,
            words,
        })
    }
}
