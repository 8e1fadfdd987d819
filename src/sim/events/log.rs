//! Log intensity of linear-light samples: `ln(max(I, 0) + eps)`.
use crate::image::LUMA_WEIGHTS;

/// `ln(max(value, 0) + eps)`: negative values (filter ringing in a renderer) count as black,
/// and `eps` keeps black pixels finite.
#[inline]
pub fn log_intensity(value: f32, eps: f32) -> f32 {
    (value.max(0.0) + eps).ln()
}

/// Log intensity of one row of 1- or 3-channel samples into `dst`; returns the first
/// non-finite sample as (x, value), in which case `dst` is partly written.
pub(crate) fn log_row(
    src: &[f32],
    channels: usize,
    eps: f32,
    dst: &mut [f32],
) -> Option<(usize, f32)> {
    if channels == 1 {
        for (x, (d, &v)) in dst.iter_mut().zip(src).enumerate() {
            if !v.is_finite() {
                return Some((x, v));
            }
            *d = log_intensity(v, eps);
        }
    } else {
        let [wr, wg, wb] = LUMA_WEIGHTS;
        for (x, (d, p)) in dst.iter_mut().zip(src.chunks_exact(3)).enumerate() {
            let v = wr * p[0] + wg * p[1] + wb * p[2];
            if !v.is_finite() {
                return Some((x, v));
            }
            *d = log_intensity(v, eps);
        }
    }
    None
}
