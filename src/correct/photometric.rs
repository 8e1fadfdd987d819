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

use super::tiles::Tiling;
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

/// Applies `gain(pixel index)` to `img` in place, band by band (tile rows) in parallel.
///
/// With `skip`, tiles with `active_tile(tile) == false` and pixels with
/// `active_pixel(i) == false` are left as they are — the caller guarantees their gain is
/// exactly 1, so the image is the same as without `skip`, which evaluates the gain everywhere.
/// (`img` starts as a copy of the input: one `memcpy` is the cheapest way to produce the
/// untouched majority of a frame.) Returns the pixels changed and the tiles skipped.
pub(crate) fn apply_gains(
    img: &mut FloatImage,
    tiling: &Tiling,
    active_tile: impl Fn(usize) -> bool + Sync,
    active_pixel: impl Fn(usize) -> bool + Sync,
    skip: bool,
    eps: f32,
    gain: impl Fn(usize) -> f32 + Sync,
) -> (usize, usize) {
    let (w, _, ch) = img.dims();
    let band = tiling.size * w * ch;
    img.data_mut()
        .par_chunks_mut(band)
        .enumerate()
        .map(|(ty, rows)| {
            let (mut changed, mut skipped) = (0, 0);
            let n_rows = rows.len() / (w * ch);
            for tx in 0..tiling.cols {
                let tile = ty * tiling.cols + tx;
                if skip && !active_tile(tile) {
                    skipped += 1;
                    continue;
                }
                let (xs, _) = tiling.bounds(tile);
                for r in 0..n_rows {
                    let y = ty * tiling.size + r;
                    let row = &mut rows[r * w * ch..(r + 1) * w * ch];
                    for x in xs.clone() {
                        let i = y * w + x;
                        if skip && !active_pixel(i) {
                            continue;
                        }
                        let g = gain(i);
                        changed += (g != 1.0) as usize;
                        for c in &mut row[x * ch..(x + 1) * ch] {
                            *c = apply(*c, g, eps);
                        }
                    }
                }
            }
            (changed, skipped)
        })
        .reduce(|| (0, 0), |a, b| (a.0 + b.0, a.1 + b.1))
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
