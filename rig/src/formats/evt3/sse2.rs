//! SSE2 fast path of the EVT 3.0 decoder, for x86-64 CPUs without the AVX-512 block decoder
//! (Intel client CPUs since Alder Lake, AMD before Zen 4): 32 words per step, no branch per word.
//!
//! The per-word `match` mispredicts on most words of a sparse sensor stream. Here a block's word
//! types become masks by compares and `movemask`; the TIME_LOW word and the row in force after
//! each lane are prefix maxima within each 128-bit vector (three byte-shift steps) carried from
//! vector to vector, as in the AVX-512 decoder; then a loop over the `EVT_ADDR_X` lanes writes
//! the events. What the block path does not handle exactly — vectors, triggers, unused types,
//! events outside the geometry, a TIME_HIGH that changes the high, a TIME_LOW that steps back,
//! row words in lanes 0 and 1 of a vector (see [`row_keys`]) — hands the block to the per-word decoder,
//! which defines the semantics, with nothing changed. `rig/tests/evt3_simd.rs` checks that both
//! agree bit for bit.
#![cfg(target_arch = "x86_64")]

use std::arch::x86_64::*;

use super::run::{RunOutput, RunStart};
use super::word;
use crate::events::EventBuffer;
use crate::formats::common::DecodeStats;

/// Words per block.
pub(super) const BLOCK: usize = 32;

/// Whether this CPU can run the block decoder (SSE2 is part of x86-64; `popcnt` nearly always)
/// and `EVSHUTTER_NO_SIMD` is not set.
pub(super) fn available() -> bool {
    std::env::var_os("EVSHUTTER_NO_SIMD").is_none() && is_x86_feature_detected!("popcnt")
}

/// The decoder state a run of blocks reads and updates, in locals for the whole run.
pub(super) struct Sse2Run {
    /// The row in force.
    y: u16,
    /// TIME_LOW in force as the whole word (`0x6000 | low`).
    low_word: u16,
    /// TIME_HIGH in force as the whole word (`0x8000 | high`).
    high_word: u16,
    /// `loops·2²⁴ + high·2¹² − 0x6000`: added to a TIME_LOW word, the time.
    time_base: i64,
    width: u16,
    height: u16,
    out: RunOutput,
    time_high_words: u64,
    others_words: u64,
    continued_words: u64,
}

impl Sse2Run {
    /// Starts a run from `start` that appends to `events`.
    ///
    /// # Safety
    /// `events` must not be touched until [`Sse2Run::finish`], and every column must have
    /// capacity for the run ([`BLOCK`] more elements per block).
    pub(super) unsafe fn new(start: RunStart, events: &mut EventBuffer) -> Self {
        Self {
            y: start.y,
            low_word: word::TIME_LOW << 12 | start.low as u16,
            high_word: word::TIME_HIGH << 12 | start.high as u16,
            time_base: start.time_base(),
            width: start.width,
            height: start.height,
            out: RunOutput::new(events),
            time_high_words: 0,
            others_words: 0,
            continued_words: 0,
        }
    }

    /// Ends the run: sets the columns' length, adds the counts to `stats`, and returns the row
    /// and TIME_LOW in force.
    ///
    /// # Safety
    /// `events` must be the buffer the run started with.
    pub(super) unsafe fn finish(
        &self,
        events: &mut EventBuffer,
        stats: &mut DecodeStats,
    ) -> (u16, u32) {
        self.out.finish(events, stats);
        stats.time_high_words += self.time_high_words;
        stats.others_words += self.others_words;
        stats.continued_words += self.continued_words;
        (self.y, (self.low_word & 0xFFF) as u32)
    }

    /// Decodes one block of [`BLOCK`] words (`2 · BLOCK` bytes at `block`). Returns `false`,
    /// changing nothing the buffer shows, if the block needs the per-word decoder.
    ///
    /// # Safety
    /// The CPU must have `popcnt`; `block` must point to `2 · BLOCK` readable bytes; the run's
    /// columns must have room for [`BLOCK`] more events.
    #[target_feature(enable = "popcnt")]
    #[inline]
    pub(super) unsafe fn decode_block(&mut self, block: *const u8) -> bool {
        let v: [__m128i; 4] =
            std::array::from_fn(|k| _mm_loadu_si128(block.add(16 * k).cast::<__m128i>()));
        let types = v.map(|w| _mm_srli_epi16::<12>(w));
        let of_type = |t: u16| types.map(|ty| _mm_cmpeq_epi16(ty, _mm_set1_epi16(t as i16)));
        let is_y = of_type(word::ADDR_Y);
        let is_x = of_type(word::ADDR_X);
        let is_low = of_type(word::TIME_LOW);
        let is_high = of_type(word::TIME_HIGH);
        let is_others = of_type(word::OTHERS);
        // CONTINUED_4 = 0x7 and CONTINUED_12 = 0xF: the types whose low three bits are set.
        let is_continued = types
            .map(|ty| _mm_cmpeq_epi16(_mm_or_si128(ty, _mm_set1_epi16(8)), _mm_set1_epi16(15)));
        let (m_y, m_x, m_low, m_high) = (mask(is_y), mask(is_x), mask(is_low), mask(is_high));
        let (m_others, m_continued) = (mask(is_others), mask(is_continued));
        if m_y | m_x | m_low | m_high | m_others | m_continued != u32::MAX {
            return false; // vectors, triggers, unused types
        }
        if m_y & m_y >> 1 & 0x0101_0101 != 0 {
            return false; // row words in lanes 0 and 1 of a vector: see `row_keys`
        }
        let high_word = _mm_set1_epi16(self.high_word as i16);
        if m_high & !mask(v.map(|w| _mm_cmpeq_epi16(w, high_word))) != 0 {
            return false; // TIME_HIGH changes (or wraps)
        }

        // TIME_LOW words in force: prefix maxima of the TIME_LOW words (0x6xxx: positive as
        // i16) and the carried one; a TIME_LOW below the maximum at its own lane steps back.
        let mut lows = [0u16; BLOCK];
        let mut carry = _mm_set1_epi16(self.low_word as i16);
        let mut back = _mm_setzero_si128();
        for k in 0..4 {
            let m = _mm_max_epi16(prefix_max(_mm_and_si128(v[k], is_low[k])), carry);
            back = _mm_or_si128(back, _mm_and_si128(_mm_cmpgt_epi16(m, v[k]), is_low[k]));
            _mm_storeu_si128(lows.as_mut_ptr().add(8 * k).cast(), m);
            carry = broadcast_lane_7(m);
        }
        if _mm_movemask_epi8(back) != 0 {
            return false; // time steps back: the per-word decoder applies the time policy
        }

        // Rows in force: prefix maxima of `lane · 2¹¹ + row` over the row words of each vector
        // (lanes counted within the vector, so the keys stay positive as i16) and of the row
        // carried from the vector before, which every row word of the vector beats.
        let mut rows = [0u16; BLOCK];
        let coord_bits = _mm_set1_epi16(0x7FF);
        let keys = row_keys();
        let mut carry = _mm_set1_epi16(self.y as i16);
        for k in 0..4 {
            let rows_k =
                _mm_and_si128(_mm_or_si128(keys, _mm_and_si128(v[k], coord_bits)), is_y[k]);
            let m = _mm_and_si128(_mm_max_epi16(prefix_max(rows_k), carry), coord_bits);
            _mm_storeu_si128(rows.as_mut_ptr().add(8 * k).cast(), m);
            carry = broadcast_lane_7(m);
        }

        // The events, written past the columns' length: only a block that holds no event
        // outside the geometry moves the length on.
        let mut out_of_bounds = false;
        let mut n = 0;
        let mut columns = m_x;
        while columns != 0 {
            let i = columns.trailing_zeros() as usize;
            columns &= columns - 1;
            let w = u16::from_le_bytes([*block.add(2 * i), *block.add(2 * i + 1)]);
            let (x, y) = (w & 0x7FF, rows[i]);
            out_of_bounds |= (x >= self.width) | (y >= self.height);
            let (out, at) = (&self.out, self.out.len + n);
            *out.x.add(at) = x;
            *out.y.add(at) = y;
            *out.t.add(at) = self.time_base + lows[i] as i64;
            *out.on.add(at) = w & 0x800 != 0;
            n += 1;
        }
        if out_of_bounds {
            return false; // the per-word decoder counts the events outside the geometry
        }
        self.out.len += n;
        self.y = rows[BLOCK - 1];
        self.low_word = lows[BLOCK - 1];
        self.time_high_words += m_high.count_ones() as u64;
        self.others_words += m_others.count_ones() as u64;
        self.continued_words += m_continued.count_ones() as u64;
        true
    }
}

/// One bit per lane (word) of four compare results.
#[inline(always)]
unsafe fn mask(lanes: [__m128i; 4]) -> u32 {
    let lo = _mm_movemask_epi8(_mm_packs_epi16(lanes[0], lanes[1])) as u32;
    let hi = _mm_movemask_epi8(_mm_packs_epi16(lanes[2], lanes[3])) as u32;
    lo | hi << 16
}

/// For each of the eight lanes, the signed maximum over the lanes at or left of it.
#[inline(always)]
unsafe fn prefix_max(v: __m128i) -> __m128i {
    let v = _mm_max_epi16(v, _mm_slli_si128::<2>(v));
    let v = _mm_max_epi16(v, _mm_slli_si128::<4>(v));
    _mm_max_epi16(v, _mm_slli_si128::<8>(v))
}

/// Lane 7 in every lane.
#[inline(always)]
unsafe fn broadcast_lane_7(v: __m128i) -> __m128i {
    _mm_shuffle_epi32::<0xFF>(_mm_shufflehi_epi16::<0xFF>(v))
}

/// The lane part `max(lane, 1) << 11` of the row keys (lanes counted within a vector): lane 0
/// counts as lane 1, so the carried row (below `1 << 11`) loses to any row word of the vector;
/// a block with row words in both lanes 0 and 1 of a vector goes to the per-word decoder.
#[inline(always)]
unsafe fn row_keys() -> __m128i {
    _mm_setr_epi16(
        1 << 11,
        1 << 11,
        2 << 11,
        3 << 11,
        4 << 11,
        5 << 11,
        6 << 11,
        7 << 11,
    )
}
