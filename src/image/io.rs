//! Converting [`FloatImage`]s to and from files and the rig's packed frame buffers.
//!
//! Integer samples are normalised to 0..1 and decoded to linear light with the source's
//! [`Transfer`]; float samples (EXR, Mono32f/RGB32f) are taken as they are. Writing does the
//! reverse, with rounding to the nearest code and clamping to the code range.
use std::path::Path;

use evshutter_rig::device::{Image as RigImage, ImageLayout, PixelFormat};

use super::{FloatImage, ImageSizeError, Transfer};

/// Why an image could not be read or written; every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum ImageIoError {
    #[error("{path}: cannot read image: {error}")]
    Read { path: String, error: String },
    #[error("{path}: cannot write image: {error}")]
    Write { path: String, error: String },
    #[error("{path}: {what}")]
    Unsupported { path: String, what: String },
}

/// Reads a PNG, JPEG (any bit depth, grey or colour, alpha dropped) or EXR file as linear light.
/// `transfer` says how the file's integer codes are encoded (ignored for EXR, which is linear).
pub fn load(path: &Path, transfer: Transfer) -> Result<FloatImage, ImageIoError> {
    let is_exr = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("exr"));
    if is_exr {
        let bytes = std::fs::read(path).map_err(|e| ImageIoError::Read {
            path: path.display().to_string(),
            error: e.to_string(),
        })?;
        let rig = evshutter_rig::sequence::decode_image(&bytes, path).map_err(|e| {
            ImageIoError::Read {
                path: path.display().to_string(),
                error: e.to_string(),
            }
        })?;
        return from_rig_image(&rig, Transfer::Linear).map_err(|e| ImageIoError::Unsupported {
            path: path.display().to_string(),
            what: e.to_string(),
        });
    }
    let decoded = image::ImageReader::open(path)
        .and_then(|r| r.with_guessed_format())
        .map_err(|e| ImageIoError::Read {
            path: path.display().to_string(),
            error: e.to_string(),
        })?
        .decode()
        .map_err(|e| ImageIoError::Read {
            path: path.display().to_string(),
            error: e.to_string(),
        })?;
    let grey = !decoded.color().has_color();
    let (w, h) = (decoded.width() as usize, decoded.height() as usize);
    let data: Vec<f32> = if grey {
        decoded
            .into_luma16()
            .into_raw()
            .into_iter()
            .map(|v| transfer.to_linear(v as f32 / 65535.0))
            .collect()
    } else {
        decoded
            .into_rgb16()
            .into_raw()
            .into_iter()
            .map(|v| transfer.to_linear(v as f32 / 65535.0))
            .collect()
    };
    FloatImage::from_vec(w, h, if grey { 1 } else { 3 }, data).map_err(|e| {
        ImageIoError::Unsupported {
            path: path.display().to_string(),
            what: e.to_string(),
        }
    })
}

/// Writes a linear image as an 8- or 16-bit PNG encoded with `transfer` (values clamped to 0..1).
pub fn save_png(
    path: &Path,
    img: &FloatImage,
    bits: u8,
    transfer: Transfer,
) -> Result<(), ImageIoError> {
    let format = match (img.channels(), bits) {
        (1, 8) => PixelFormat::Mono8,
        (1, 16) => PixelFormat::Mono16,
        (3, 8) => PixelFormat::Rgb8,
        (3, 16) => PixelFormat::Rgb16,
        _ => {
            return Err(ImageIoError::Unsupported {
                path: path.display().to_string(),
                what: format!("PNG with {bits} bits per sample (8 or 16 are supported)"),
            })
        }
    };
    let rig = to_rig_image(img, format, transfer);
    let bytes = evshutter_rig::sequence::encode_image(
        rig.view(),
        evshutter_rig::sequence::PngCompression::Fast,
    )
    .map_err(|error| ImageIoError::Write {
        path: path.display().to_string(),
        error: error.to_string(),
    })?;
    std::fs::write(path, bytes).map_err(|e| ImageIoError::Write {
        path: path.display().to_string(),
        error: e.to_string(),
    })
}

/// A rig frame buffer as a linear float image. Integer formats are decoded with `transfer`;
/// float formats are returned unchanged.
pub fn from_rig_image(image: &RigImage, transfer: Transfer) -> Result<FloatImage, ImageSizeError> {
    let layout = image.layout();
    let (w, h) = (layout.width as usize, layout.height as usize);
    let channels = layout.format.channels();
    let view = image.view();
    let data: Vec<f32> = match layout.format {
        PixelFormat::Mono8 | PixelFormat::Rgb8 => {
            let table = transfer.table_u8();
            view.bytes().iter().map(|&v| table[v as usize]).collect()
        }
        PixelFormat::Mono16 | PixelFormat::Rgb16 => {
            let table = transfer.table_u16();
            view.samples_u16().map(|v| table[v as usize]).collect()
        }
        PixelFormat::Mono32f | PixelFormat::Rgb32f => view.samples_f32().collect(),
    };
    FloatImage::from_vec(w, h, channels, data)
}

/// A linear float image as a rig frame buffer in `format` (integer formats encoded with
/// `transfer`, rounded and clamped; float formats stored as they are). Grey ↔ RGB is converted
/// (luminance / replication) when the format's channel count differs.
pub fn to_rig_image(img: &FloatImage, format: PixelFormat, transfer: Transfer) -> RigImage {
    let img = match (img.channels(), format.channels()) {
        (3, 1) => img.luminance(),
        (1, 3) => img.to_rgb(),
        _ => img.clone(),
    };
    let layout = ImageLayout::new(img.width() as u32, img.height() as u32, format);
    let encode = |v: f32, max: f32| {
        let e = transfer.from_linear(v).clamp(0.0, 1.0);
        if e.is_nan() {
            0.0
        } else {
            (e * max).round()
        }
    };
    let result = match format {
        PixelFormat::Mono8 | PixelFormat::Rgb8 => RigImage::new(
            layout,
            img.data().iter().map(|&v| encode(v, 255.0) as u8).collect(),
        ),
        PixelFormat::Mono16 | PixelFormat::Rgb16 => {
            let samples: Vec<u16> = img
                .data()
                .iter()
                .map(|&v| encode(v, 65535.0) as u16)
                .collect();
            RigImage::from_u16(layout, &samples)
        }
        PixelFormat::Mono32f | PixelFormat::Rgb32f => RigImage::from_f32(layout, img.data()),
    };
    result.expect("layout and sample count agree by construction")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png_round_trip_is_within_one_code() {
        let dir = tempfile::tempdir().unwrap();
        let img = FloatImage::from_fn(17, 9, 3, |x, y, p| {
            p[0] = x as f32 / 16.0;
            p[1] = y as f32 / 8.0;
            p[2] = 0.5;
        })
        .unwrap();
        for (bits, tol) in [(8u8, 1.0 / 255.0), (16, 1.0 / 65535.0)] {
            for transfer in Transfer::ALL {
                let path = dir.path().join(format!("t{bits}{transfer}.png"));
                save_png(&path, &img, bits, transfer).unwrap();
                let back = load(&path, transfer).unwrap();
                assert_eq!(back.dims(), img.dims());
                for (a, b) in img.data().iter().zip(back.data()) {
                    // Compare in the encoded domain, where the quantisation step is uniform.
                    let d = (transfer.from_linear(*a) - transfer.from_linear(*b)).abs();
                    assert!(d <= tol * 0.5 + 1e-6, "{bits} {transfer}: {a} vs {b}");
                }
            }
        }
    }

    #[test]
    fn float_formats_are_exact() {
        let img = FloatImage::from_fn(4, 3, 1, |x, y, p| p[0] = x as f32 * 1.5 - y as f32).unwrap();
        let rig = to_rig_image(&img, PixelFormat::Mono32f, Transfer::Srgb);
        assert_eq!(from_rig_image(&rig, Transfer::Srgb).unwrap(), img);
    }

    #[test]
    fn a_missing_file_is_named() {
        let e = load(Path::new("/nonexistent/x.png"), Transfer::Srgb).unwrap_err();
        assert!(e.to_string().contains("/nonexistent/x.png"), "{e}");
    }
}
