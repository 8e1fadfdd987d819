//! Bayer mosaics (GenICam `BayerRG8`, `BayerBG8`, `BayerGR8`, `BayerGB8`) → RGB8 by bilinear
//! interpolation.
//!
//! Bilinear is the demosaic a recorder can afford at 160 fps and, unlike edge-directed methods,
//! its result is a fixed linear function of the mosaic, so corrections downstream can model it.
//! Rigs that want the best colour store the raw mosaic instead (Mono8 plus the manifest's
//! `bayer_pattern`) and demosaic offline. Borders mirror the mosaic about the edge pixel
//! (index −1 reads index 1), which keeps every site's colour, so a flat scene stays flat up to
//! the edges.
use std::fmt;
use std::str::FromStr;

use super::{check_layout, ConvertError, PackedLayout};

/// The colours of the top-left 2×2 block, row by row.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BayerPattern {
    /// GenICam `BayerRG8`: R G / G B.
    Rggb,
    /// `BayerBG8`: B G / G R.
    Bggr,
    /// `BayerGR8`: G R / B G.
    Grbg,
    /// `BayerGB8`: G B / R G.
    Gbrg,
}

impl BayerPattern {
    pub const ALL: [BayerPattern; 4] = [Self::Rggb, Self::Bggr, Self::Grbg, Self::Gbrg];

    /// The name the manifest's `bayer_pattern` uses (`RGGB`, …).
    pub fn name(self) -> &'static str {
        match self {
            Self::Rggb => "RGGB",
            Self::Bggr => "BGGR",
            Self::Grbg => "GRBG",
            Self::Gbrg => "GBRG",
        }
    }

    /// The GenICam PFNC name of the 8-bit format (`BayerRG8`, …).
    pub fn pfnc_name(self) -> &'static str {
        match self {
            Self::Rggb => "BayerRG8",
            Self::Bggr => "BayerBG8",
            Self::Grbg => "BayerGR8",
            Self::Gbrg => "BayerGB8",
        }
    }

    /// The colour at `(x, y)`: 0 = red, 1 = green, 2 = blue.
    pub fn colour_at(self, x: usize, y: usize) -> usize {
        let (even_row, odd_row) = match self {
            Self::Rggb => ([0, 1], [1, 2]),
            Self::Bggr => ([2, 1], [1, 0]),
            Self::Grbg => ([1, 0], [2, 1]),
            Self::Gbrg => ([1, 2], [0, 1]),
        };
        if y.is_multiple_of(2) {
            even_row[x % 2]
        } else {
            odd_row[x % 2]
        }
    }
}

impl fmt::Display for BayerPattern {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A Bayer pattern name that is none of RGGB, BGGR, GRBG, GBRG (or their PFNC names).
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[error("unknown Bayer pattern {0:?} (known: RGGB, BGGR, GRBG, GBRG, or BayerRG8, BayerBG8, BayerGR8, BayerGB8)")]
pub struct UnknownBayerPattern(pub String);

impl FromStr for BayerPattern {
    type Err = UnknownBayerPattern;
    /// Accepts the manifest name (`RGGB`) and the PFNC name (`BayerRG8`), any case.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let t = s.trim();
        Self::ALL
            .into_iter()
            .find(|p| p.name().eq_ignore_ascii_case(t) || p.pfnc_name().eq_ignore_ascii_case(t))
            .ok_or_else(|| UnknownBayerPattern(s.to_string()))
    }
}

/// Mirror index: −1 → 1, n → n − 2 (n ≥ 2).
#[inline]
fn mirror(i: isize, n: usize) -> usize {
    if i < 0 {
        (-i) as usize
    } else if i as usize >= n {
        2 * (n - 1) - i as usize
    } else {
        i as usize
    }
}

/// Demosaics an 8-bit Bayer mosaic into packed RGB8 (bilinear; mirrored borders). The image must
/// be at least 2×2.
pub fn demosaic_bilinear(
    src: &[u8],
    layout: PackedLayout,
    pattern: BayerPattern,
    out: &mut Vec<u8>,
) -> Result<(), ConvertError> {
    check_layout(pattern.pfnc_name(), src, layout, 1)?;
    let (w, h) = (layout.width as usize, layout.height as usize);
    if w < 2 || h < 2 {
        return Err(ConvertError::Empty {
            format: pattern.pfnc_name(),
            width: layout.width,
            height: layout.height,
        });
    }
    let stride = layout.stride;
    let left: Vec<usize> = (0..w).map(|x| mirror(x as isize - 1, w)).collect();
    let right: Vec<usize> = (0..w).map(|x| mirror(x as isize + 1, w)).collect();
    out.clear();
    out.resize(w * h * 3, 0);
    for (y, dst) in out.chunks_exact_mut(w * 3).enumerate() {
        let row = |yy: usize| &src[yy * stride..yy * stride + w];
        let (up, mid, down) = (
            row(mirror(y as isize - 1, h)),
            row(y),
            row(mirror(y as isize + 1, h)),
        );
        // Colour of the pixels left/right of a green site in this row: red or blue.
        let row_has_red = (0..2).any(|x| pattern.colour_at(x, y) == 0);
        for x in 0..w {
            let (l, r) = (left[x], right[x]);
            let c = u16::from(mid[x]);
            let horizontal = u16::from(mid[l]) + u16::from(mid[r]);
            let vertical = u16::from(up[x]) + u16::from(down[x]);
            let cross = horizontal + vertical;
            let diagonal =
                u16::from(up[l]) + u16::from(up[r]) + u16::from(down[l]) + u16::from(down[r]);
            let avg2 = |s: u16| s.div_ceil(2) as u8;
            let avg4 = |s: u16| ((s + 2) / 4) as u8;
            let rgb = match pattern.colour_at(x, y) {
                0 => [c as u8, avg4(cross), avg4(diagonal)],
                2 => [avg4(diagonal), avg4(cross), c as u8],
                _ if row_has_red => [avg2(horizontal), c as u8, avg2(vertical)],
                _ => [avg2(vertical), c as u8, avg2(horizontal)],
            };
            dst[x * 3..x * 3 + 3].copy_from_slice(&rgb);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The mosaic a sensor with `pattern` records of an RGB image.
    fn mosaic(rgb: &[[u8; 3]], w: usize, pattern: BayerPattern) -> Vec<u8> {
        rgb.iter()
            .enumerate()
            .map(|(i, p)| p[pattern.colour_at(i % w, i / w)])
            .collect()
    }

    /// `rgb` (`w`×`h`) through a `pattern` sensor, demosaiced back to RGB8.
    fn mosaic_and_demosaic(rgb: &[[u8; 3]], w: usize, h: usize, pattern: BayerPattern) -> Vec<u8> {
        let mut out = Vec::new();
        demosaic_bilinear(
            &mosaic(rgb, w, pattern),
            PackedLayout::packed(w as u32, h as u32, 1),
            pattern,
            &mut out,
        )
        .unwrap();
        out
    }

    #[test]
    fn a_flat_scene_stays_flat_up_to_the_edges() {
        let (w, h) = (7, 5);
        for pattern in BayerPattern::ALL {
            let scene = vec![[200u8, 90, 13]; w * h];
            let out = mosaic_and_demosaic(&scene, w, h, pattern);
            let expected: Vec<u8> = scene.iter().flatten().copied().collect();
            assert_eq!(out, expected, "{pattern}");
        }
    }

    #[test]
    fn a_small_rggb_mosaic_converts_pixel_exactly() {
        // R G R G / G B G B / R G R G / G B G B with distinct values, computed by hand.
        #[rustfmt::skip]
        let src = [
            10, 20, 30, 40,
            50, 60, 70, 80,
            90, 100, 110, 120,
            130, 140, 150, 160,
        ];
        let mut out = Vec::new();
        demosaic_bilinear(
            &src,
            PackedLayout::packed(4, 4, 1),
            BayerPattern::Rggb,
            &mut out,
        )
        .unwrap();
        let px = |x: usize, y: usize| {
            [
                out[(y * 4 + x) * 3],
                out[(y * 4 + x) * 3 + 1],
                out[(y * 4 + x) * 3 + 2],
            ]
        };
        // (0,0) red: G = (20 + 20 + 50 + 50)/4 (mirrored), B = 60 (all four diagonals mirror to it).
        assert_eq!(px(0, 0), [10, 35, 60]);
        // (1,1) blue: R = (10+30+90+110)/4 = 60, G = (20+100+50+70)/4 = 60.
        assert_eq!(px(1, 1), [60, 60, 60]);
        // (2,1) green in a blue row: B = (60+80)/2 = 70, R = (30+110)/2 = 70.
        assert_eq!(px(2, 1), [70, 70, 70]);
        // (1,2) green in a red row: R = (90+110)/2 = 100, B = (60+140)/2 = 100.
        assert_eq!(px(1, 2), [100, 100, 100]);
        // (3,3) blue at the corner: R mirrors to 110 on all four diagonals; G = (120+120+150+150)/4.
        assert_eq!(px(3, 3), [110, 135, 160]);
        // (2,2) red: G = (100+120+70+150)/4 = 110, B = (60+80+140+160)/4 = 110.
        assert_eq!(px(2, 2), [110, 110, 110]);
    }

    #[test]
    fn a_linear_ramp_is_exact_inside_the_border() {
        // Every channel a ramp along x with an even step: bilinear reproduces it exactly away
        // from the mirrored columns.
        let (w, h) = (12, 6);
        let scene: Vec<[u8; 3]> = (0..w * h)
            .map(|i| {
                let x = (i % w) as u8;
                [10 + 4 * x, 100 + 2 * x, 200 - 6 * x]
            })
            .collect();
        for pattern in BayerPattern::ALL {
            let out = mosaic_and_demosaic(&scene, w, h, pattern);
            for y in 0..h {
                for x in 1..w - 1 {
                    let i = (y * w + x) * 3;
                    assert_eq!(out[i..i + 3], scene[y * w + x], "{pattern} at ({x},{y})");
                }
            }
        }
    }

    #[test]
    fn names_parse_and_tiny_images_are_refused() {
        assert_eq!("BayerRG8".parse(), Ok(BayerPattern::Rggb));
        assert_eq!("gbrg".parse(), Ok(BayerPattern::Gbrg));
        assert!("RGBG".parse::<BayerPattern>().is_err());
        let mut out = Vec::new();
        assert!(demosaic_bilinear(
            &[1],
            PackedLayout::packed(1, 1, 1),
            BayerPattern::Rggb,
            &mut out
        )
        .is_err());
        // A padded stride is honoured: the padding bytes (255) must not leak in.
        let src = [9, 9, 255, 9, 9];
        demosaic_bilinear(
            &src,
            PackedLayout {
                width: 2,
                height: 2,
                stride: 3,
            },
            BayerPattern::Grbg,
            &mut out,
        )
        .unwrap();
        assert!(out.iter().all(|&v| v == 9), "{out:?}");
    }
}
