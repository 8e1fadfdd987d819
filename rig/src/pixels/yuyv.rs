//! `YUYV` (V4L2 `V4L2_PIX_FMT_YUYV`, a.k.a. YUY2): packed 4:2:2, bytes `Y0 U Y1 V` per pixel pair.
//!
//! UVC webcams send BT.601 limited range ("studio swing": Y in 16..=235, U/V in 16..=240 around
//! 128). RGB is the textbook BT.601 inverse in 16.16 fixed point, rounded to nearest and clamped;
//! over all 2²⁴ inputs it is within 1 of the real-valued formula (checked below). Both pixels of
//! a pair take the pair's U and V (no chroma interpolation: the stored frame should show what
//! the camera sent, not a smoothed guess).
use super::{check_layout, rows, ConvertError, PackedLayout};

/// BT.601 limited-range coefficients ×2¹⁶: 255/219; and 255/224 times 1.402, 0.344136, 0.714136,
/// 1.772 (R←V, G←U, G←V, B←U).
const Y_GAIN: i32 = 76_309;
const R_V: i32 = 104_597;
const G_U: i32 = 25_675;
const G_V: i32 = 53_279;
const B_U: i32 = 132_201;
const HALF: i32 = 1 << 15;

#[inline]
fn clamp_u8(x: i32) -> u8 {
    (x >> 16).clamp(0, 255) as u8
}

/// One BT.601 limited-range YUV sample → RGB.
#[inline]
pub fn yuv601_to_rgb(y: u8, u: u8, v: u8) -> [u8; 3] {
    let yy = (i32::from(y) - 16) * Y_GAIN + HALF;
    let d = i32::from(u) - 128;
    let e = i32::from(v) - 128;
    [
        clamp_u8(yy + R_V * e),
        clamp_u8(yy - G_U * d - G_V * e),
        clamp_u8(yy + B_U * d),
    ]
}

fn check(src: &[u8], layout: PackedLayout) -> Result<usize, ConvertError> {
    if !layout.width.is_multiple_of(2) {
        return Err(ConvertError::OddWidth {
            format: "YUYV",
            width: layout.width,
        });
    }
    check_layout("YUYV", src, layout, 2)
}

/// YUYV → packed RGB8.
pub fn yuyv_to_rgb8(
    src: &[u8],
    layout: PackedLayout,
    out: &mut Vec<u8>,
) -> Result<(), ConvertError> {
    convert_rows(src, layout, out, 3, |r, out| {
        for q in r.chunks_exact(4) {
            out.extend_from_slice(&yuv601_to_rgb(q[0], q[1], q[3]));
            out.extend_from_slice(&yuv601_to_rgb(q[2], q[1], q[3]));
        }
    })
}

/// YUYV → Mono8: the luma bytes as they are (limited range, not stretched), so a grey stream
/// keeps the camera's own values.
pub fn yuyv_to_mono8(
    src: &[u8],
    layout: PackedLayout,
    out: &mut Vec<u8>,
) -> Result<(), ConvertError> {
    convert_rows(src, layout, out, 1, |r, out| {
        out.extend(r.iter().step_by(2))
    })
}

/// Checks `src`, then appends what `convert_row` makes of each of its rows to `out` (cleared
/// first, with room for `out_bytes_per_pixel` bytes a pixel).
#[inline(always)]
fn convert_rows(
    src: &[u8],
    layout: PackedLayout,
    out: &mut Vec<u8>,
    out_bytes_per_pixel: usize,
    mut convert_row: impl FnMut(&[u8], &mut Vec<u8>),
) -> Result<(), ConvertError> {
    let row = check(src, layout)?;
    out.clear();
    out.reserve(layout.width as usize * layout.height as usize * out_bytes_per_pixel);
    for r in rows(src, layout, row) {
        convert_row(r, out);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The real-valued BT.601 inverse, rounded half up and clamped.
    fn reference(y: u8, u: u8, v: u8) -> [u8; 3] {
        let (kr, kb) = (0.299, 0.114);
        let kg = 1.0 - kr - kb;
        let (ys, cs) = (255.0 / 219.0, 255.0 / 224.0);
        let yy = (f64::from(y) - 16.0) * ys;
        let (d, e) = (f64::from(u) - 128.0, f64::from(v) - 128.0);
        let r = yy + cs * 2.0 * (1.0 - kr) * e;
        let g = yy - cs * 2.0 * (1.0 - kb) * kb / kg * d - cs * 2.0 * (1.0 - kr) * kr / kg * e;
        let b = yy + cs * 2.0 * (1.0 - kb) * d;
        [r, g, b].map(|c| (c + 0.5).floor().clamp(0.0, 255.0) as u8)
    }

    #[test]
    fn fixed_point_is_within_one_of_the_formula_everywhere() {
        let mut off = 0u32;
        for y in 0..=255u8 {
            for u in 0..=255u8 {
                for v in 0..=255u8 {
                    let (a, b) = (yuv601_to_rgb(y, u, v), reference(y, u, v));
                    let d = a.iter().zip(&b).map(|(p, q)| p.abs_diff(*q)).max().unwrap();
                    assert!(d <= 1, "YUV {y},{u},{v}: {a:?} vs {b:?}");
                    off += u32::from(d);
                }
            }
        }
        // Off by one only where the exact value is within 2⁻¹⁶ of a rounding tie.
        assert!(off < 10_000, "{off} samples off by one");
    }

    #[test]
    fn a_recorded_colour_bar_buffer_converts_pixel_exactly() {
        // BT.601 75 % colour bars as a camera sends them (8-bit YUV of the standard), two pixels
        // per bar with different lumas in the black/white pair, in a 4x2 frame with 4 padding
        // bytes per row (stride 12). Expected RGB computed from the BT.601 inverse.
        #[rustfmt::skip]
        let src: Vec<u8> = vec![
            // white 180/128/128, yellow 162/44/142
            180, 128, 180, 128,   162, 44, 162, 142,   0xEE, 0xEE, 0xEE, 0xEE,
            // red 65/100/212, then black (16) and full white (235) sharing neutral chroma
            65, 100, 65, 212,     16, 128, 235, 128,
        ];
        let layout = PackedLayout {
            width: 4,
            height: 2,
            stride: 12,
        };
        let mut out = Vec::new();
        yuyv_to_rgb8(&src, layout, &mut out).unwrap();
        #[rustfmt::skip]
        let expected: Vec<u8> = vec![
            191, 191, 191,   191, 191, 191,   192, 192, 1,   192, 192, 1,
            191, 0, 1,       191, 0, 1,       0, 0, 0,       255, 255, 255,
        ];
        assert_eq!(out, expected);
        yuyv_to_mono8(&src, layout, &mut out).unwrap();
        assert_eq!(out, [180, 180, 162, 162, 65, 65, 16, 235]);
    }

    #[test]
    fn out_of_range_values_clamp() {
        assert_eq!(yuv601_to_rgb(0, 128, 128), [0, 0, 0]);
        assert_eq!(yuv601_to_rgb(255, 128, 128), [255, 255, 255]);
        // Green 112/72/58 and blue 35/212/114 of the bars.
        assert_eq!(yuv601_to_rgb(112, 72, 58), [0, 191, 0]);
        assert_eq!(yuv601_to_rgb(35, 212, 114), [0, 1, 192]);
        assert_eq!(yuv601_to_rgb(255, 255, 255), [255, 125, 255]);
    }

    #[test]
    fn odd_widths_and_short_buffers_are_refused() {
        let mut out = Vec::new();
        let e = yuyv_to_rgb8(&[0; 12], PackedLayout::packed(3, 2, 2), &mut out).unwrap_err();
        assert_eq!(
            e.to_string(),
            "YUYV: width 3 must be even (two pixels share one U and one V sample)"
        );
        assert!(matches!(
            yuyv_to_mono8(&[0; 15], PackedLayout::packed(4, 2, 2), &mut out),
            Err(ConvertError::Short { expected: 16, .. })
        ));
    }
}
