//! AVX-512 fast path of the EVT 3.0 decoder: 32 words per step without a branch per word.
//!
//! Sparse real streams (an EVK4 in a quiet scene) are mostly TIME_LOW / EVT_ADDR_Y /
//! EVT_ADDR_X / TIME_HIGH words in an irregular order, so a per-word `match` mispredicts
//! constantly. Here a block of 32 words is decoded with lane-parallel prefix scans: each lane
//! learns the row, TIME_HIGH and TIME_LOW in force after it ("last writer to the left", five
//! permute/blend steps), and the EVT_ADDR_X lanes are compressed into the output columns.
//!
//! The block path handles only what it can do exactly; a block with a vector, trigger,
//! 24-bit wrap or backward time step returns `false` and the general per-word decoder (which
//! defines the semantics) takes it. Both paths must agree bit for bit: the golden tests, the
//! split-invariance fuzz tests and `simd_matches_scalar` check it.
#![cfg(target_arch = "x86_64")]

use std::arch::x86_64::*;

use super::word;
use super::WRAP_THRESHOLD_HIGH;
use crate::events::EventBuffer;
use crate::formats::common::DecodeStats;

/// Words per block (lanes of a 512-bit register of u16).
pub(super) const BLOCK: usize = 32;

/// Whether this CPU can run the block decoder (checked once per decoder).
pub(super) fn available() -> bool {
    std::env::var_os("EVSHUTTER_NO_SIMD").is_none()
        && is_x86_feature_detected!("avx512f")
        && is_x86_feature_detected!("avx512bw")
        && is_x86_feature_detected!("avx512vl")
        && is_x86_feature_detected!("avx512vbmi2")
        && is_x86_feature_detected!("popcnt")
}

/// The decoder state a block reads and updates.
pub(super) struct BlockState {
    pub y: u16,
    pub high: u32,
    pub low: u32,
    pub loops: i64,
    pub width: u16,
    pub height: u16,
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
/// Doubling steps of 1, 2 and 4 lanes always run (no data-dependent branch); the 8- and 16-lane
/// steps run only if some lane after the first writer is still uncovered. Rows and TIME_LOW are
/// rewritten every few words in real streams, so that branch is predictable per field.
#[inline(always)]
unsafe fn last_writer(
    values: __m512i,
    valid: __mmask32,
    carry: u16,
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
    // Lanes before the first writer take the carry; all others must be covered.
    let before_first = valid.wrapping_sub(1) & !valid;
    if m | before_first != u32::MAX {
        step(&mut v, &mut m, 3);
        step(&mut v, &mut m, 4);
    }
    _mm512_mask_blend_epi16(m, _mm512_set1_epi16(carry as i16), v)
}

/// Lane 31 of a u16 vector. A store and a scalar load (store-forwarded) keep the shuffle
/// port, which the scans and compressions saturate, free.
#[inline(always)]
unsafe fn last_lane_u16(v: __m512i) -> u16 {
    let mut lanes = [0u16; 32];
    _mm512_storeu_si512(lanes.as_mut_ptr().cast(), v);
    lanes[31]
}

/// Decodes one block of exactly 32 words at `words` into `events` (which must have room for
/// 64 more elements per column) and updates `state` and `stats`. Returns `false`, changing
/// nothing, if the block needs the general decoder.
///
/// # Safety
/// The CPU must support the features of [`available`]; `words` must point to 64 readable bytes;
/// every column of `events` must have capacity for `len + 64` elements.
#[target_feature(enable = "avx512f,avx512bw,avx512vl,avx512vbmi2,popcnt")]
#[inline]
pub(super) unsafe fn decode_block(
    words: *const u8,
    state: &mut BlockState,
    events: &mut EventBuffer,
    stats: &mut DecodeStats,
) -> bool {
    let w = _mm512_loadu_si512(words.cast());
    let kind = _mm512_srli_epi16::<12>(w);
    let is = |k: u16| _mm512_cmpeq_epi16_mask(kind, _mm512_set1_epi16(k as i16));
    // Vectors (types 3, 4, 5) and triggers (0xA) go to the general decoder.
    let vector = _mm512_cmplt_epu16_mask(
        _mm512_sub_epi16(kind, _mm512_set1_epi16(word::VECT_BASE_X as i16)),
        _mm512_set1_epi16(3),
    );
    if vector | is(word::EXT_TRIGGER) != 0 {
        return false;
    }
    let m_y = is(word::ADDR_Y);
    let m_x = is(word::ADDR_X);
    let m_low = is(word::TIME_LOW);
    let m_high = is(word::TIME_HIGH);
    let payload = _mm512_and_si512(w, _mm512_set1_epi16(0xFFF));
    let coord = _mm512_and_si512(w, _mm512_set1_epi16(0x7FF));
    let shifts = SHIFT_INDEX.map(|idx| _mm512_loadu_si512(idx.as_ptr().cast()));

    // TIME_HIGH in force after each lane. TIME_HIGH words mostly repeat the value in force
    // (it changes every 4096 µs), and then no scan is needed.
    let carry_high = _mm512_set1_epi16(state.high as i16);
    let (high, high_changed) = if m_high & _mm512_cmpneq_epi16_mask(payload, carry_high) == 0 {
        (carry_high, 0)
    } else {
        let high = last_writer(payload, m_high, state.high as u16, &shifts);
        let high_before = _mm512_mask_permutexvar_epi16(carry_high, !1u32, shifts[0], high);
        let wrap_limit = _mm512_add_epi16(payload, _mm512_set1_epi16(WRAP_THRESHOLD_HIGH as i16));
        if m_high & _mm512_cmpge_epu16_mask(high_before, wrap_limit) != 0 {
            return false; // a 24-bit wrap: the general decoder counts the loop
        }
        (
            high,
            m_high & _mm512_cmpneq_epi16_mask(payload, high_before),
        )
    };
    // TIME_LOW in force: set by TIME_LOW words, reset to 0 by a TIME_HIGH that changes the high.
    let low = last_writer(
        _mm512_maskz_mov_epi16(m_low, payload),
        m_low | high_changed,
        state.low as u16,
        &shifts,
    );
    // 24-bit times per lane as u32, in two halves of 16 lanes.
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
    let carry_time = ((state.high << 12) | state.low) as i32;
    let prev_lo = _mm512_alignr_epi32::<15>(t_lo, _mm512_set1_epi32(carry_time));
    let prev_hi = _mm512_alignr_epi32::<15>(t_hi, t_lo);
    if _mm512_cmplt_epu32_mask(t_lo, prev_lo) | _mm512_cmplt_epu32_mask(t_hi, prev_hi) != 0 {
        return false; // time steps back: the general decoder applies the time policy
    }

    // Rows, bounds, and the events to keep.
    let y = last_writer(coord, m_y, state.y, &shifts);
    let x_in = _mm512_cmplt_epu16_mask(coord, _mm512_set1_epi16(state.width as i16));
    let y_in = _mm512_cmplt_epu16_mask(y, _mm512_set1_epi16(state.height as i16));
    let keep = m_x & x_in & y_in;
    let kept = keep.count_ones() as usize;

    let len = events.len();
    // One compression gives x and polarity (bit 11) of the kept words.
    let kept_words = _mm512_maskz_compress_epi16(keep, w);
    _mm512_storeu_si512(
        events.x.as_mut_ptr().add(len).cast(),
        _mm512_and_si512(kept_words, _mm512_set1_epi16(0x7FF)),
    );
    let on16 = _mm512_and_si512(_mm512_srli_epi16::<11>(kept_words), _mm512_set1_epi16(1));
    // Bytes 0/1 are valid `bool`s.
    _mm256_storeu_si256(
        events.on.as_mut_ptr().add(len).cast(),
        _mm512_cvtepi16_epi8(on16),
    );
    _mm512_storeu_si512(
        events.y.as_mut_ptr().add(len).cast(),
        _mm512_maskz_compress_epi16(keep, y),
    );
    // Times: compress the 24-bit times of each half as u32, widen to i64 and store. The upper
    // half's stores start where the lower half's kept events end and overwrite its unused
    // tail; everything stays in registers (a round trip through a stack array would stall on
    // store forwarding) and no branch depends on how many events were kept.
    let keep_lo = (keep & 0xFFFF) as __mmask16;
    let kept_lo = keep_lo.count_ones() as usize;
    let loop_base = _mm512_set1_epi64(state.loops << 24);
    let tp = events.t.as_mut_ptr().add(len);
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
    events.x.set_len(len + kept);
    events.y.set_len(len + kept);
    events.t.set_len(len + kept);
    events.on.set_len(len + kept);

    state.y = last_lane_u16(y);
    state.high = last_lane_u16(high) as u32;
    state.low = last_lane_u16(low) as u32;
    let others = is(word::OTHERS);
    // CONTINUED_4 (0x7) and CONTINUED_12 (0xF) are the types with `kind | 8 == 0xF`.
    let continued = _mm512_cmpeq_epi16_mask(
        _mm512_or_si512(kind, _mm512_set1_epi16(8)),
        _mm512_set1_epi16(0xF),
    );
    let known = m_y | m_x | m_low | m_high | others | continued;
    stats.cd_events += kept as u64;
    stats.out_of_bounds_events += (m_x & !keep).count_ones() as u64;
    stats.time_high_words += m_high.count_ones() as u64;
    stats.others_words += others.count_ones() as u64;
    stats.continued_words += continued.count_ones() as u64;
    stats.unused_type_words += (!known).count_ones() as u64;
    true
}
