//! Do no harm: where the warped image disagrees with what the events say, keep the RS image.
//!
//! The FnF events of pixel p count the log-brightness change from the GS to the RS image at p
//! (what `integrate` undoes): `k_p = −Δ_p / C` signed steps of the contrast threshold C. A
//! warped value `W_p` claims the change `u_p = (log(W_p + ε) − log(RS_p + ε)) / C` steps;
//! leaving the pixel alone claims none. Over a window of `(2·RADIUS + 1)²` pixels, the events
//! must confirm a share of the claimed change: the regression of the counts on the claims,
//! `β = Σ u·k / Σ u²`, at least [`MIN_CONFIRMED`]; elsewhere the warp is reverted to the RS
//! image.
//!
//! - Motion claimed where no event fired (static content next to a moving object, into which
//!   the object's motion is interpolated; a low-texture region bent into waves) has β ≈ 0.
//! - Aliased estimates of repetitive textures, wrong trajectories: changes uncorrelated with
//!   the events, or of the wrong sign, β ≤ 0.
//! - A correct warp has β near 1, less where sub-step changes fire nothing: the counts are the
//!   true change quantised, and where motion starts from rest (the pixels' reference levels
//!   then are where they started) fewer fire than the change would on average (β ≈ 0.7 on the
//!   accelerating benchmark scene).
//!
//! Comparing squared distances (`Σ (u − k)²` against `Σ k²`) or per-pixel likelihoods instead
//! was measured to reject correct warps in smooth textures, where most pixels change by less
//! than a step and fire nothing (the accelerating scene lost 11 dB).
//!
//! The comparison is made against `integrate`'s per-pixel evidence, not its image: a pixel
//! that falls back keeps the RS value, which can never be worse than `none`.
use rayon::prelude::*;

use super::tiles::Tiling;
use crate::image::FloatImage;

/// Half-width of the window the claims are judged over, px: 17×17 pixels. Measured on
/// `evshutter bench` (width 320; radius / β: worst gain over none, accelerate warp noisy,
/// translate linear clean): 3 / 0.3: −0.2, +5.6, +1.9 dB; 6 / 0.1: −1.7, +16.4, +5.6; 6 / 0.2:
/// +0.0, +14.1, +5.1; 8 / 0.1: −0.4, +16.7, +7.2 (no check: −12.4, +17.2, +9.6). Smaller
/// windows are too few events to tell sub-step changes from none; larger ones mix a small
/// moving object's motion into its static surroundings again.
const RADIUS: usize = 8;

/// The share of a window's claimed change the events must confirm (see the module
/// documentation): well below the β of correct warps (≈ 0.7 to 1), above that of unsupported
/// ones (≈ 0) by a margin for the noise of a window's counts ([`RADIUS`] gives the measurements).
const MIN_CONFIRMED: f32 = 0.1;

/// What [`revert_untrusted`] decided.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) struct Verdict {
    /// Pixels the warp changed and the events contradicted (now the RS value again).
    pub pixels_reverted: usize,
    /// Tiles with motion in which at least half of the pixels the warp changed were reverted.
    pub tiles_reverted: usize,
}

/// Reverts to `rs` every pixel of `image` (the warped RS image) around which the events
/// (`event_change(i)`: their log change GS → RS at pixel index `i`; `contrast` the step) are
/// confirm less than [`MIN_CONFIRMED`] of the warp's changes (module documentation).
/// `moving[k]`: tile k was warped with a non-zero trajectory.
pub(crate) fn revert_untrusted(
    image: &mut FloatImage,
    rs: &FloatImage,
    eps: f32,
    contrast: f32,
    tiling: &Tiling,
    moving: &[bool],
    event_change: impl Fn(usize) -> f32 + Sync,
) -> Verdict {
    let (w, h, ch) = rs.dims();
    if w == 0 || h == 0 {
        return Verdict::default();
    }
    let luma = |p: &[f32]| -> f32 {
        if ch >= 3 {
            let [wr, wg, wb] = crate::image::LUMA_WEIGHTS;
            wr * p[0] + wg * p[1] + wb * p[2]
        } else {
            p[0]
        }
    };
    // Per pixel: `MIN_CONFIRMED·u² − u·k`, steps² (0 where the warp left the pixel as it
    // was); a window sum above 0 is a β below `MIN_CONFIRMED`.
    let inv_c = 1.0 / contrast.max(1e-6);
    let excess: Vec<f32> = (0..w * h)
        .into_par_iter()
        .with_min_len(4096)
        .map(|i| {
            let (pw, pr) = (
                &image.data()[i * ch..(i + 1) * ch],
                &rs.data()[i * ch..(i + 1) * ch],
            );
            let e = event_change(i);
            let (lw, lr) = (luma(pw), luma(pr));
            if lw == lr {
                return 0.0;
            }
            let a = (lw.max(0.0) + eps).ln() - (lr.max(0.0) + eps).ln();
            let (u, k) = (a * inv_c, e * inv_c);
            MIN_CONFIRMED * u * u - u * k
        })
        .collect();
    let window = box_sum(&excess, w, h, RADIUS);
    let mut reverted_in = vec![0usize; tiling.count()];
    let mut changed_in = vec![0usize; tiling.count()];
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let k = tiling.of(x, y);
            let (pw, pr) = (i * ch, (i + 1) * ch);
            if image.data()[pw..pr] == rs.data()[pw..pr] {
                continue;
            }
            changed_in[k] += 1;
            if window[i] > 0.0 {
                reverted_in[k] += 1;
                image.data_mut()[pw..pr].copy_from_slice(&rs.data()[pw..pr]);
            }
        }
    }
    Verdict {
        pixels_reverted: reverted_in.iter().sum(),
        tiles_reverted: (0..tiling.count())
            .filter(|&k| moving[k] && changed_in[k] > 0 && 2 * reverted_in[k] >= changed_in[k])
            .count(),
    }
}

/// Sums of `v` (`w × h`) over the `(2r + 1)²` window around each pixel (clipped at the
/// borders), by a summed-area table in f64 (no drift over large frames).
fn box_sum(v: &[f32], w: usize, h: usize, r: usize) -> Vec<f32> {
    let mut sat = vec![0f64; (w + 1) * (h + 1)];
    for y in 0..h {
        let mut row = 0f64;
        for x in 0..w {
            row += v[y * w + x] as f64;
            sat[(y + 1) * (w + 1) + x + 1] = sat[y * (w + 1) + x + 1] + row;
        }
    }
    let mut out = vec![0f32; w * h];
    for y in 0..h {
        let (y0, y1) = (y.saturating_sub(r), (y + r + 1).min(h));
        for x in 0..w {
            let (x0, x1) = (x.saturating_sub(r), (x + r + 1).min(w));
            let s = sat[y1 * (w + 1) + x1] - sat[y0 * (w + 1) + x1] - sat[y1 * (w + 1) + x0]
                + sat[y0 * (w + 1) + x0];
            out[y * w + x] = s as f32;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A warp that moved a static, event-free texture is reverted; one that reproduces the
    /// events' change is kept.
    #[test]
    fn reverts_changes_the_events_do_not_support() {
        let (w, h) = (32, 16);
        let rs = FloatImage::from_fn(w, h, 1, |x, y, p| {
            p[0] = 0.3 + 0.2 * ((x as f32 * 0.7).sin() * (y as f32 * 0.5).cos())
        })
        .unwrap();
        let tiling = Tiling::new(w, h, 16);
        // Left tile: the "warp" shifted the texture, the events saw nothing. Right tile: the
        // warp brightened by 1.5× (0.405 = 2.03 steps of C = 0.2), and the events counted two
        // steps.
        let mut image = FloatImage::from_fn(w, h, 1, |x, y, p| {
            p[0] = if x < 16 {
                rs.pixel((x + 2).min(w - 1), y)[0]
            } else {
                rs.pixel(x, y)[0] * 1.5
            }
        })
        .unwrap();
        let eps = 1e-3;
        let change = |i: usize| {
            let x = i % w;
            if x < 16 {
                0.0
            } else {
                0.4
            }
        };
        let v = revert_untrusted(&mut image, &rs, eps, 0.2, &tiling, &[true, true], change);
        for y in 0..h {
            for x in 0..12 {
                assert_eq!(
                    image.pixel(x, y),
                    rs.pixel(x, y),
                    "({x}, {y}) kept a bad warp"
                );
            }
            for x in 20..w {
                assert_ne!(
                    image.pixel(x, y),
                    rs.pixel(x, y),
                    "({x}, {y}) lost a good warp"
                );
            }
        }
        assert_eq!(v.tiles_reverted, 1);
        assert!(v.pixels_reverted >= 12 * h);
    }

    #[test]
    fn box_sums_match_a_direct_sum() {
        let (w, h) = (9, 7);
        let v: Vec<f32> = (0..w * h).map(|i| ((i * 37) % 11) as f32 - 5.0).collect();
        let s = box_sum(&v, w, h, 2);
        for y in 0..h {
            for x in 0..w {
                let mut d = 0.0;
                for yy in y.saturating_sub(2)..(y + 3).min(h) {
                    for xx in x.saturating_sub(2)..(x + 3).min(w) {
                        d += v[yy * w + xx];
                    }
                }
                assert!((s[y * w + x] - d).abs() < 1e-4);
            }
        }
    }
}
