//! Do no harm for corrections whose evidence cannot be checked inside the method (the
//! network): a tile keeps the RS image unless its corrected content agrees with what the
//! events say better than the RS image does.
//!
//! The referee is `integrate`: under the event model it is exact wherever a pixel sees the
//! same scene point change brightness, up to each pixel's threshold quantisation (below one
//! contrast threshold). That quantisation is independent from pixel to pixel, so averaging
//! log brightness over small blocks washes it out while keeping the structure a correction
//! moves. A tile is kept corrected unless the correction is several times ([`MARGIN`])
//! farther from `integrate`, block by block, than the RS image is; then the RS image stays and
//! the tile is counted.
//!
//! Where `integrate` itself is wrong (content that enters the view, textureless motion) it
//! is wrong for both candidates alike, so the comparison still favours the one that agrees
//! with the events that were recorded.
use super::tiles::Tiling;
use crate::image::FloatImage;

/// Side of the averaging blocks, px: 4×4 = 16 independent quantisation errors per block,
/// a quarter of one pixel's spread, while a 32 px tile still holds 64 blocks of structure.
const BLOCK: usize = 4;

/// A tile reverts only when the correction is this many times farther from the referee than
/// the RS image: `integrate` is a noisy referee (quantisation, noise events, textureless
/// motion), and a tie or a small loss against it is no evidence the network is wrong.
/// Measured with the step-4,000 weights (`bench --defaults-only --per-scene`, mean `net` gain
/// over `none`, noisy / clean events): no guard +0.96 / +1.49 dB but −1.53 on `static-mostly`
/// noisy; margin 1: +0.52 / +0.90; 1.5: +0.70 / +1.31; 2: +1.09 / +1.40; 3: +1.21 / +1.49 and
/// no scene under `none` (`static-mostly` noisy +1.45). `eval-net` validation is unchanged
/// from the raw network at 3 (26.80 dB at the central row) and 0.22 dB under it at 1.
const MARGIN: f64 = 3.0;

/// What the guard decided.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct GuardReport {
    /// Tiles that kept the correction.
    pub kept: usize,
    /// Tiles that went back to the RS image.
    pub reverted: usize,
}

/// Per tile of `tiling`: replaces `corrected` by `rs` where `corrected` is more than
/// [`MARGIN`] times farther from `reference` (the `integrate` output) than `rs` is, in
/// block-averaged log brightness.
/// Tiles where `corrected` equals `rs` count as neither.
pub fn revert_untrusted_tiles(
    corrected: &mut FloatImage,
    rs: &FloatImage,
    reference: &FloatImage,
    tiling: &Tiling,
    log_eps: f32,
) -> GuardReport {
    let (w, h, ch) = rs.dims();
    debug_assert_eq!(corrected.dims(), (w, h, ch));
    debug_assert_eq!(reference.dims(), (w, h, ch));
    let log_blocks = |img: &FloatImage| block_log_means(img, log_eps);
    let (c, r, g) = (log_blocks(corrected), log_blocks(rs), log_blocks(reference));
    let bw = w.div_ceil(BLOCK);
    let mut report = GuardReport::default();
    for t in 0..tiling.count() {
        let (xs, ys) = tiling.bounds(t);
        let (mut e_corrected, mut e_rs, mut moved) = (0.0f64, 0.0f64, false);
        for by in ys.start / BLOCK..ys.end.div_ceil(BLOCK) {
            for bx in xs.start / BLOCK..xs.end.div_ceil(BLOCK) {
                let i = by * bw + bx;
                e_corrected += (c[i] - g[i]).abs() as f64;
                e_rs += (r[i] - g[i]).abs() as f64;
                moved |= c[i] != r[i];
            }
        }
        if !moved {
            continue;
        }
        if e_corrected <= e_rs * MARGIN {
            report.kept += 1;
            continue;
        }
        report.reverted += 1;
        for y in ys.clone() {
            let span = y * w * ch + xs.start * ch..y * w * ch + xs.end * ch;
            corrected.data_mut()[span.clone()].copy_from_slice(&rs.data()[span]);
        }
    }
    report
}

/// Mean over each BLOCK×BLOCK block (and channel) of `ln(v + eps)`, row-major blocks.
fn block_log_means(img: &FloatImage, eps: f32) -> Vec<f32> {
    let (w, h, ch) = img.dims();
    let (bw, bh) = (w.div_ceil(BLOCK), h.div_ceil(BLOCK));
    let mut sum = vec![0.0f32; bw * bh];
    let mut count = vec![0u32; bw * bh];
    for y in 0..h {
        let row = img.row(y);
        let base = (y / BLOCK) * bw;
        for x in 0..w {
            let i = base + x / BLOCK;
            for &v in &row[x * ch..(x + 1) * ch] {
                sum[i] += (v.max(0.0) + eps).ln();
            }
            count[i] += ch as u32;
        }
    }
    sum.iter().zip(&count).map(|(s, &n)| s / n as f32).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image(w: usize, h: usize, f: impl Fn(usize, usize) -> f32) -> FloatImage {
        FloatImage::from_fn(w, h, 1, |x, y, p| p[0] = f(x, y)).unwrap()
    }

    #[test]
    fn keeps_tiles_that_agree_with_the_events_and_reverts_the_others() {
        let (w, h) = (64, 32);
        let tiling = Tiling::new(w, h, 32);
        // The events say: an edge at x = 20 in the left tile, x = 52 in the right one.
        let truth = image(w, h, |x, _| if x % 32 < 20 { 0.2 } else { 0.8 });
        let rs = image(w, h, |x, _| if x % 32 < 16 { 0.2 } else { 0.8 });
        // The correction moves the left edge right (to 20) and the right edge far the wrong
        // way (to 2: 18 columns off where the RS image is 4).
        let mut corrected = image(w, h, |x, _| match x {
            0..32 => truth.pixel(x, 0)[0],
            _ if x % 32 < 2 => 0.2,
            _ => 0.8,
        });
        let report = revert_untrusted_tiles(&mut corrected, &rs, &truth, &tiling, 1e-3);
        assert_eq!(
            report,
            GuardReport {
                kept: 1,
                reverted: 1
            }
        );
        for x in 0..w {
            let want = if x < 32 {
                truth.pixel(x, 5)[0]
            } else {
                rs.pixel(x, 5)[0]
            };
            assert_eq!(corrected.pixel(x, 5)[0], want, "x {x}");
        }
    }

    #[test]
    fn untouched_tiles_count_as_neither() {
        let rs = image(40, 20, |x, y| (x + y) as f32 / 60.0);
        let mut corrected = rs.clone();
        let report =
            revert_untrusted_tiles(&mut corrected, &rs, &rs, &Tiling::new(40, 20, 16), 1e-3);
        assert_eq!(report, GuardReport::default());
    }
}
