//! Expansion of a pixel mask (EVT 3.0 vectors, EVT 2.1 CD words) into events.
//!
//! A per-bit loop branches on every bit and its exit mispredicts; here each byte of the mask is
//! expanded with a table of bit positions and fixed-width stores of eight candidate events, of
//! which the first `popcount` are kept. The loop has a fixed trip count per word type, so the
//! compiler turns each group into a few vector stores.
use crate::events::EventBuffer;

/// `POSITIONS[m][i]` = position of the i-th set bit of `m` (rest zero).
const POSITIONS: [[u8; 8]; 256] = {
    let mut table = [[0u8; 8]; 256];
    let mut m = 0;
    while m < 256 {
        let mut k = 0;
        let mut bit = 0;
        while bit < 8 {
            if m & (1 << bit) != 0 {
                table[m][k] = bit as u8;
                k += 1;
            }
            bit += 1;
        }
        m += 1;
    }
    table
};

/// Appends one event at `(base + i, y)` for each set bit `i` of `mask`, which must have no bits
/// at or above `8 * GROUPS` (the caller trims bits outside the geometry).
#[inline(always)]
pub(crate) fn append_mask<const GROUPS: usize>(
    events: &mut EventBuffer,
    mask: u32,
    base: u16,
    y: u16,
    t: i64,
    on: bool,
) {
    debug_assert!(GROUPS == 4 || mask >> (8 * GROUPS) == 0);
    // Room for every kept event plus the discarded tail of the last group's eight stores.
    events.reserve(8 * GROUPS);
    let mut len = events.len();
    let xp = events.x.as_mut_ptr();
    let yp = events.y.as_mut_ptr();
    let tp = events.t.as_mut_ptr();
    let pp = events.on.as_mut_ptr();
    for group in 0..GROUPS {
        let byte = ((mask >> (8 * group)) & 0xFF) as usize;
        let positions = &POSITIONS[byte];
        let x0 = base.wrapping_add(8 * group as u16);
        // SAFETY: `reserve(8 * GROUPS)` guarantees capacity for len + 8·GROUPS elements, and
        // len grows by at most 8 per group, so every store of group g lands below
        // start + 8·g + 8 ≤ capacity.
        // Whole-array copies of fixed size compile to a few vector stores (a loop of
        // element writes through four pointers that might alias does not).
        let xs: [u16; 8] = positions.map(|p| x0.wrapping_add(p as u16));
        unsafe {
            std::ptr::copy_nonoverlapping(xs.as_ptr(), xp.add(len), 8);
            std::ptr::copy_nonoverlapping([y; 8].as_ptr(), yp.add(len), 8);
            std::ptr::copy_nonoverlapping([t; 8].as_ptr(), tp.add(len), 8);
            std::ptr::copy_nonoverlapping([on; 8].as_ptr(), pp.add(len), 8);
        }
        len += byte.count_ones() as usize;
    }
    // SAFETY: elements below `len` were all written (kept candidates of each group).
    unsafe {
        events.x.set_len(len);
        events.y.set_len(len);
        events.t.set_len(len);
        events.on.set_len(len);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn expands_every_mask_like_a_bit_loop() {
        let mut rng = 0x1234_5678_9abc_def0u64;
        for _ in 0..2000 {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            let mask = rng as u32;
            let mut fast = EventBuffer::new();
            fast.push(9, 9, 9, false);
            append_mask::<4>(&mut fast, mask, 100, 7, 42, true);
            let mut slow = EventBuffer::new();
            slow.push(9, 9, 9, false);
            for i in 0..32 {
                if mask & (1 << i) != 0 {
                    slow.push(100 + i, 7, 42, true);
                }
            }
            assert_eq!(fast, slow);
            let mut twelve = EventBuffer::new();
            append_mask::<2>(&mut twelve, mask & 0xFFF, 5, 1, 2, false);
            assert_eq!(twelve.len(), (mask & 0xFFF).count_ones() as usize);
        }
    }
}
