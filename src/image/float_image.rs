//! [`FloatImage`]: an interleaved f32 image with 1 (grey) or 3 (RGB) channels.

/// Width, height or channel count that cannot make an image.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ImageSizeError {
    #[error("image size {width}x{height} is empty")]
    Empty { width: usize, height: usize },
    #[error("{channels} channels: only 1 (grey) and 3 (RGB) are supported")]
    Channels { channels: usize },
    #[error("a {width}x{height}x{channels} image needs {expected} samples, got {got}")]
    Length {
        width: usize,
        height: usize,
        channels: usize,
        expected: usize,
        got: usize,
    },
}

/// An f32 image, interleaved (`RGBRGB…` or grey), rows top to bottom, no padding.
///
/// Values are linear light unless the producer says otherwise; nothing here clamps.
#[derive(Clone, Debug, PartialEq)]
pub struct FloatImage {
    width: usize,
    height: usize,
    channels: usize,
    data: Vec<f32>,
}

impl FloatImage {
    /// An image filled with `value`.
    pub fn filled(
        width: usize,
        height: usize,
        channels: usize,
        value: f32,
    ) -> Result<Self, ImageSizeError> {
        Self::check(width, height, channels)?;
        Ok(Self {
            width,
            height,
            channels,
            data: vec![value; width * height * channels],
        })
    }

    /// An all-zero image.
    pub fn zeros(width: usize, height: usize, channels: usize) -> Result<Self, ImageSizeError> {
        Self::filled(width, height, channels, 0.0)
    }

    /// Wraps interleaved samples.
    pub fn from_vec(
        width: usize,
        height: usize,
        channels: usize,
        data: Vec<f32>,
    ) -> Result<Self, ImageSizeError> {
        Self::check(width, height, channels)?;
        let expected = width * height * channels;
        if data.len() != expected {
            return Err(ImageSizeError::Length {
                width,
                height,
                channels,
                expected,
                got: data.len(),
            });
        }
        Ok(Self {
            width,
            height,
            channels,
            data,
        })
    }

    /// Builds an image from a function of (x, y) returning all channels of that pixel.
    pub fn from_fn(
        width: usize,
        height: usize,
        channels: usize,
        mut f: impl FnMut(usize, usize, &mut [f32]),
    ) -> Result<Self, ImageSizeError> {
        let mut img = Self::zeros(width, height, channels)?;
        for y in 0..height {
            for x in 0..width {
                let i = (y * width + x) * channels;
                f(x, y, &mut img.data[i..i + channels]);
            }
        }
        Ok(img)
    }

    fn check(width: usize, height: usize, channels: usize) -> Result<(), ImageSizeError> {
        if width == 0 || height == 0 {
            return Err(ImageSizeError::Empty { width, height });
        }
        if channels != 1 && channels != 3 {
            return Err(ImageSizeError::Channels { channels });
        }
        Ok(())
    }

    pub fn width(&self) -> usize {
        self.width
    }
    pub fn height(&self) -> usize {
        self.height
    }
    pub fn channels(&self) -> usize {
        self.channels
    }
    /// (width, height, channels).
    pub fn dims(&self) -> (usize, usize, usize) {
        (self.width, self.height, self.channels)
    }
    pub fn data(&self) -> &[f32] {
        &self.data
    }
    pub fn data_mut(&mut self) -> &mut [f32] {
        &mut self.data
    }
    pub fn into_vec(self) -> Vec<f32> {
        self.data
    }

    /// Samples of row `y` (all channels).
    pub fn row(&self, y: usize) -> &[f32] {
        let n = self.width * self.channels;
        &self.data[y * n..(y + 1) * n]
    }
    pub fn row_mut(&mut self, y: usize) -> &mut [f32] {
        let n = self.width * self.channels;
        &mut self.data[y * n..(y + 1) * n]
    }

    /// All channels of pixel (x, y).
    pub fn pixel(&self, x: usize, y: usize) -> &[f32] {
        let i = (y * self.width + x) * self.channels;
        &self.data[i..i + self.channels]
    }
    pub fn pixel_mut(&mut self, x: usize, y: usize) -> &mut [f32] {
        let i = (y * self.width + x) * self.channels;
        &mut self.data[i..i + self.channels]
    }

    /// Linear luminance (Rec. 709 weights) as a one-channel image; a grey image is copied.
    pub fn luminance(&self) -> FloatImage {
        if self.channels == 1 {
            return self.clone();
        }
        let [wr, wg, wb] = super::LUMA_WEIGHTS;
        let data = self
            .data
            .chunks_exact(3)
            .map(|p| wr * p[0] + wg * p[1] + wb * p[2])
            .collect();
        FloatImage {
            width: self.width,
            height: self.height,
            channels: 1,
            data,
        }
    }

    /// The same image with three channels (grey is replicated; RGB is copied).
    pub fn to_rgb(&self) -> FloatImage {
        if self.channels == 3 {
            return self.clone();
        }
        let data = self.data.iter().flat_map(|&v| [v, v, v]).collect();
        FloatImage {
            width: self.width,
            height: self.height,
            channels: 3,
            data,
        }
    }

    /// Applies `f` to every sample.
    pub fn map(&self, f: impl Fn(f32) -> f32) -> FloatImage {
        FloatImage {
            data: self.data.iter().map(|&v| f(v)).collect(),
            ..*self
        }
    }

    /// The first sample that is NaN or infinite, as (x, y, channel, value).
    pub fn first_non_finite(&self) -> Option<(usize, usize, usize, f32)> {
        self.data.iter().position(|v| !v.is_finite()).map(|i| {
            let c = i % self.channels;
            let p = i / self.channels;
            (p % self.width, p / self.width, c, self.data[i])
        })
    }

    /// Bilinear sample of channel `c` at real coordinates (pixel centres at integers), with
    /// coordinates clamped to the image (border replication).
    #[inline]
    pub fn sample_bilinear(&self, x: f32, y: f32, c: usize) -> f32 {
        let s = self.bilinear_at(x, y);
        let at = |i: usize| self.data[i + c];
        let top = at(s.i00) + (at(s.i10) - at(s.i00)) * s.fx;
        let bottom = at(s.i01) + (at(s.i11) - at(s.i01)) * s.fx;
        top + (bottom - top) * s.fy
    }

    /// [`Self::sample_bilinear`] of every channel into `out` (one weight computation for all
    /// channels).
    #[inline]
    pub fn sample_bilinear_pixel(&self, x: f32, y: f32, out: &mut [f32]) {
        let s = self.bilinear_at(x, y);
        for (c, slot) in out.iter_mut().enumerate().take(self.channels) {
            let at = |i: usize| self.data[i + c];
            let top = at(s.i00) + (at(s.i10) - at(s.i00)) * s.fx;
            let bottom = at(s.i01) + (at(s.i11) - at(s.i01)) * s.fx;
            *slot = top + (bottom - top) * s.fy;
        }
    }

    /// The four neighbours' sample offsets and the weights of a bilinear sample.
    #[inline(always)]
    fn bilinear_at(&self, x: f32, y: f32) -> Bilinear {
        let xm = (self.width - 1) as f32;
        let ym = (self.height - 1) as f32;
        let x = x.clamp(0.0, xm);
        let y = y.clamp(0.0, ym);
        // Clamped to ≥ 0 (or NaN, which converts to 0 as `floor` would): truncation is the
        // floor, without the libm call `floor` is on baseline x86-64.
        let x0 = x as usize;
        let y0 = y as usize;
        let x1 = (x0 + 1).min(self.width - 1);
        let y1 = (y0 + 1).min(self.height - 1);
        let ch = self.channels;
        let idx = |xx: usize, yy: usize| (yy * self.width + xx) * ch;
        Bilinear {
            i00: idx(x0, y0),
            i10: idx(x1, y0),
            i01: idx(x0, y1),
            i11: idx(x1, y1),
            fx: x - x0 as f32,
            fy: y - y0 as f32,
        }
    }
}

/// Where a bilinear sample reads (offsets of the first channel) and its weights.
struct Bilinear {
    i00: usize,
    i10: usize,
    i01: usize,
    i11: usize,
    fx: f32,
    fy: f32,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_are_checked() {
        assert!(matches!(
            FloatImage::zeros(0, 3, 1),
            Err(ImageSizeError::Empty { .. })
        ));
        assert!(matches!(
            FloatImage::zeros(2, 3, 2),
            Err(ImageSizeError::Channels { channels: 2 })
        ));
        assert!(matches!(
            FloatImage::from_vec(2, 2, 3, vec![0.0; 11]),
            Err(ImageSizeError::Length {
                expected: 12,
                got: 11,
                ..
            })
        ));
    }

    #[test]
    fn luminance_and_bilinear() {
        let img = FloatImage::from_fn(3, 2, 3, |x, y, p| {
            p.copy_from_slice(&[x as f32, y as f32, 1.0]);
        })
        .unwrap();
        let l = img.luminance();
        assert!((l.pixel(2, 1)[0] - (0.2126 * 2.0 + 0.7152 + 0.0722)).abs() < 1e-6);
        assert!((img.sample_bilinear(0.5, 0.25, 0) - 0.5).abs() < 1e-6);
        assert!((img.sample_bilinear(0.5, 0.25, 1) - 0.25).abs() < 1e-6);
        // Clamped outside.
        assert_eq!(img.sample_bilinear(-4.0, 9.0, 0), 0.0);
        assert_eq!(img.sample_bilinear(-4.0, 9.0, 1), 1.0);
        let mut bad = img.clone();
        bad.pixel_mut(1, 1)[2] = f32::NAN;
        let (x, y, c, _) = bad.first_non_finite().unwrap();
        assert_eq!((x, y, c), (1, 1, 2));
    }
}
