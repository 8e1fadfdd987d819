//! The fault plans' generators: one [`SplitMix64`] stream per fault kind, so every fault plan is
//! reproducible from its seed.
use evshutter_rig::rng::SplitMix64;

/// The stream of one fault kind (`stream` differs per kind), so enabling one kind does not move
/// the draws of another.
pub(crate) fn fault_stream(seed: u64, stream: u64) -> SplitMix64 {
    let mut r = SplitMix64::new(seed ^ stream.wrapping_mul(0xD1B5_4A32_D192_ED03));
    r.next_u64();
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeded_and_roughly_fair() {
        let mut a = fault_stream(7, 1);
        let mut b = fault_stream(7, 1);
        assert_eq!(a.next_u64(), b.next_u64());
        assert_ne!(fault_stream(7, 1).next_u64(), fault_stream(7, 2).next_u64());
        let hits = (0..10_000).filter(|_| a.chance(0.25)).count();
        assert!((2_200..2_800).contains(&hits), "{hits}");
        assert!(!a.chance(0.0));
        assert!(a.below(5) < 5);
    }
}
