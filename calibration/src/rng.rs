//! The seeded generator of this crate: SplitMix64, the same generator and the same draws as
//! `evshutter_rig::rng::SplitMix64` (this crate depends on no other evshutter crate, so it
//! keeps this one small copy instead of a dependency on the rig crate and its USB, EXR and
//! sequence-format dependencies).
//!
//! Calibration results get committed and compared, so RANSAC samples from a fixed-seed stream
//! that is defined by 64-bit wrapping integer arithmetic alone: the same draws on every machine
//! and compiler. The integration tests (`tests/common`) include this file for their noise, so
//! its tests live in `ransac.rs`.

/// A seeded SplitMix64 stream.
#[derive(Clone, Debug)]
pub(crate) struct SplitMix64(u64);

impl SplitMix64 {
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform integer in `0..n` (n > 0), by Lemire's multiply-shift.
    pub fn below(&mut self, n: usize) -> usize {
        ((u128::from(self.next_u64()) * n as u128) >> 64) as usize
    }

    /// Uniform float in `[0, 1)` from the top 53 bits.
    #[cfg_attr(not(test), allow(dead_code))]
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}
