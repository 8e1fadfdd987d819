//! What a camera delivers ([`CameraFormat`]) and the one entry point that turns it into what the
//! sequence stores ([`convert`]).
use std::fmt;
use std::str::FromStr;

use super::{
    decode_mjpeg, demosaic_bilinear, grey_to_mono8, yuyv_to_mono8, yuyv_to_rgb8, BayerPattern,
    ConvertError, PackedLayout,
};
use crate::device::PixelFormat;

/// A pixel format as a camera sends it (GenICam PFNC or V4L2 fourcc names).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum CameraFormat {
    /// `Mono8` (GenICam) = `GREY` (V4L2): one byte per pixel.
    Mono8,
    /// `Mono16`: two little-endian bytes per pixel (10–16 significant bits).
    Mono16,
    /// `RGB8`: three bytes per pixel, R first.
    Rgb8,
    /// `RGB16` (PFNC): three little-endian 16-bit channels per pixel, R first — what scientific
    /// colour cameras send at more than 8 bits, and what `evshutter simulate` stores, so a
    /// simulated sequence replays through `capture --mock` as a rig would record it.
    Rgb16,
    /// An 8-bit Bayer mosaic (`BayerRG8`, …).
    Bayer8(BayerPattern),
    /// V4L2 `YUYV` 4:2:2 (BT.601 limited range).
    Yuyv,
    /// V4L2 `MJPEG`: one JPEG per frame.
    Mjpeg,
}

impl CameraFormat {
    /// Every name [`CameraFormat::from_str`] accepts, for messages.
    pub const NAMES: &'static str =
        "Mono8 (or GREY), Mono16, RGB8, RGB16, BayerRG8, BayerBG8, BayerGR8, BayerGB8, YUYV, MJPEG";

    /// The PFNC name, or the V4L2 fourcc for the V4L2-only formats.
    pub fn name(self) -> &'static str {
        match self {
            // Stored as they come: named like the stored format.
            Self::Mono8 | Self::Mono16 | Self::Rgb8 | Self::Rgb16 => self.default_store().name(),
            Self::Bayer8(p) => p.pfnc_name(),
            Self::Yuyv => "YUYV",
            Self::Mjpeg => "MJPEG",
        }
    }

    /// Bytes per pixel of an uncompressed buffer (`None` for MJPEG).
    pub fn bytes_per_pixel(self) -> Option<usize> {
        match self {
            Self::Mono8 | Self::Bayer8(_) => Some(1),
            Self::Yuyv | Self::Mono16 => Some(2),
            Self::Rgb8 => Some(3),
            Self::Rgb16 => Some(6),
            Self::Mjpeg => None,
        }
    }

    /// The formats a sequence can store these frames as; the first is the default. A Bayer
    /// mosaic is demosaiced to RGB8 by default, or kept raw as Mono8 (lossless; the manifest's
    /// `bayer_pattern` then says how to read it).
    pub fn storable(self) -> &'static [PixelFormat] {
        match self {
            Self::Mono8 => &[PixelFormat::Mono8],
            Self::Mono16 => &[PixelFormat::Mono16],
            Self::Rgb8 => &[PixelFormat::Rgb8],
            Self::Rgb16 => &[PixelFormat::Rgb16],
            Self::Bayer8(_) | Self::Yuyv | Self::Mjpeg => &[PixelFormat::Rgb8, PixelFormat::Mono8],
        }
    }

    pub fn default_store(self) -> PixelFormat {
        self.storable()[0]
    }

    /// The Bayer pattern of a mosaic stored raw (as Mono8), for the manifest.
    pub fn raw_bayer_pattern(self, store: PixelFormat) -> Option<BayerPattern> {
        match (self, store) {
            (Self::Bayer8(p), PixelFormat::Mono8) => Some(p),
            _ => None,
        }
    }
}

impl fmt::Display for CameraFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A camera format name that is not one of [`CameraFormat::NAMES`].
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[error("unknown camera pixel format {0:?} (known: {names})", names = CameraFormat::NAMES)]
pub struct UnknownCameraFormat(pub String);

impl FromStr for CameraFormat {
    type Err = UnknownCameraFormat;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let t = s.trim();
        let is = |name: &str| t.eq_ignore_ascii_case(name);
        if is("Mono8") || is("GREY") {
            Ok(Self::Mono8)
        } else if is("Mono16") {
            Ok(Self::Mono16)
        } else if is("RGB8") || is("RGB8Packed") {
            Ok(Self::Rgb8)
        } else if is("RGB16") || is("RGB16Packed") {
            Ok(Self::Rgb16)
        } else if is("YUYV") || is("YUY2") {
            Ok(Self::Yuyv)
        } else if is("MJPEG") || is("MJPG") {
            Ok(Self::Mjpeg)
        } else if t.len() == 8 && t[..5].eq_ignore_ascii_case("Bayer") && t.ends_with('8') {
            t.parse()
                .map(Self::Bayer8)
                .map_err(|_| UnknownCameraFormat(s.to_string()))
        } else {
            Err(UnknownCameraFormat(s.to_string()))
        }
    }
}

/// Why [`convert`] refused a request that no buffer could satisfy.
fn unsupported(from: CameraFormat, to: PixelFormat) -> ConvertError {
    ConvertError::Unsupported {
        from: from.name(),
        to: to.name(),
    }
}

/// Packed rows of an already-stored format (only row padding is removed).
fn copy_rows(
    name: &'static str,
    src: &[u8],
    layout: PackedLayout,
    bytes_per_pixel: usize,
    out: &mut Vec<u8>,
) -> Result<(), ConvertError> {
    let row = super::check_layout(name, src, layout, bytes_per_pixel)?;
    out.clear();
    out.reserve(row * layout.height as usize);
    for r in super::rows(src, layout, row) {
        out.extend_from_slice(r);
    }
    Ok(())
}

/// Converts one camera buffer of `format` and `layout` into packed `store` pixels in `out`.
/// For MJPEG, `layout`'s size is the size the frame must have (its stride is ignored).
pub fn convert(
    src: &[u8],
    format: CameraFormat,
    layout: PackedLayout,
    store: PixelFormat,
    out: &mut Vec<u8>,
) -> Result<(), ConvertError> {
    use PixelFormat::{Mono8, Rgb8};
    match (format, store) {
        (CameraFormat::Mono8, Mono8) | (CameraFormat::Bayer8(_), Mono8) => {
            grey_to_mono8(src, layout, out)
        }
        (CameraFormat::Rgb8, Rgb8) => copy_rows("RGB8", src, layout, 3, out),
        (CameraFormat::Mono16, PixelFormat::Mono16) => copy_rows("Mono16", src, layout, 2, out),
        (CameraFormat::Rgb16, PixelFormat::Rgb16) => copy_rows("RGB16", src, layout, 6, out),
        (CameraFormat::Bayer8(p), Rgb8) => demosaic_bilinear(src, layout, p, out),
        (CameraFormat::Yuyv, Rgb8) => yuyv_to_rgb8(src, layout, out),
        (CameraFormat::Yuyv, Mono8) => yuyv_to_mono8(src, layout, out),
        (CameraFormat::Mjpeg, Rgb8 | Mono8) => decode_mjpeg(
            src,
            store == Mono8,
            Some((layout.width, layout.height)),
            out,
        )
        .map(|_| ()),
        (f, s) => Err(unsupported(f, s)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for f in [
            CameraFormat::Mono8,
            CameraFormat::Mono16,
            CameraFormat::Rgb8,
            CameraFormat::Yuyv,
            CameraFormat::Mjpeg,
            CameraFormat::Bayer8(BayerPattern::Rggb),
            CameraFormat::Bayer8(BayerPattern::Gbrg),
        ] {
            assert_eq!(f.name().parse(), Ok(f));
        }
        assert_eq!("GREY".parse(), Ok(CameraFormat::Mono8));
        assert_eq!("mjpg".parse(), Ok(CameraFormat::Mjpeg));
        let e = "Bayer8".parse::<CameraFormat>().unwrap_err();
        assert!(e.to_string().contains("known: Mono8 (or GREY)"), "{e}");
        assert!("BayerXX8".parse::<CameraFormat>().is_err());
    }

    #[test]
    fn rgb16_is_named_stored_and_copied_row_by_row() {
        let f: CameraFormat = "RGB16".parse().unwrap();
        assert_eq!(f, CameraFormat::Rgb16);
        assert_eq!(f.name(), "RGB16");
        assert_eq!(f.bytes_per_pixel(), Some(6));
        assert_eq!(f.default_store(), PixelFormat::Rgb16);
        // One row of one pixel (6 bytes) with 2 bytes of padding, two rows.
        let src = [1, 2, 3, 4, 5, 6, 0, 0, 7, 8, 9, 10, 11, 12, 0, 0];
        let layout = PackedLayout {
            width: 1,
            height: 2,
            stride: 8,
        };
        let mut out = Vec::new();
        convert(&src, f, layout, PixelFormat::Rgb16, &mut out).unwrap();
        assert_eq!(out, [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12]);
        assert!(convert(&src, f, layout, PixelFormat::Rgb8, &mut out).is_err());
    }

    #[test]
    fn convert_dispatches_and_refuses_impossible_pairs() {
        let mut out = Vec::new();
        let l = PackedLayout::packed(2, 2, 1);
        // A raw mosaic stored as Mono8 is the bytes themselves.
        convert(
            &[1, 2, 3, 4],
            CameraFormat::Bayer8(BayerPattern::Rggb),
            l,
            PixelFormat::Mono8,
            &mut out,
        )
        .unwrap();
        assert_eq!(out, [1, 2, 3, 4]);
        convert(
            &[7; 12],
            CameraFormat::Rgb8,
            PackedLayout::packed(2, 2, 3),
            PixelFormat::Rgb8,
            &mut out,
        )
        .unwrap();
        assert_eq!(out, [7; 12]);
        // Mono16 with a padded stride: 2 pixels of 2 bytes, stride 6.
        let src = [1, 2, 3, 4, 0xEE, 0xEE, 5, 6, 7, 8];
        let l16 = PackedLayout {
            width: 2,
            height: 2,
            stride: 6,
        };
        convert(
            &src,
            CameraFormat::Mono16,
            l16,
            PixelFormat::Mono16,
            &mut out,
        )
        .unwrap();
        assert_eq!(out, [1, 2, 3, 4, 5, 6, 7, 8]);
        let e = convert(&[0; 4], CameraFormat::Mono8, l, PixelFormat::Rgb8, &mut out).unwrap_err();
        assert_eq!(e.to_string(), "Mono8 frames cannot be stored as RGB8");
        assert_eq!(
            CameraFormat::Bayer8(BayerPattern::Bggr).raw_bayer_pattern(PixelFormat::Mono8),
            Some(BayerPattern::Bggr)
        );
        assert_eq!(CameraFormat::Yuyv.default_store(), PixelFormat::Rgb8);
    }
}
