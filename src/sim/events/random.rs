//! Per-pixel random streams derived from one seed.
//!
//! Every pixel gets its own [`SplitMix64`] stream seeded by hashing (seed, purpose, pixel), so
//! what a pixel draws never depends on how many threads ran or in which order pixels were
//! visited: the output is a function of the seed and the input alone.
use evshutter_rig::rng::{mix64, SplitMix64};

/// What a stream is for; separate purposes get independent streams.
#[derive(Clone, Copy)]
pub(crate) enum Stream {
    /// Threshold mismatch and leak-rate spread, drawn once in `EventSimulator::new`.
    Mismatch = 1,
    /// Leak phase at each reset, and shot-noise arrivals and polarities.
    Noise = 2,
}

/// The stream of one pixel for one purpose.
pub(crate) fn pixel_stream(seed: u64, stream: Stream, pixel: usize) -> SplitMix64 {
    let s = mix64(seed ^ mix64((stream as u64) << 56 ^ pixel as u64));
    SplitMix64::new(mix64(s.wrapping_add(0x2545_F491_4F6C_DD1D)))
}

/// Standard normal (Box–Muller; one of the pair is discarded, which costs nothing that
/// matters at one draw per pixel).
pub(crate) fn normal(rng: &mut SplitMix64) -> f64 {
    let u1 = 1.0 - rng.next_f64(); // (0, 1]: ln stays finite
    let u2 = rng.next_f64();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Waiting time of a Poisson process with `rate_per_us` events per µs, in whole µs (≥ 1, so a
/// pixel never gets two noise events at one time); `i64::MAX` when the rate is zero.
#[inline]
pub(crate) fn exponential_wait_us(rng: &mut SplitMix64, rate_per_us: f64) -> i64 {
    if rate_per_us <= 0.0 {
        return i64::MAX;
    }
    let u = 1.0 - rng.next_f64();
    let wait = -u.ln() / rate_per_us;
    // `as` saturates for waits beyond i64 (rates near zero).
    (wait.round() as i64).max(1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_differ_by_pixel_and_purpose_and_repeat_by_seed() {
        let first = |seed, stream, pixel| pixel_stream(seed, stream, pixel).next_u64();
        assert_eq!(first(7, Stream::Noise, 3), first(7, Stream::Noise, 3));
        assert_ne!(first(7, Stream::Noise, 3), first(7, Stream::Noise, 4));
        assert_ne!(first(7, Stream::Noise, 3), first(7, Stream::Mismatch, 3));
        assert_ne!(first(7, Stream::Noise, 3), first(8, Stream::Noise, 3));
    }

    #[test]
    fn normal_and_exponential_have_the_right_moments() {
        let mut rng = pixel_stream(1, Stream::Noise, 0);
        let n = 200_000;
        let (mut sum, mut sum2) = (0.0, 0.0);
        for _ in 0..n {
            let v = normal(&mut rng);
            sum += v;
            sum2 += v * v;
        }
        let mean = sum / n as f64;
        let var = sum2 / n as f64 - mean * mean;
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.01, "variance {var}");
        // Mean wait at 1e-3 events/µs is 1000 µs (rounding to whole µs changes it by < 0.1 %).
        let waits: i64 = (0..n).map(|_| exponential_wait_us(&mut rng, 1e-3)).sum();
        let mean_wait = waits as f64 / n as f64;
        assert!((mean_wait - 1000.0).abs() < 10.0, "mean wait {mean_wait}");
        assert_eq!(exponential_wait_us(&mut rng, 0.0), i64::MAX);
    }
}
