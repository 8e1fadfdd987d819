//! Do no harm: where the warped image disagrees with what the events say, keep the RS image.
//!
//! The FnF events of pixel p count the log-brightness change from the GS to the RS image at p
//! (what `integrate` undoes): `k_p = −Δ_p / C` signed steps of the contrast threshold C. A
//! warped value `W_p` claims the change `u_p = (log(W_p + ε) − log(RS_p + ε)) / C` steps;
//! leaving the pixel alone claims none. Over a window of `(2·RADIUS + 1)²` pixels, the events
//! must confirm a share of the claimed change: the regression of the counts on the claims,
//! `β = Σ u·k / Σ u²`, at least [`MIN_CONFIRMED`], and the claims must correlate with the
//! counts beyond chance ([`MIN_CORRELATION`]); elsewhere the warp is reverted to the RS image.
//! Then per tile, over the pixels that stay warped, where the warp is still farther from the
//! counts than the RS image (`Σ (u − k)² > Σ k²`: over a whole tile the quantisation of the
//! counts averages out) the tile falls back whole — wrong trajectories in the corners of a
//! rotating view correlate with the events, yet move the content too far or too little.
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
/// `evshutter bench` with the β test alone (width 320; radius / β: worst gain over none,
/// accelerate warp noisy, translate linear clean): 3 / 0.3: −0.2, +5.6, +1.9 dB; 6 / 0.1:
/// −1.7, +16.4, +5.6; 6 / 0.2: +0.0, +14.1, +5.1; 8 / 0.1: −0.4, +16.7, +7.2 (no check: −12.4,
/// +17.2, +9.6). Smaller windows hold too few events to tell sub-step changes from none;
/// larger ones mix a small moving object's motion into its static surroundings again.
const RADIUS: usize = 8;

/// The share of a window's claimed change the events must confirm (see the module
/// documentation): well below the β of correct warps (≈ 0.7 to 1), above that of unsupported
/// ones (≈ 0) by a margin for the noise of a window's counts ([`RADIUS`] gives the measurements).
const MIN_CONFIRMED: f32 = 0.1;

/// The correlation of claims and counts a window must show, `Σ u·k / √(Σ u² Σ k²)`: noise
/// events are uncorrelated with any claim, and over 17² pixels their chance correlation has a
/// standard deviation of 1/17 ≈ 0.06; correct warps measured 0.5–0.8. Without it, small claims
/// in static regions passed the β test on a few chance coincidences with noise events (the
/// benchmark's `static-mostly` with noisy events at width 128 lost 11 dB to `none`).
const MIN_CORRELATION: f32 = 0.2;

/// How much farther than the RS image (a fraction of `Σ k²`) a tile's warp may be from the
/// counts before it falls back whole: the counts are biased low where motion starts from rest
/// (`E[k] ≈ 0.7·v` measured on the accelerating scene), which makes correct warps look worse.
/// Measured on `evshutter bench` (worst gain over none at width 160 / accelerate warp noisy,
/// oscillate warp clean, translate linear clean at width 320): 0: +0.0 / +12.0, +3.6, +2.2 dB;
/// 0.25: +0.0 / +16.0, +4.7, +3.4; 0.5: −0.8 (rotate) / +16.0, +6.3, +4.9.
const TILE_MARGIN: f32 = 0.25;

/// The smallest count scale `β_g` assumed (see [`revert_untrusted`]): below it the claims are
/// too far from what the events say for any scaling to be trusted.
const MIN_SCALE: f32 = 0.1;

/// The frame-wide correlation of claims and counts above which their scale is trusted (see
/// [`revert_untrusted`]).
const MIN_FRAME_CORRELATION: f64 = 0.4;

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
    // Per pixel: u², u·k and k², steps² (u = 0 where the warp left the pixel as it was).
    let inv_c = 1.0 / contrast.max(1e-6);
    let terms: Vec<[f32; 3]> = (0..w * h)
        .into_par_iter()
        .with_min_len(4096)
        .map(|i| {
            let (pw, pr) = (
                &image.data()[i * ch..(i + 1) * ch],
                &rs.data()[i * ch..(i + 1) * ch],
            );
            let k = event_change(i) * inv_c;
            let (lw, lr) = (luma(pw), luma(pr));
            let u = if lw == lr {
                0.0
            } else {
                ((lw.max(0.0) + eps).ln() - (lr.max(0.0) + eps).ln()) * inv_c
            };
            [u * u, u * k, k * k]
        })
        .collect();
    let sums: Vec<Vec<f32>> = (0..3)
        .into_par_iter()
        .map(|j| {
            let v: Vec<f32> = terms.iter().map(|t| t[j]).collect();
            box_sum(&v, w, h, RADIUS)
        })
        .collect();
    let (uu, uk, kk) = (&sums[0], &sums[1], &sums[2]);
    // The counts' scale over the whole frame, `β_g = Σ u·k / Σ u²`: below 1 where the sensor
    // misses crossings or motion starts from rest. The tile test compares the claims scaled
    // by it, so that a sensor that fires a sixth of its events does not condemn a correct warp.
    // Only a frame whose claims correlate with the counts overall is a correct warp seen by
    // such a sensor; otherwise (wrong trajectories, as in a rotating view at low resolution)
    // the claims are judged at face value.
    let (suu, suk, skk) = terms.iter().fold((0f64, 0f64, 0f64), |(a, b, c), t| {
        (a + t[0] as f64, b + t[1] as f64, c + t[2] as f64)
    });
    let correlation = suk / (suu * skk).sqrt().max(1e-12);
    let scale = if suu > 0.0 && correlation >= MIN_FRAME_CORRELATION {
        ((suk / suu) as f32).clamp(MIN_SCALE, 1.0)
    } else {
        1.0
    };
    let trusted = |i: usize| {
        uk[i] >= MIN_CONFIRMED * uu[i] && uk[i] >= MIN_CORRELATION * (uu[i] * kk[i]).sqrt()
    };
    let tiles = tiling.count();
    let mut reverted_in = vec![0usize; tiles];
    let mut changed_in = vec![0usize; tiles];
    // Per tile, over the pixels that stay warped: Σ (β_g·u − k)² − Σ k² = Σ β_g²·u² − 2·β_g·u·k.
    let mut excess = vec![0f64; tiles];
    let mut keep = vec![false; w * h];
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let k = tiling.of(x, y);
            let (pw, pr) = (i * ch, (i + 1) * ch);
            if image.data()[pw..pr] == rs.data()[pw..pr] {
                continue;
            }
            changed_in[k] += 1;
            if trusted(i) {
                keep[i] = true;
                let [u2, uk, k2] = terms[i];
                excess[k] += (scale * scale * u2 - 2.0 * scale * uk - TILE_MARGIN * k2) as f64;
            } else {
                reverted_in[k] += 1;
            }
        }
    }
    // Over a whole tile the counts' quantisation averages out (`E[k] = v`): where what stays
    // warped is still farther from the events than the RS image, the tile falls back whole.
    let tile_falls: Vec<bool> = excess.iter().map(|&e| e > 0.0).collect();
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let k = tiling.of(x, y);
            let (pw, pr) = (i * ch, (i + 1) * ch);
            if keep[i] && tile_falls[k] {
                keep[i] = false;
                reverted_in[k] += 1;
            }
            if !keep[i] && image.data()[pw..pr] != rs.data()[pw..pr] {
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
        let (w, h) = (48, 16);
        let rs = FloatImage::from_fn(w, h, 1, |x, y, p| {
            p[0] = 0.3 + 0.2 * ((x as f32 * 0.7).sin() * (y as f32 * 0.5).cos())
        })
        .unwrap();
        let tiling = Tiling::new(w, h, 16);
        let moving = [true, true, true];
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
        let v = revert_untrusted(&mut image, &rs, eps, 0.2, &tiling, &moving, change);
        // Pixels whose window reaches into the other tile can go either way.
        for y in 0..h {
            for x in 0..16 - RADIUS - 1 {
                assert_eq!(
                    image.pixel(x, y),
                    rs.pixel(x, y),
                    "({x}, {y}) kept a bad warp"
                );
            }
            for x in 16 + RADIUS + 1..w {
                assert_ne!(
                    image.pixel(x, y),
                    rs.pixel(x, y),
                    "({x}, {y}) lost a good warp"
                );
            }
        }
        assert_eq!(v.tiles_reverted, 1);
        assert!(v.pixels_reverted >= (16 - RADIUS - 1) * h);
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
