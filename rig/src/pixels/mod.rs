//! Camera pixel formats → the formats a sequence stores ([`crate::device::PixelFormat`]).
//!
//! Cameras deliver what their sensor and link make cheap: a Bayer mosaic from a colour GS camera
//! (`BayerRG8`), packed 4:2:2 YUV (`YUYV`) or motion JPEG (`MJPEG`) from a UVC webcam, plain 8-bit
//! grey (`GREY`). The sequence stores Mono8 or RGB8, so every backend converts with these plain
//! functions. They are independent of any device or cargo feature, so they are always built and
//! tested, and a recorded buffer converts exactly as a live one.
//!
//! Every function takes the source buffer with its [`PackedLayout`] (V4L2 and GenICam rows may
//! be padded: `stride` ≥ the row's bytes) and appends the packed result to a cleared `out`, so
//! a caller can reuse one allocation (a pool buffer) per frame.
mod bayer;
mod camera_format;
mod grey;
mod mjpeg;
mod yuyv;

pub use bayer::{demosaic_bilinear, BayerPattern, UnknownBayerPattern};
pub use camera_format::{convert, CameraFormat, UnknownCameraFormat};
pub use grey::grey_to_mono8;
pub use mjpeg::{decode_mjpeg, has_huffman_tables};
pub use yuyv::{yuv601_to_rgb, yuyv_to_mono8, yuyv_to_rgb8};

/// Size of a source image and the bytes between the starts of two rows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PackedLayout {
    pub width: u32,
    pub height: u32,
    /// Bytes from one row's start to the next (V4L2 `bytesperline`).
    pub stride: usize,
}

impl PackedLayout {
    /// A layout whose rows are `bytes_per_pixel · width` bytes, unpadded.
    pub fn packed(width: u32, height: u32, bytes_per_pixel: usize) -> Self {
        Self {
            width,
            height,
            stride: width as usize * bytes_per_pixel,
        }
    }
}

/// Why a buffer cannot be converted.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum ConvertError {
    #[error("{format}: image size {width}x{height} is empty")]
    Empty {
        format: &'static str,
        width: u32,
        height: u32,
    },
    #[error("{format}: a row of {width} pixels needs {needed} bytes, but the stride is {stride}")]
    Stride {
        format: &'static str,
        width: u32,
        stride: usize,
        needed: usize,
    },
    #[error(
        "{format}: a {width}x{height} image with stride {stride} needs {expected} bytes, got {got}"
    )]
    Short {
        format: &'static str,
        width: u32,
        height: u32,
        stride: usize,
        expected: usize,
        got: usize,
    },
    #[error("{format}: width {width} must be even (two pixels share one U and one V sample)")]
    OddWidth { format: &'static str, width: u32 },
    #[error("{from} frames cannot be stored as {to}")]
    Unsupported {
        from: &'static str,
        to: &'static str,
    },
    #[error("MJPEG: {0}")]
    Jpeg(String),
    #[error(
        "MJPEG: the frame is {got_width}x{got_height}, the stream was set up for {width}x{height}"
    )]
    JpegSize {
        width: u32,
        height: u32,
        got_width: u32,
        got_height: u32,
    },
}

/// Checks `src` against `layout` for `bytes_per_pixel`, returning the bytes of one packed row.
/// The last row may end right after its pixels (no trailing padding is required).
pub(crate) fn check_layout(
    format: &'static str,
    src: &[u8],
    layout: PackedLayout,
    bytes_per_pixel: usize,
) -> Result<usize, ConvertError> {
    let PackedLayout {
        width,
        height,
        stride,
    } = layout;
    if width == 0 || height == 0 {
        return Err(ConvertError::Empty {
            format,
            width,
            height,
        });
    }
    let row = width as usize * bytes_per_pixel;
    if stride < row {
        return Err(ConvertError::Stride {
            format,
            width,
            stride,
            needed: row,
        });
    }
    let expected = stride * (height as usize - 1) + row;
    if src.len() < expected {
        return Err(ConvertError::Short {
            format,
            width,
            height,
            stride,
            expected,
            got: src.len(),
        });
    }
    Ok(row)
}

/// The rows of `src`, each cut to `row` bytes.
pub(crate) fn rows(src: &[u8], layout: PackedLayout, row: usize) -> impl Iterator<Item = &[u8]> {
    (0..layout.height as usize).map(move |y| &src[y * layout.stride..y * layout.stride + row])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layouts_are_checked() {
        let l = PackedLayout {
            width: 4,
            height: 2,
            stride: 6,
        };
        // The last row needs no padding: 6 + 4 bytes.
        assert_eq!(check_layout("GREY", &[0; 10], l, 1), Ok(4));
        assert!(matches!(
            check_layout("GREY", &[0; 9], l, 1),
            Err(ConvertError::Short {
                expected: 10,
                got: 9,
                ..
            })
        ));
        assert!(matches!(
            check_layout("YUYV", &[0; 100], l, 2),
            Err(ConvertError::Stride { needed: 8, .. })
        ));
        let e = check_layout("GREY", &[], PackedLayout::packed(0, 3, 1), 1).unwrap_err();
        assert_eq!(e.to_string(), "GREY: image size 0x3 is empty");
    }
}
