//! The one seeded generator of the workspace: SplitMix64 (Steele, Lea and Flood, 2014), as a
//! stream ([`SplitMix64`]) and as a stateless hash ([`splitmix64`]).
//!
//! Why this generator: synthetic data, fault plans, fuzz cases, simulated scenes and training
//! samples must come out the same from the same seed on every machine, compiler and thread
//! count, so that a failing case can be replayed from its seed and golden values stay valid.
//! SplitMix64 is defined entirely by 64-bit wrapping integer arithmetic (no platform, no float
//! rounding, no library version in the loop), every 64-bit seed is a good seed (0 included),
//! it is fast, and its statistical quality is ample for test data and Monte-Carlo draws. It is
//! not cryptographic. Every other crate of the workspace that depends on this one (mock, the
//! root crate, the fuzz targets) uses it instead of a copy; only `evshutter-calibration`, which
//! depends on no evshutter crate, keeps its own.
//!
//! Changing anything here changes seeded outputs (test data, simulated sequences, training
//! samples): the golden values in the tests below pin the stream.

/// SplitMix64's increment, ⌊2⁶⁴/φ⌋ (odd): also a good multiplier for spreading seeds.
pub const GOLDEN_GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

/// SplitMix64's output function (Stafford's "Mix13"): a bijective 64-bit mix, so distinct
/// inputs give distinct outputs.
#[inline]
pub fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// SplitMix64 as a hash: the first output of a generator seeded with `z`
/// (`SplitMix64::new(z).next_u64()`). For seeded choices that are a function of a key rather
/// than of a position in a stream (textures, motion knots, per-sample seeds).
#[inline]
pub fn splitmix64(z: u64) -> u64 {
    mix64(z.wrapping_add(GOLDEN_GAMMA))
}

/// A seeded SplitMix64 stream: 64 bits of state, one add and one [`mix64`] per draw.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// The stream of `seed` (any value, 0 included).
    pub const fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// The next 64 random bits.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(GOLDEN_GAMMA);
        mix64(self.0)
    }

    /// Uniform in `[0, 1)` from the top 53 bits (every value a multiple of 2⁻⁵³).
    #[inline]
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in `[0, 1)` from the top 24 bits (every value a multiple of 2⁻²⁴).
    #[inline]
    pub fn next_f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
    }

    /// Uniform in `0..n` by Lemire's multiply-shift (the top bits of `next_u64() · n`: no
    /// division, bias below n/2⁶⁴); 0 when `n` is 0. Always one draw.
    #[inline]
    pub fn below(&mut self, n: u64) -> u64 {
        ((u128::from(self.next_u64()) * u128::from(n)) >> 64) as u64
    }

    /// `true` with probability `p`: `p ≤ 0` is never true and draws nothing (so a disabled
    /// fault does not move the stream), `p ≥ 1` is always true, NaN is never true.
    #[inline]
    pub fn chance(&mut self, p: f64) -> bool {
        if p <= 0.0 {
            return false;
        }
        self.next_f64() < p
    }

    /// Fisher–Yates shuffle of `v` (one [`below`](Self::below) per element after the first).
    pub fn shuffle<T>(&mut self, v: &mut [T]) {
        for i in (1..v.len()).rev() {
            let j = self.below(i as u64 + 1) as usize;
            v.swap(i, j);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The stream is pinned: seeded outputs all over the workspace depend on it.
    #[test]
    fn golden_values() {
        // Seed 1234567: the published SplitMix64 reference values (Vigna's splitmix64.c).
        let mut r = SplitMix64::new(1_234_567);
        let first: Vec<u64> = (0..5).map(|_| r.next_u64()).collect();
        assert_eq!(
            first,
            [
                6_457_827_717_110_365_317,
                3_203_168_211_198_807_973,
                9_817_491_932_198_370_423,
                4_593_380_528_125_082_431,
                16_408_922_859_458_223_821,
            ]
        );
        assert_eq!(splitmix64(1_234_567), first[0]);
        assert_eq!(SplitMix64::new(0).next_u64(), 0xE220_A839_7B1D_CDAF);
        assert_eq!(mix64(0), 0);
    }

    #[test]
    fn floats_are_in_the_unit_interval_and_use_the_top_bits() {
        let mut a = SplitMix64::new(9);
        let mut b = a.clone();
        for _ in 0..1000 {
            let bits = b.next_u64();
            let x = a.next_f64();
            assert!((0.0..1.0).contains(&x));
            assert_eq!(x, (bits >> 11) as f64 / (1u64 << 53) as f64);
        }
        for _ in 0..1000 {
            let bits = b.next_u64();
            let x = a.next_f32();
            assert!((0.0..1.0).contains(&x));
            assert_eq!(x, (bits >> 40) as f32 / (1u64 << 24) as f32);
        }
    }

    #[test]
    fn below_is_in_range_and_roughly_fair() {
        let mut r = SplitMix64::new(7);
        let mut counts = [0usize; 5];
        for _ in 0..10_000 {
            counts[r.below(5) as usize] += 1;
        }
        assert!(
            counts.iter().all(|&c| (1_800..2_200).contains(&c)),
            "{counts:?}"
        );
        assert_eq!(r.below(0), 0);
        assert_eq!(r.below(1), 0);
        let mut s = r.clone();
        let top = s.next_u64();
        assert_eq!(
            r.below(u64::MAX),
            ((top as u128 * u64::MAX as u128) >> 64) as u64
        );
    }

    #[test]
    fn chance_and_shuffle() {
        let mut r = SplitMix64::new(3);
        let before = r.clone();
        assert!(!r.chance(0.0));
        assert!(!r.chance(-1.0));
        assert_eq!(r, before, "a zero probability draws nothing");
        assert!(!r.chance(f64::NAN));
        assert!(r.chance(1.0));
        let hits = (0..10_000).filter(|_| r.chance(0.25)).count();
        assert!((2_200..2_800).contains(&hits), "{hits}");

        let mut v: Vec<u32> = (0..50).collect();
        r.shuffle(&mut v);
        let mut sorted = v.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..50).collect::<Vec<_>>());
        assert_ne!(v, sorted);
    }
}
