//! Grey images as the detectors take them: 8-bit, row-major, with a name for error messages.
//!
//! Frames come from files (PNG/JPEG through the `image` crate) or from memory as `u8` or `f32`
//! buffers (e.g. an image reconstructed from events, whose values have no fixed range). One owned
//! type keeps the detector's input contract in one place, and the `source_name` travels with the
//! pixels so every later error can say which image it was about.

use std::path::Path;

use crate::error::{CalibError, Result};

/// An 8-bit grey image, row-major, `data.len() == width * height`.
#[derive(Clone, Debug, PartialEq)]
pub struct GrayImage {
    width: usize,
    height: usize,
    data: Vec<u8>,
    source_name: String,
}

impl GrayImage {
    /// Wraps a row-major 8-bit buffer. `source_name` labels the image in errors.
    pub fn from_u8(
        width: usize,
        height: usize,
        data: &[u8],
        source_name: impl Into<String>,
    ) -> Result<Self> {
        let source_name = source_name.into();
        check_size(&source_name, width, height, data.len())?;
        Ok(Self {
            width,
            height,
            data: data.to_vec(),
            source_name,
        })
    }

    /// Converts a row-major `f32` buffer by stretching its own min..max onto 0..255.
    ///
    /// Event-derived images (accumulated polarities, reconstructed log intensity) have no fixed
    /// range, and the corner detector only needs relative contrast, so a per-image stretch is the
    /// one mapping that suits all of them. A constant image is refused with
    /// [`CalibError::FlatImage`] because no stretch can give it contrast.
    pub fn from_f32(
        width: usize,
        height: usize,
        data: &[f32],
        source_name: impl Into<String>,
    ) -> Result<Self> {
        let source_name = source_name.into();
        check_size(&source_name, width, height, data.len())?;
        let mut min = f32::INFINITY;
        let mut max = f32::NEG_INFINITY;
        for (index, &value) in data.iter().enumerate() {
            if !value.is_finite() {
                return Err(CalibError::NonFinitePixel {
                    source_name,
                    index,
                    value,
                });
            }
            min = min.min(value);
            max = max.max(value);
        }
        let span = max - min;
        if span <= f32::EPSILON * max.abs().max(1.0) {
            return Err(CalibError::FlatImage {
                source_name,
                min,
                max,
            });
        }
        let scale = 255.0 / span;
        let bytes = data
            .iter()
            .map(|&v| ((v - min) * scale).round().clamp(0.0, 255.0) as u8)
            .collect();
        Ok(Self {
            width,
            height,
            data: bytes,
            source_name,
        })
    }

    /// Loads a PNG or JPEG file and converts it to 8-bit grey (luma).
    pub fn load(path: &Path) -> Result<Self> {
        let decoded = image::open(path).map_err(|error| CalibError::ImageRead {
            path: path.to_path_buf(),
            error,
        })?;
        let luma = decoded.to_luma8();
        let (w, h) = (luma.width() as usize, luma.height() as usize);
        Self::from_u8(w, h, luma.as_raw(), path.display().to_string())
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Row-major pixels.
    pub fn data(&self) -> &[u8] {
        &self.data
    }

    /// The label used in error messages (file path or caller's name).
    pub fn source_name(&self) -> &str {
        &self.source_name
    }

    /// Pixel at integer coordinates; the caller keeps them in range.
    pub(crate) fn at(&self, x: usize, y: usize) -> u8 {
        self.data[y * self.width + x]
    }

    /// Bilinear sample at a sub-pixel position, clamped to the border.
    pub(crate) fn sample(&self, x: f64, y: f64) -> f64 {
        let max_x = (self.width - 1) as f64;
        let max_y = (self.height - 1) as f64;
        let x = x.clamp(0.0, max_x);
        let y = y.clamp(0.0, max_y);
        let x0 = x.floor() as usize;
        let y0 = y.floor() as usize;
        let x1 = (x0 + 1).min(self.width - 1);
        let y1 = (y0 + 1).min(self.height - 1);
        let fx = x - x0 as f64;
        let fy = y - y0 as f64;
        let top = f64::from(self.at(x0, y0)) * (1.0 - fx) + f64::from(self.at(x1, y0)) * fx;
        let bottom = f64::from(self.at(x0, y1)) * (1.0 - fx) + f64::from(self.at(x1, y1)) * fx;
        top * (1.0 - fy) + bottom * fy
    }

    /// Smallest and largest grey value.
    pub(crate) fn min_max(&self) -> (u8, u8) {
        self.data
            .iter()
            .fold((u8::MAX, u8::MIN), |(lo, hi), &v| (lo.min(v), hi.max(v)))
    }
}

fn check_size(source_name: &str, width: usize, height: usize, len: usize) -> Result<()> {
    if width == 0 || height == 0 || width.checked_mul(height) != Some(len) {
        return Err(CalibError::BufferSize {
            source_name: source_name.to_string(),
            width,
            height,
            len,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrong_buffer_length_is_refused() {
        let err = GrayImage::from_u8(4, 4, &[0; 15], "buf").unwrap_err();
        assert!(matches!(err, CalibError::BufferSize { len: 15, .. }));
        assert!(err.to_string().contains("buf"));
    }

    #[test]
    fn f32_is_stretched_to_full_range() {
        let img = GrayImage::from_f32(2, 2, &[-1.0, 0.0, 0.5, 1.0], "f").unwrap();
        assert_eq!(img.data(), &[0, 128, 191, 255]);
    }

    #[test]
    fn constant_f32_image_is_flat() {
        let err = GrayImage::from_f32(3, 1, &[0.2; 3], "flat").unwrap_err();
        assert!(matches!(err, CalibError::FlatImage { .. }));
    }

    #[test]
    fn nan_pixel_is_refused_with_its_index() {
        let err = GrayImage::from_f32(3, 1, &[0.0, f32::NAN, 1.0], "nan").unwrap_err();
        assert!(matches!(err, CalibError::NonFinitePixel { index: 1, .. }));
    }

    #[test]
    fn bilinear_sample_interpolates() {
        let img = GrayImage::from_u8(2, 2, &[0, 100, 100, 200], "s").unwrap();
        assert!((img.sample(0.5, 0.5) - 100.0).abs() < 1e-9);
        assert!((img.sample(1.0, 0.0) - 100.0).abs() < 1e-9);
        assert!((img.sample(5.0, 5.0) - 200.0).abs() < 1e-9);
    }
}
