//! Log intensity of linear-light samples: `ln(max(I, 0) + eps)`.
//!
//! The natural log is our own ([`ln`]): a few multiply-adds that the compiler vectorises (libm's
//! `logf` is a call per pixel, and the log of a frame was a third of a simulation step), and
//! plain f32 arithmetic that gives the same bits on every machine, which libm does not promise.
use crate::image::LUMA_WEIGHTS;

const SQRT_2: f32 = std::f32::consts::SQRT_2;
/// ln 2 split so that `e · LN2_HI` is exact for every f32 exponent.
const LN2_HI: f32 = 0.693_145_75;
const LN2_LO: f32 = 1.428_606_8e-6;

/// Natural log of a positive, normal, finite `x`, within 2e-7 · (1 + |ln x|) over the whole
/// range (that is, about the rounding of an f32 result); other inputs give unspecified values.
///
/// `x = 2^e · m` with `m` in [√½, √2); `ln m = 2·atanh(z)`, `z = (m − 1)/(m + 1)` with
/// |z| ≤ 0.172, summed to z⁹ (the next term is below 1e-9).
#[inline(always)]
pub fn ln(x: f32) -> f32 {
    let bits = x.to_bits();
    let e = ((bits >> 23) & 0xff) as i32 - 127;
    let m = f32::from_bits((bits & 0x007f_ffff) | 0x3f80_0000);
    let big = m > SQRT_2;
    let m = if big { m * 0.5 } else { m };
    let e = (e + big as i32) as f32;
    let z = (m - 1.0) / (m + 1.0);
    let z2 = z * z;
    let series = z2 * (1.0 / 3.0 + z2 * (1.0 / 5.0 + z2 * (1.0 / 7.0 + z2 * (1.0 / 9.0))));
    e * LN2_HI + (e * LN2_LO + (2.0 * z + 2.0 * z * series))
}

/// `ln(max(value, 0) + eps)`: negative values (filter ringing in a renderer) count as black,
/// and `eps` (≥ 1e-30, so the sum is a normal float) keeps black pixels finite.
#[inline(always)]
pub fn log_intensity(value: f32, eps: f32) -> f32 {
    ln(value.max(0.0) + eps)
}

/// Log intensity of one row of 1- or 3-channel samples into `dst`; returns the first
/// non-finite sample (or luminance) as (x, value), in which case `dst` holds garbage.
pub(crate) fn log_row(
    src: &[f32],
    channels: usize,
    eps: f32,
    dst: &mut [f32],
) -> Option<(usize, f32)> {
    // No early exit in the loops, so they vectorise; the rare bad row is searched afterwards.
    let mut bad = false;
    if channels == 1 {
        for (d, &v) in dst.iter_mut().zip(src) {
            bad |= !v.is_finite();
            *d = log_intensity(v, eps);
        }
    } else {
        let [wr, wg, wb] = LUMA_WEIGHTS;
        for (d, p) in dst.iter_mut().zip(src.chunks_exact(3)) {
            let v = wr * p[0] + wg * p[1] + wb * p[2];
            bad |= !v.is_finite();
            *d = log_intensity(v, eps);
        }
    }
    if !bad {
        return None;
    }
    if channels == 1 {
        src.iter().position(|v| !v.is_finite()).map(|x| (x, src[x]))
    } else {
        let [wr, wg, wb] = LUMA_WEIGHTS;
        src.chunks_exact(3)
            .map(|p| wr * p[0] + wg * p[1] + wb * p[2])
            .enumerate()
            .find(|(_, v)| !v.is_finite())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ln_matches_f64_over_the_whole_range() {
        let mut worst = 0.0f64;
        // Log-spaced from 1e-30 to f32::MAX, plus the points around each power of two and √2.
        let mut x = 1e-30f32;
        while x.is_finite() {
            for v in [x, x.next_up(), x.next_down(), x * SQRT_2] {
                if v.is_finite() && v >= 1e-30 {
                    let exact = (v as f64).ln();
                    worst = worst.max((ln(v) as f64 - exact).abs() / (1.0 + exact.abs()));
                }
            }
            x *= 1.001_37;
        }
        for v in [1.0f32, 2.0, 0.5, 1e-3, f32::MAX, f32::MIN_POSITIVE] {
            let exact = (v as f64).ln();
            worst = worst.max((ln(v) as f64 - exact).abs() / (1.0 + exact.abs()));
        }
        assert!(worst < 2e-7, "worst error {worst} · (1 + |ln x|)");
        assert_eq!(ln(1.0), 0.0);
    }

    #[test]
    fn rows_guard_black_negative_and_non_finite_samples() {
        let mut dst = [0.0f32; 4];
        assert_eq!(
            log_row(&[0.0, -3.0, 1.0, f32::MAX], 1, 1e-3, &mut dst),
            None
        );
        assert!((dst[0] - (1e-3f32).ln()).abs() < 1e-6);
        assert_eq!(dst[0], dst[1]);
        assert!((dst[2] - 1.001f32.ln()).abs() < 1e-7);
        assert!((dst[3] - 88.72284).abs() < 1e-4);
        assert_eq!(
            log_row(&[0.5, f32::INFINITY, f32::NAN, 1.0], 1, 1e-3, &mut dst),
            Some((1, f32::INFINITY))
        );
        let rgb = [0.5, 0.5, 0.5, 1.0, f32::NAN, 1.0];
        let bad = log_row(&rgb, 3, 1e-3, &mut dst[..2]);
        assert!(matches!(bad, Some((1, v)) if v.is_nan()));
    }
}
