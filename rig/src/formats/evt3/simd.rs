//! AVX-512 fast path of the EVT 3.0 decoder: 32 words per step without a branch per word.
//!
//! Sparse real streams (an EVK4 in a quiet scene) are mostly TIME_LOW / EVT_ADDR_Y /
//! EVT_ADDR_X / TIME_HIGH words in an irregular order, so a per-word `match` mispredicts
//! constantly. Here a block of 32 words is decoded with lane-parallel prefix scans: each lane
//! learns the row, TIME_HIGH and TIME_LOW in force after it ("last writer to the left", five
//! permute/blend steps), and the EVT_ADDR_X lanes are compressed into the output columns.
//!
//! The block path handles only what it can do exactly; a block with a vector, trigger, unused
//! word type, event outside the geometry, 24-bit wrap or backward time step returns `false` and
//! the general per-word decoder (which defines the semantics and counts the anomalies) takes
//! it. Both paths must agree bit for bit: the golden tests, the split-invariance fuzz tests and
//! `rig/tests/evt3_simd.rs` check it. `docs/codecs.md` § SIMD says what each step costs.
#![cfg(target_arch = "x86_64")]

use std::arch::x86_64::*;

use super::run::{time_base, RunOutput, RunStart};
use super::word;
use super::WRAP_THRESHOLD_HIGH;
use crate::events::EventBuffer;
use crate::formats::common::DecodeStats;

/// Words per block (lanes of a 512-bit register of u16).
pub(super) const BLOCK: usize = 32;

/// Whether this CPU can run the block decoder (checked once per decoder), and neither
/// `EVSHUTTER_NO_AVX512` nor `EVSHUTTER_NO_SIMD` is set.
pub(super) fn available() -> bool {
    std::env::var_os("EVSHUTTER_NO_SIMD").is_none()
        && std::env::var_os("EVSHUTTER_NO_AVX512").is_none()
        && is_x86_feature_detected!("avx512f")
        && is_x86_feature_detected!("avx512bw")
        && is_x86_feature_detected!("avx512vl")
        && is_x86_feature_detected!("avx512vbmi2")
        && is_x86_feature_detected!("avx512bitalg")
        && is_x86_feature_detected!("bmi2")
        && is_x86_feature_detected!("popcnt")
}

/// The decoder state a block reads and updates, kept in vector registers across a run of
/// blocks: the carried row, TIME_HIGH and TIME_LOW as broadcasts (lane 31 of the previous block
/// broadcast by a permute), so no value goes through memory between blocks.
pub(super) struct BlockState {
    /// The row in force.
    y: __m512i,
    /// TIME_HIGH in force: its 12-bit value, and the whole word (`0x8000 | high`).
    high: __m512i,
    high_word: __m512i,
    /// TIME_LOW in force as the whole word (`0x6000 | low`): the constant-high path scans the
    /// words as they are, without masking the type off.
    low_word: __m512i,
    /// `loops·2²⁴ + high·2¹² − 0x6000` as a broadcast i64: added to a TIME_LOW word, the time.
    time_base: __m512i,
    high_scalar: u32,
    loops: i64,
    /// [`type_limits`] for the sensor.
    limits: __m512i,
    /// Where the next events go.
    out: RunOutput,
    /// Counters summed in registers (kept in the stats they would be written back after every
    /// block, as stores through the output pointers may alias them).
    counts: BlockCounts,
}

/// What a run of blocks adds to [`DecodeStats`], summed in registers (CD events are the
/// growth of the columns). OTHERS and CONTINUED words share one register, in its low and high
/// 32 bits (a run holds at most [`MAX_RUN_BLOCKS`] blocks, so neither half overflows): two
/// separate sums were merged by the compiler into a vector add with register moves to the
/// shuffle port.
#[derive(Default)]
struct BlockCounts {
    time_high_words: u64,
    others_and_continued: u64,
}

/// Longest run of blocks one [`BlockState`] decodes (its 32-bit counters cannot overflow).
pub(super) const MAX_RUN_BLOCKS: usize = 1 << 24;

impl BlockState {
    /// Starts a run of blocks from `start` that appends to `events`.
    ///
    /// # Safety
    /// The CPU must support the features of [`available`]; `events` must not be touched until
    /// [`BlockState::finish`], and every column must have capacity for the run (`BLOCK` more
    /// elements per block plus `2 · BLOCK` slack).
    #[target_feature(enable = "avx512f,avx512bw,avx512vl,avx512vbmi2,avx512bitalg,bmi2,popcnt")]
    #[inline]
    pub(super) unsafe fn new(start: RunStart, events: &mut EventBuffer) -> Self {
        let RunStart { y, high, low, .. } = start;
        Self {
            out: RunOutput::new(events),
            counts: BlockCounts::default(),
            y: _mm512_set1_epi16(y as i16),
            high: _mm512_set1_epi16(high as i16),
            high_word: _mm512_set1_epi16((word::TIME_HIGH << 12 | high as u16) as i16),
            low_word: _mm512_set1_epi16((word::TIME_LOW << 12 | low as u16) as i16),
            time_base: _mm512_set1_epi64(start.time_base()),
            high_scalar: high,
            loops: start.loops,
            limits: type_limits(start.width, start.height),
        }
    }

    /// Ends the run: sets the columns' length, adds the counts to `stats`, and returns the
    /// (row, TIME_HIGH, TIME_LOW) in force after the last decoded block.
    ///
    /// # Safety
    /// The CPU must support the features of [`available`]; `events` must be the buffer the
    /// run started with.
    #[target_feature(enable = "avx512f,avx512bw,avx512vl,avx512vbmi2,avx512bitalg,bmi2,popcnt")]
    #[inline]
    pub(super) unsafe fn finish(
        &self,
        events: &mut EventBuffer,
        stats: &mut DecodeStats,
    ) -> (u16, u32, u32) {
        self.out.finish(events, stats);
        let c = &self.counts;
        stats.time_high_words += c.time_high_words;
        stats.others_words += c.others_and_continued & 0xFFFF_FFFF;
        stats.continued_words += c.others_and_continued >> 32;
        (
            last_lane_u16(self.y),
            self.high_scalar,
            (last_lane_u16(self.low_word) & 0xFFF) as u32,
        )
    }
}

/// Lane 31 of `v` in every lane.
#[inline(always)]
unsafe fn broadcast_last(v: __m512i) -> __m512i {
    _mm512_permutexvar_epi16(_mm512_set1_epi16(31), v)
}

/// `SHIFT_INDEX[k][i] = i - 2^k` (lanes below 2^k read lane 0; their result is masked away).
static SHIFT_INDEX: [[i16; 32]; 5] = {
    let mut table = [[0i16; 32]; 5];
    let mut k = 0;
    while k < 5 {
        let mut i = 0;
        while i < 32 {
            let v = i as i16 - (1 << k);
            table[k][i] = if v < 0 { 0 } else { v };
            i += 1;
        }
        k += 1;
    }
    table
};

/// For each lane: the value of the nearest lane at or left of it whose bit is set in `valid`,
/// or `carry` if there is none.
///
/// Doubling steps of 1, 2, 4 and 8 lanes always run; the 16-lane step only if some lane after
/// the first writer is still uncovered. (With a branch after three steps, a quarter of the EVK4
/// file's blocks took it — a mispredicted branch costs more than the fourth step.)
#[inline(always)]
unsafe fn last_writer(
    values: __m512i,
    valid: __mmask32,
    carry: __m512i,
    shifts: &[__m512i; 5],
) -> __m512i {
    let mut v = values;
    let mut m = valid;
    let step = |v: &mut __m512i, m: &mut __mmask32, k: usize| {
        let shifted = _mm512_permutexvar_epi16(shifts[k], *v);
        // Lanes that already have a writer keep it; the others look 2^k lanes further left.
        *v = _mm512_mask_blend_epi16(*m, shifted, *v);
        *m |= *m << (1u32 << k);
    };
    step(&mut v, &mut m, 0);
    step(&mut v, &mut m, 1);
    step(&mut v, &mut m, 2);
    step(&mut v, &mut m, 3);
    // Lanes before the first writer take the carry; all others must be covered. After four
    // steps (16 lanes) they almost always are, so this branch predicts well.
    let before_first = valid.wrapping_sub(1) & !valid;
    if m | before_first != u32::MAX {
        step(&mut v, &mut m, 4);
    }
    _mm512_mask_blend_epi16(m, carry, v)
}

/// For each lane, the maximum of `values` over the lanes at or left of it and of `floor`:
/// five doubling steps of unsigned maxima (no mask registers, whose moves share the saturated
/// shuffle port). All five always run: skipping the last when no lane needs it saved less than
/// the integer work and branch to decide it cost.
#[inline(always)]
unsafe fn running_max(values: __m512i, floor: __m512i, shifts: &[__m512i; 5]) -> __m512i {
    let mut v = values;
    for idx in shifts {
        v = _mm512_max_epu16(v, _mm512_permutexvar_epi16(*idx, v));
    }
    _mm512_max_epu16(v, floor)
}

/// The row in force after each lane: a running maximum of `lane · 2¹¹ + row` over the
/// EVT_ADDR_Y lanes (later lanes win, the 11-bit row rides along) and of the carried row,
/// which loses to every row word of the block because lane 0 counts as lane 1 there (a block
/// with row words in both lanes 0 and 1 goes to the general decoder).
#[inline(always)]
unsafe fn last_row(coord: __m512i, rows: Early, carry: __m512i, shifts: &[__m512i; 5]) -> __m512i {
    let lane = _mm512_loadu_si512(ROW_KEYS.as_ptr().cast());
    let keyed = _mm512_maskz_mov_epi16(rows.0, _mm512_or_si512(lane, coord));
    _mm512_and_si512(running_max(keyed, carry, shifts), _mm512_set1_epi16(0x7FF))
}

/// `ROW_KEYS[i] = max(i, 1) << 11`: the lane part of the row scan's keys.
static ROW_KEYS: [u16; 32] = {
    let mut t = [0u16; 32];
    let mut i = 0;
    while i < 32 {
        t[i] = (if i == 0 { 1 } else { i as u16 }) << 11;
        i += 1;
    }
    t
};

/// Lane 31 of a u16 vector. A store and a scalar load (store-forwarded) keep the shuffle
/// port, which the scans and compressions saturate, free.
#[inline(always)]
unsafe fn last_lane_u16(v: __m512i) -> u16 {
    let mut lanes = [0u16; 32];
    _mm512_storeu_si512(lanes.as_mut_ptr().cast(), v);
    lanes[31]
}

/// Per type, the largest coordinate (bits 10..0) the block decoder accepts, plus one: the sensor
/// width for EVT_ADDR_X, its height for EVT_ADDR_Y, everything for the time, OTHERS and
/// CONTINUED words, and nothing for vectors, triggers and the unused types — one lookup and
/// one compare send every block the general decoder must take (or that holds an event outside
/// the geometry, which it counts) there.
#[inline(always)]
unsafe fn type_limits(width: u16, height: u16) -> __m512i {
    let mut table = [0u16; 32];
    table[word::ADDR_Y as usize] = height;
    table[word::ADDR_X as usize] = width;
    for t in [
        word::TIME_LOW,
        word::TIME_HIGH,
        word::OTHERS,
        word::CONTINUED_4,
        word::CONTINUED_12,
    ] {
        table[t as usize] = u16::MAX;
    }
    _mm512_loadu_si512(table.as_ptr().cast())
}

/// `vpshufbitqmb` controls: for each qword (words 4j..4j+3) the output byte j holds type bit
/// `hi` of the four words in its low nibble and type bit `lo` in its high nibble.
const fn type_bit_control(hi: u8, lo: u8) -> [u8; 64] {
    let mut c = [0u8; 64];
    let mut j = 0;
    while j < 8 {
        let mut k = 0;
        while k < 4 {
            c[8 * j + k] = 16 * k as u8 + hi;
            c[8 * j + 4 + k] = 16 * k as u8 + lo;
            k += 1;
        }
        j += 1;
    }
    c
}
static CONTROL_BITS_15_14: [u8; 64] = type_bit_control(15, 14);
static CONTROL_BITS_13_12: [u8; 64] = type_bit_control(13, 12);

/// A type mask computed by a vector compare straight from the words, for the scans that start a
/// block's longest dependency chains (the [`TypeMasks`] path through integer registers takes
/// some 10 cycles longer; its masks serve the branches and counts, which can wait).
#[derive(Clone, Copy)]
struct Early(__mmask32);

/// The word types of a block as masks (bit i: word i).
struct TypeMasks {
    y: u32,
    x: u32,
    low: u32,
    high: u32,
    others: u32,
    continued: u32,
}

/// Type masks of a block that passed the [`type_limits`] check, so only the types 0x0, 0x2, 0x6,
/// 0x7, 0x8, 0xE and 0xF occur. The four type bits are gathered by two bit shuffles (one
/// instruction each, where a compare per type would cost a vector instruction per type) and
/// split into bit planes by `pext`; the classes are then integer logic, off the vector ports.
#[inline(always)]
unsafe fn type_masks(w: __m512i) -> TypeMasks {
    const LOW_NIBBLES: u64 = 0x0F0F_0F0F_0F0F_0F0F;
    let hi =
        _mm512_bitshuffle_epi64_mask(w, _mm512_loadu_si512(CONTROL_BITS_15_14.as_ptr().cast()));
    let lo =
        _mm512_bitshuffle_epi64_mask(w, _mm512_loadu_si512(CONTROL_BITS_13_12.as_ptr().cast()));
    let b3 = _pext_u64(hi, LOW_NIBBLES) as u32;
    let b2 = _pext_u64(hi, !LOW_NIBBLES) as u32;
    let b1 = _pext_u64(lo, LOW_NIBBLES) as u32;
    let b0 = _pext_u64(lo, !LOW_NIBBLES) as u32;
    // 0x0 = 0000, 0x2 = 0010, 0x6 = 0110, 0x7 = 0111, 0x8 = 1000, 0xE = 1110, 0xF = 1111.
    TypeMasks {
        y: !(b3 | b1),
        x: b1 & !b2,
        low: b2 & !(b3 | b0),
        high: b3 & !b1,
        others: b3 & b2 & !b0,
        continued: b0,
    }
}

/// Decodes one block of exactly 32 words at `words` into the run's output and updates `state`.
/// Returns `false`, changing nothing, if the block needs the general decoder.
///
/// # Safety
/// The CPU must support the features of [`available`]; `words` must point to 64 readable bytes;
/// the run's columns must have capacity for `state.out.len + 64` elements.
#[target_feature(enable = "avx512f,avx512bw,avx512vl,avx512vbmi2,avx512bitalg,bmi2,popcnt")]
#[inline]
pub(super) unsafe fn decode_block(words: *const u8, state: &mut BlockState) -> bool {
    let w = _mm512_loadu_si512(words.cast());
    let coord = _mm512_and_si512(w, _mm512_set1_epi16(0x7FF));
    // Vectors, triggers, unused types and events outside the geometry go to the general decoder.
    let limit = _mm512_permutexvar_epi16(_mm512_srli_epi16::<12>(w), state.limits);
    if _mm512_cmpge_epu16_mask(coord, limit) != 0 {
        return false;
    }
    let masks = type_masks(w);
    if masks.y & 3 == 3 {
        return false; // row words in lanes 0 and 1: see `last_row`
    }
    let type_bits = _mm512_and_si512(w, _mm512_set1_epi16(0xF000u16 as i16));
    let early_y = Early(_mm512_testn_epi16_mask(
        w,
        _mm512_set1_epi16(0xF000u16 as i16),
    ));
    let early_low = Early(_mm512_cmpeq_epi16_mask(
        type_bits,
        _mm512_set1_epi16((word::TIME_LOW << 12) as i16),
    ));
    let shifts = SHIFT_INDEX.map(|idx| _mm512_loadu_si512(idx.as_ptr().cast()));

    // TIME_HIGH words mostly repeat the value in force (it changes every 4096 µs): then the
    // time is the carried high with the TIME_LOW in force, and only TIME_LOW needs a scan.
    if _mm512_mask_cmpneq_epi16_mask(masks.high, w, state.high_word) == 0 {
        // While TIME_LOW never steps back, the TIME_LOW word in force is the running maximum of
        // the TIME_LOW words and the carried one, and a TIME_LOW below the maximum at its own
        // lane is a step back, which the general decoder handles.
        let low = running_max(
            _mm512_maskz_mov_epi16(early_low.0, w),
            state.low_word,
            &shifts,
        );
        if _mm512_mask_cmplt_epu16_mask(early_low.0, w, low) != 0 {
            return false; // time steps back: the general decoder applies the time policy
        }
        let y = last_row(coord, early_y, state.y, &shifts);
        let (tp, kept) = store_events(state, w, masks.x, y);
        store_times_constant_high(tp, masks.x, kept, low, state.time_base);
        state.low_word = broadcast_last(low);
    } else {
        let payload = _mm512_and_si512(w, _mm512_set1_epi16(0xFFF));
        let Some(times) = times_with_high_changes(payload, &masks, state, &shifts) else {
            return false;
        };
        let y = last_row(coord, early_y, state.y, &shifts);
        let (tp, _) = store_events(state, w, masks.x, y);
        store_times_varying(tp, masks.x, times.t_lo, times.t_hi, state.loops);
        state.high = broadcast_last(times.high);
        state.high_word = _mm512_or_si512(
            state.high,
            _mm512_set1_epi16((word::TIME_HIGH << 12) as i16),
        );
        state.high_scalar = last_lane_u16(times.high) as u32;
        state.time_base = _mm512_set1_epi64(time_base(state.loops, state.high_scalar));
        state.low_word = _mm512_or_si512(
            broadcast_last(times.low),
            _mm512_set1_epi16((word::TIME_LOW << 12) as i16),
        );
    }
    let counts = &mut state.counts;
    counts.time_high_words += masks.high.count_ones() as u64;
    counts.others_and_continued +=
        masks.others.count_ones() as u64 | (masks.continued.count_ones() as u64) << 32;
    true
}

/// Stores x, polarity and row of the EVT_ADDR_X lanes `keep` (rows `y` per lane), advances
/// the run's length and event count, and returns where the events' times go and how many
/// there are.
#[target_feature(enable = "avx512f,avx512bw,avx512vl,avx512vbmi2,avx512bitalg,bmi2,popcnt")]
#[inline]
unsafe fn store_events(
    state: &mut BlockState,
    w: __m512i,
    keep: __mmask32,
    y: __m512i,
) -> (*mut i64, usize) {
    let kept = keep.count_ones() as usize;
    let len = state.out.len;
    // One compression gives x and polarity (bit 11) of the kept words.
    let kept_words = _mm512_maskz_compress_epi16(keep, w);
    _mm512_storeu_si512(
        state.out.x.add(len).cast(),
        _mm512_and_si512(kept_words, _mm512_set1_epi16(0x7FF)),
    );
    // Polarity as a mask, then bytes 0/1 (valid `bool`s) by a masked move: two instructions.
    // (Written with intrinsics, the compiler turns this into a shift, a narrowing shuffle and
    // an AND: four micro-ops, two of them on the shuffle port.)
    let on: __mmask32;
    std::arch::asm!(
        "vptestmw {on}, {words}, {bit}",
        on = out(kreg) on,
        words = in(zmm_reg) kept_words,
        bit = in(zmm_reg) _mm512_set1_epi16(0x800),
        options(pure, nomem, nostack, preserves_flags),
    );
    _mm256_storeu_si256(
        state.out.on.add(len).cast(),
        _mm256_maskz_mov_epi8(on, _mm256_set1_epi8(1)),
    );
    _mm512_storeu_si512(
        state.out.y.add(len).cast(),
        _mm512_maskz_compress_epi16(keep, y),
    );
    state.y = broadcast_last(y);
    state.out.len = len + kept;
    (state.out.t.add(len), kept)
}

/// The times in force after each lane of a block in which TIME_HIGH changes: per-lane high and
/// low, and the 24-bit times of the lower and upper 16 lanes as u32.
struct VaryingTimes {
    high: __m512i,
    low: __m512i,
    t_lo: __m512i,
    t_hi: __m512i,
}

/// Times of a block in which TIME_HIGH changes; `None` if it wraps or steps back (the general
/// decoder takes those).
#[inline(always)]
unsafe fn times_with_high_changes(
    payload: __m512i,
    masks: &TypeMasks,
    state: &BlockState,
    shifts: &[__m512i; 5],
) -> Option<VaryingTimes> {
    let (m_high, m_low, carry_high) = (masks.high, masks.low, state.high);
    let carry_low = _mm512_and_si512(state.low_word, _mm512_set1_epi16(0xFFF));
    let high = last_writer(payload, m_high, carry_high, shifts);
    let high_before = _mm512_mask_permutexvar_epi16(carry_high, !1u32, shifts[0], high);
    let wrap_limit = _mm512_add_epi16(payload, _mm512_set1_epi16(WRAP_THRESHOLD_HIGH as i16));
    if m_high & _mm512_cmpge_epu16_mask(high_before, wrap_limit) != 0 {
        return None; // a 24-bit wrap: the general decoder counts the loop
    }
    // TIME_LOW in force: set by TIME_LOW words, reset to 0 by a TIME_HIGH that changes the high.
    let high_changed = m_high & _mm512_cmpneq_epi16_mask(payload, high_before);
    let low = last_writer(
        _mm512_maskz_mov_epi16(m_low, payload),
        m_low | high_changed,
        carry_low,
        shifts,
    );
    let time24 = |h: __m256i, l: __m256i| {
        _mm512_or_si512(
            _mm512_slli_epi32::<12>(_mm512_cvtepu16_epi32(h)),
            _mm512_cvtepu16_epi32(l),
        )
    };
    let t_lo = time24(_mm512_castsi512_si256(high), _mm512_castsi512_si256(low));
    let t_hi = time24(
        _mm512_extracti64x4_epi64::<1>(high),
        _mm512_extracti64x4_epi64::<1>(low),
    );
    let carry_time = ((state.high_scalar << 12) | last_lane_u16(carry_low) as u32) as i32;
    let prev_lo = _mm512_alignr_epi32::<15>(t_lo, _mm512_set1_epi32(carry_time));
    let prev_hi = _mm512_alignr_epi32::<15>(t_hi, t_lo);
    if _mm512_cmplt_epu32_mask(t_lo, prev_lo) | _mm512_cmplt_epu32_mask(t_hi, prev_hi) != 0 {
        return None; // time steps back: the general decoder applies the time policy
    }
    Some(VaryingTimes {
        high,
        low,
        t_lo,
        t_hi,
    })
}

/// Stores the times of the kept events when TIME_HIGH is constant: the kept TIME_LOWs are
/// compressed as u16 and widened onto `loops·2²⁴ + high·2¹²`. Two groups of eight always (no
/// branch on the usual counts), the other two only for blocks of more than 16 events.
#[inline(always)]
unsafe fn store_times_constant_high(
    tp: *mut i64,
    keep: __mmask32,
    kept: usize,
    low: __m512i,
    base: __m512i,
) {
    let lows = _mm512_maskz_compress_epi16(keep, low);
    let widen = |piece: __m128i| _mm512_add_epi64(_mm512_cvtepu16_epi64(piece), base);
    _mm512_storeu_si512(tp.cast(), widen(_mm512_castsi512_si128(lows)));
    _mm512_storeu_si512(
        tp.add(8).cast(),
        widen(_mm512_extracti32x4_epi32::<1>(lows)),
    );
    if kept > 16 {
        _mm512_storeu_si512(
            tp.add(16).cast(),
            widen(_mm512_extracti32x4_epi32::<2>(lows)),
        );
        _mm512_storeu_si512(
            tp.add(24).cast(),
            widen(_mm512_extracti32x4_epi32::<3>(lows)),
        );
    }
}

/// Stores the times of the kept events from the per-lane 24-bit times: each half is compressed
/// as u32, widened to i64 and stored; the upper half's stores start where the lower half's kept
/// events end and overwrite its unused tail. Everything stays in registers (a round trip through
/// a stack array would stall on store forwarding).
#[inline(always)]
unsafe fn store_times_varying(
    tp: *mut i64,
    keep: __mmask32,
    t_lo: __m512i,
    t_hi: __m512i,
    loops: i64,
) {
    let keep_lo = (keep & 0xFFFF) as __mmask16;
    let kept_lo = keep_lo.count_ones() as usize;
    let loop_base = _mm512_set1_epi64(loops << 24);
    let store_half = |dst: *mut i64, times: __m512i| {
        let widen = |t32: __m256i| _mm512_add_epi64(_mm512_cvtepu32_epi64(t32), loop_base);
        _mm512_storeu_si512(dst.cast(), widen(_mm512_castsi512_si256(times)));
        _mm512_storeu_si512(
            dst.add(8).cast(),
            widen(_mm512_extracti64x4_epi64::<1>(times)),
        );
    };
    store_half(tp, _mm512_maskz_compress_epi32(keep_lo, t_lo));
    store_half(
        tp.add(kept_lo),
        _mm512_maskz_compress_epi32((keep >> 16) as __mmask16, t_hi),
    );
}
