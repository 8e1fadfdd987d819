//! Applying a per-pixel log-intensity gain to a linear RGB (or grey) image.
//!
//! Events see the log of luminance, `log(L + ε)`; a correction predicts the change of that log,
//! i.e. a gain `g = (L' + ε) / (L + ε)`. Applying the *same* gain to every channel in the
//! `(c + ε)` domain, `c' = (c + ε)·g − ε`, keeps the chromaticity and makes the new luminance
//! exactly `L'` (the luminance weights sum to 1) — the luminance ratio of the issue, without
//! dividing by a luminance that may be zero. Results are clamped at 0 (no negative light).
//!
//! It is written `c' = c + (c + ε)(g − 1)` so that `g = 1` leaves `c` bit-identical: skipping a
//! pixel and processing it give the same image.
use rayon::prelude::*;

use crate::image::FloatImage;

/// The new value of one channel under gain `g`.
#[inline(always)]
pub(crate) fn apply(c: f32, g: f32, eps: f32) -> f32 {
    if g == 1.0 {
        c
    } else {
        (c + (c + eps) * (g - 1.0)).max(0.0)
    }
}

/// Applies `gain(pixel index)` in place to the listed pixels only: `lists[b]` holds pixel
/// indices of the rows `band_rows[b]`, each band in parallel. The caller guarantees every
/// other pixel's gain is exactly 1 — so the result equals [`apply_all`]'s. Returns the pixels
/// changed.
pub(crate) fn apply_listed(
    img: &mut FloatImage,
    band_rows: &[(usize, usize)],
    lists: &[Vec<u32>],
    eps: f32,
    gain: impl Fn(usize) -> f32 + Sync,
) -> usize {
    let (w, _, ch) = img.dims();
    let mut chunks = Vec::with_capacity(band_rows.len());
    let mut rest = img.data_mut();
    for &(y0, y1) in band_rows {
        let (band, tail) = std::mem::take(&mut rest).split_at_mut((y1 - y0) * w * ch);
        chunks.push((y0, band));
        rest = tail;
    }
    chunks
        .into_par_iter()
        .zip(lists)
        .map(|((y0, band), list)| {
            let mut changed = 0;
            for &i in list {
                let i = i as usize;
                let g = gain(i);
                if g != 1.0 {
                    changed += 1;
                    let at = (i - y0 * w) * ch;
                    for c in &mut band[at..at + ch] {
                        *c = apply(*c, g, eps);
                    }
                }
            }
            changed
        })
        .sum()
}

/// Applies `gain(pixel index)` to every pixel (what skipping avoids), rows in parallel.
pub(crate) fn apply_all(
    img: &mut FloatImage,
    eps: f32,
    gain: impl Fn(usize) -> f32 + Sync,
) -> usize {
    let (w, _, ch) = img.dims();
    img.data_mut()
        .par_chunks_mut(w * ch)
        .enumerate()
        .map(|(y, row)| {
            let mut changed = 0;
            for (x, px) in row.chunks_exact_mut(ch).enumerate() {
                let g = gain(y * w + x);
                changed += (g != 1.0) as usize;
                for c in px {
                    *c = apply(*c, g, eps);
                }
            }
            changed
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::LUMA_WEIGHTS;

    #[test]
    fn gain_scales_luminance_in_the_eps_domain() {
        let eps = 0.01;
        let rgb = [0.2f32, 0.5, 0.05];
        let lum = |p: &[f32]| p.iter().zip(LUMA_WEIGHTS).map(|(c, w)| c * w).sum::<f32>();
        let g = 1.7;
        let out: Vec<f32> = rgb.iter().map(|&c| apply(c, g, eps)).collect();
        assert!(((lum(&out) + eps) / (lum(&rgb) + eps) - g).abs() < 1e-5);
        assert_eq!(apply(0.3, 1.0, eps), 0.3);
        assert_eq!(apply(0.001, 0.01, eps), 0.0);
    }
}
