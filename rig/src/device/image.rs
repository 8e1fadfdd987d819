//! Frame-camera images: pixel formats and packed pixel buffers.
//!
//! Pixels are packed row by row without padding. Multi-byte samples are little-endian, as
//! GenICam cameras deliver them (Mono16, RGB16, Mono32f), so a camera buffer is used as it comes.
use std::fmt;
use std::str::FromStr;

/// The pixel formats the rig stores losslessly (PNG for integer formats, EXR for float).
///
/// Names follow the GenICam PFNC. Bayer cameras deliver their raw mosaic as `Mono8`/`Mono16`;
/// the colour filter pattern belongs in the sequence manifest, not the pixel format.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum PixelFormat {
    Mono8,
    Mono16,
    Rgb8,
    Rgb16,
    Mono32f,
    Rgb32f,
}

impl PixelFormat {
    pub const ALL: [PixelFormat; 6] = [
        Self::Mono8,
        Self::Mono16,
        Self::Rgb8,
        Self::Rgb16,
        Self::Mono32f,
        Self::Rgb32f,
    ];

    /// The PFNC name (`Mono8`, `RGB16`, `Mono32f`, …).
    pub fn name(self) -> &'static str {
        match self {
            Self::Mono8 => "Mono8",
            Self::Mono16 => "Mono16",
            Self::Rgb8 => "RGB8",
            Self::Rgb16 => "RGB16",
            Self::Mono32f => "Mono32f",
            Self::Rgb32f => "RGB32f",
        }
    }

    pub fn channels(self) -> usize {
        match self {
            Self::Mono8 | Self::Mono16 | Self::Mono32f => 1,
            Self::Rgb8 | Self::Rgb16 | Self::Rgb32f => 3,
        }
    }

    /// Bytes of one sample (one channel of one pixel).
    pub fn sample_bytes(self) -> usize {
        match self {
            Self::Mono8 | Self::Rgb8 => 1,
            Self::Mono16 | Self::Rgb16 => 2,
            Self::Mono32f | Self::Rgb32f => 4,
        }
    }

    pub fn bytes_per_pixel(self) -> usize {
        self.channels() * self.sample_bytes()
    }

    /// Samples are IEEE f32 (stored as EXR), not integers (stored as PNG).
    pub fn is_float(self) -> bool {
        matches!(self, Self::Mono32f | Self::Rgb32f)
    }
}

impl fmt::Display for PixelFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A pixel format name that is not one of [`PixelFormat::ALL`].
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[error("unknown pixel format {0:?} (known: Mono8, Mono16, RGB8, RGB16, Mono32f, RGB32f)")]
pub struct UnknownPixelFormat(pub String);

impl FromStr for PixelFormat {
    type Err = UnknownPixelFormat;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|f| f.name().eq_ignore_ascii_case(s.trim()))
            .ok_or_else(|| UnknownPixelFormat(s.to_string()))
    }
}

/// Size and pixel format of an image.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct ImageLayout {
    pub width: u32,
    pub height: u32,
    pub format: PixelFormat,
}

/// Why bytes do not form an image of a layout.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum ImageError {
    #[error("image size {width}x{height} is empty")]
    Empty { width: u32, height: u32 },
    #[error("a {layout} image needs {expected} bytes, got {got}")]
    Length {
        layout: String,
        expected: usize,
        got: usize,
    },
    #[error("image size {width}x{height} {format} does not fit in memory")]
    TooLarge {
        width: u32,
        height: u32,
        format: PixelFormat,
    },
}

impl ImageLayout {
    pub fn new(width: u32, height: u32, format: PixelFormat) -> Self {
        Self {
            width,
            height,
            format,
        }
    }

    /// Bytes of the packed image, or an error for an empty or impossibly large layout.
    pub fn byte_len(&self) -> Result<usize, ImageError> {
        if self.width == 0 || self.height == 0 {
            return Err(ImageError::Empty {
                width: self.width,
                height: self.height,
            });
        }
        (self.width as usize)
            .checked_mul(self.height as usize)
            .and_then(|n| n.checked_mul(self.format.bytes_per_pixel()))
            .filter(|&n| n <= isize::MAX as usize)
            .ok_or(ImageError::TooLarge {
                width: self.width,
                height: self.height,
                format: self.format,
            })
    }

    /// Bytes of one row.
    pub fn row_bytes(&self) -> usize {
        self.width as usize * self.format.bytes_per_pixel()
    }
}

impl fmt::Display for ImageLayout {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}x{} {}", self.width, self.height, self.format)
    }
}

/// Borrowed pixels of one image (e.g. a camera buffer), checked against the layout.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ImageView<'a> {
    layout: ImageLayout,
    data: &'a [u8],
}

impl<'a> ImageView<'a> {
    pub fn new(layout: ImageLayout, data: &'a [u8]) -> Result<Self, ImageError> {
        let expected = layout.byte_len()?;
        if data.len() != expected {
            return Err(ImageError::Length {
                layout: layout.to_string(),
                expected,
                got: data.len(),
            });
        }
        Ok(Self { layout, data })
    }

    pub fn layout(&self) -> ImageLayout {
        self.layout
    }

    /// The packed little-endian pixel bytes.
    pub fn bytes(&self) -> &'a [u8] {
        self.data
    }

    /// 16-bit samples (Mono16, RGB16) in row-major, channel-interleaved order.
    pub fn samples_u16(&self) -> impl Iterator<Item = u16> + 'a {
        self.data
            .chunks_exact(2)
            .map(|b| u16::from_le_bytes([b[0], b[1]]))
    }

    /// f32 samples (Mono32f, RGB32f), bit-exact (NaN payloads included).
    pub fn samples_f32(&self) -> impl Iterator<Item = f32> + 'a {
        self.data
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    pub fn to_image(&self) -> Image {
        Image {
            layout: self.layout,
            data: self.data.to_vec(),
        }
    }
}

/// An owned image.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Image {
    layout: ImageLayout,
    data: Vec<u8>,
}

impl Image {
    pub fn new(layout: ImageLayout, data: Vec<u8>) -> Result<Self, ImageError> {
        ImageView::new(layout, &data)?;
        Ok(Self { layout, data })
    }

    /// An image of 16-bit samples.
    pub fn from_u16(layout: ImageLayout, samples: &[u16]) -> Result<Self, ImageError> {
        Self::new(
            layout,
            samples.iter().flat_map(|s| s.to_le_bytes()).collect(),
        )
    }

    /// An image of f32 samples.
    pub fn from_f32(layout: ImageLayout, samples: &[f32]) -> Result<Self, ImageError> {
        Self::new(
            layout,
            samples.iter().flat_map(|s| s.to_le_bytes()).collect(),
        )
    }

    pub fn layout(&self) -> ImageLayout {
        self.layout
    }

    pub fn view(&self) -> ImageView<'_> {
        ImageView {
            layout: self.layout,
            data: &self.data,
        }
    }

    pub fn bytes(&self) -> &[u8] {
        &self.data
    }

    pub fn into_bytes(self) -> Vec<u8> {
        self.data
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn formats_parse_and_size() {
        for f in PixelFormat::ALL {
            assert_eq!(f.name().parse::<PixelFormat>(), Ok(f));
        }
        assert_eq!("rgb16".parse(), Ok(PixelFormat::Rgb16));
        assert!("BayerRG8".parse::<PixelFormat>().is_err());
        assert_eq!(PixelFormat::Rgb32f.bytes_per_pixel(), 12);
        assert!(PixelFormat::Mono32f.is_float() && !PixelFormat::Mono16.is_float());
    }

    #[test]
    fn views_check_length() {
        let layout = ImageLayout::new(3, 2, PixelFormat::Mono16);
        assert_eq!(layout.byte_len(), Ok(12));
        assert!(ImageView::new(layout, &[0; 11]).is_err());
        let img = Image::from_u16(layout, &[1, 2, 3, 4, 5, 65535]).unwrap();
        assert_eq!(
            img.view().samples_u16().collect::<Vec<_>>(),
            vec![1, 2, 3, 4, 5, 65535]
        );
        assert!(ImageLayout::new(0, 2, PixelFormat::Mono8)
            .byte_len()
            .is_err());
        assert!(ImageLayout::new(u32::MAX, u32::MAX, PixelFormat::Rgb32f)
            .byte_len()
            .is_err());
    }
}
