//! JPEG (for the page) and PNG (lossless, the latest corrected frame) encoding of the panels.
use jpeg_encoder::{ColorType, Encoder};

use super::render::Rgb8;

/// JPEG quality of the corrected panel: high enough that the page's image is within a few
/// codes of the correction (the browser test asks ≥ 35 dB PSNR against the offline output).
pub const QUALITY: u8 = 92;

/// JPEG quality of the RS and event panels, which are looked at, not measured: at 80 they
/// encode in about two thirds of the time (fewer AC coefficients to write).
pub const VIEW_QUALITY: u8 = 80;

pub fn encode_jpeg(img: &Rgb8) -> Result<Vec<u8>, String> {
    encode_jpeg_at(img, QUALITY)
}

pub fn encode_jpeg_at(img: &Rgb8, quality: u8) -> Result<Vec<u8>, String> {
    let (w, h) = (
        u16::try_from(img.width).map_err(|_| format!("width {} > 65535", img.width))?,
        u16::try_from(img.height).map_err(|_| format!("height {} > 65535", img.height))?,
    );
    let mut out = Vec::with_capacity(img.data.len() / 8);
    Encoder::new(&mut out, quality)
        .encode(&img.data, w, h, ColorType::Rgb)
        .map_err(|e| e.to_string())?;
    Ok(out)
}

pub fn encode_png(img: &Rgb8) -> Result<Vec<u8>, String> {
    use image::ImageEncoder;
    let mut out = Vec::new();
    image::codecs::png::PngEncoder::new_with_quality(
        &mut out,
        image::codecs::png::CompressionType::Fast,
        image::codecs::png::FilterType::Sub,
    )
    .write_image(
        &img.data,
        img.width as u32,
        img.height as u32,
        image::ExtendedColorType::Rgb8,
    )
    .map_err(|e| e.to_string())?;
    Ok(out)
}
