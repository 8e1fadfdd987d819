//! Frame files: lossless PNG for integer pixels (8/16-bit, grey or RGB) and EXR for f32.
//!
//! Both are read by every image tool, so a sequence's frames need no evshutter to look at.
//! PNG stores 16-bit samples big-endian and EXR stores channels by name (`Y` for grey, `R`,
//! `G`, `B`); the conversion to and from the rig's packed little-endian buffers is here.
use std::io::Cursor;
use std::path::Path;

use crate::device::{Image, ImageLayout, ImageView, PixelFormat};
use crate::formats::FormatError;

/// The file type a frame of a pixel format is stored as.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum FrameFileFormat {
    Png,
    Exr,
}

impl FrameFileFormat {
    pub fn for_pixel_format(format: PixelFormat) -> Self {
        if format.is_float() {
            Self::Exr
        } else {
            Self::Png
        }
    }

    pub fn extension(self) -> &'static str {
        match self {
            Self::Png => "png",
            Self::Exr => "exr",
        }
    }
}

/// PNG compression effort (all levels are lossless).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum PngCompression {
    None,
    /// Fast and still a good ratio (the `png` crate's fdeflate path). The default: a recorder
    /// encodes every frame live.
    #[default]
    Fast,
    Balanced,
    High,
}

/// Why a frame could not be encoded as its file.
#[derive(Debug, thiserror::Error)]
pub enum EncodeError {
    /// The pixel format is stored in the other file format (a caller bug, not bad data).
    #[error("{format} frames are stored as {stored_as}, not {asked}")]
    WrongFileFormat {
        format: PixelFormat,
        stored_as: &'static str,
        asked: &'static str,
    },
    #[error("PNG encoder: {0}")]
    Png(#[from] png::EncodingError),
    #[error("EXR encoder: {0}")]
    Exr(#[from] exr::error::Error),
}

/// Encodes an image as its frame file (PNG or EXR by pixel format).
pub fn encode_image(
    image: ImageView<'_>,
    compression: PngCompression,
) -> Result<Vec<u8>, EncodeError> {
    match FrameFileFormat::for_pixel_format(image.layout().format) {
        FrameFileFormat::Png => encode_png(image, compression),
        FrameFileFormat::Exr => encode_exr(image),
    }
}

/// Decodes a frame file; `path` names it in errors.
pub fn decode_image(bytes: &[u8], path: &Path) -> Result<Image, FormatError> {
    if bytes.starts_with(b"\x89PNG") {
        decode_png(bytes, path)
    } else if bytes.starts_with(&[0x76, 0x2f, 0x31, 0x01]) {
        decode_exr(bytes, path)
    } else {
        Err(FormatError::unusable(
            path,
            "neither a PNG nor an EXR file (wrong magic bytes)",
        ))
    }
}

fn encode_png(image: ImageView<'_>, compression: PngCompression) -> Result<Vec<u8>, EncodeError> {
    let layout = image.layout();
    let (color, depth) = match layout.format {
        PixelFormat::Mono8 => (png::ColorType::Grayscale, png::BitDepth::Eight),
        PixelFormat::Mono16 => (png::ColorType::Grayscale, png::BitDepth::Sixteen),
        PixelFormat::Rgb8 => (png::ColorType::Rgb, png::BitDepth::Eight),
        PixelFormat::Rgb16 => (png::ColorType::Rgb, png::BitDepth::Sixteen),
        format => {
            return Err(EncodeError::WrongFileFormat {
                format,
                stored_as: "EXR",
                asked: "PNG",
            })
        }
    };
    let mut out = Vec::with_capacity(image.bytes().len() / 2 + 1024);
    {
        let mut enc = png::Encoder::new(&mut out, layout.width, layout.height);
        enc.set_color(color);
        enc.set_depth(depth);
        enc.set_compression(match compression {
            PngCompression::None => png::Compression::NoCompression,
            PngCompression::Fast => png::Compression::Fast,
            PngCompression::Balanced => png::Compression::Balanced,
            PngCompression::High => png::Compression::High,
        });
        let mut writer = enc.write_header()?;
        if depth == png::BitDepth::Sixteen {
            let be: Vec<u8> = image
                .bytes()
                .chunks_exact(2)
                .flat_map(|b| [b[1], b[0]])
                .collect();
            writer.write_image_data(&be)?;
        } else {
            writer.write_image_data(image.bytes())?;
        }
        writer.finish()?;
    }
    Ok(out)
}

fn decode_png(bytes: &[u8], path: &Path) -> Result<Image, FormatError> {
    let broken = |e: png::DecodingError| {
        FormatError::unusable(path, format!("not a complete, valid PNG: {e}"))
    };
    let limits = png::Limits {
        bytes: MAX_FRAME_BYTES,
    };
    let decoder = png::Decoder::new_with_limits(Cursor::new(bytes), limits);
    let mut reader = decoder.read_info().map_err(broken)?;
    let info = reader.info();
    let (width, height) = (info.width, info.height);
    let format = match (info.color_type, info.bit_depth) {
        (png::ColorType::Grayscale, png::BitDepth::Eight) => PixelFormat::Mono8,
        (png::ColorType::Grayscale, png::BitDepth::Sixteen) => PixelFormat::Mono16,
        (png::ColorType::Rgb, png::BitDepth::Eight) => PixelFormat::Rgb8,
        (png::ColorType::Rgb, png::BitDepth::Sixteen) => PixelFormat::Rgb16,
        (color, depth) => {
            return Err(FormatError::invalid(
                path,
                0,
                "PNG colour type and bit depth",
                format!("{color:?} {depth:?}"),
                "frames are 8/16-bit grey or RGB",
            ))
        }
    };
    let layout = ImageLayout::new(width, height, format);
    let len = checked_len(layout, path)?;
    let mut buf = vec![0u8; reader.output_buffer_size().unwrap_or(len).max(len)];
    let out = reader.next_frame(&mut buf).map_err(broken)?;
    // Read on to IEND, so a file cut anywhere (even in its last chunk) is refused.
    reader.finish().map_err(broken)?;
    if out.line_size != layout.row_bytes() || out.buffer_size() < len {
        return Err(FormatError::unusable(
            path,
            format!(
                "PNG rows of {} bytes, expected {} for {layout}",
                out.line_size,
                layout.row_bytes()
            ),
        ));
    }
    buf.truncate(len);
    if format.sample_bytes() == 2 {
        for pair in buf.chunks_exact_mut(2) {
            pair.swap(0, 1);
        }
    }
    Image::new(layout, buf).map_err(|e| FormatError::unusable(path, e.to_string()))
}

fn encode_exr(image: ImageView<'_>) -> Result<Vec<u8>, EncodeError> {
    use exr::prelude::*;
    let layout = image.layout();
    let samples: Vec<f32> = image.samples_f32().collect();
    let size = (layout.width as usize, layout.height as usize);
    let channels: SmallVec<[AnyChannel<FlatSamples>; 4]> = match layout.format {
        PixelFormat::Mono32f => {
            SmallVec::from_vec(vec![AnyChannel::new("Y", FlatSamples::F32(samples))])
        }
        PixelFormat::Rgb32f => {
            let plane =
                |c: usize| FlatSamples::F32(samples.iter().skip(c).step_by(3).copied().collect());
            SmallVec::from_vec(vec![
                AnyChannel::new("R", plane(0)),
                AnyChannel::new("G", plane(1)),
                AnyChannel::new("B", plane(2)),
            ])
        }
        format => {
            return Err(EncodeError::WrongFileFormat {
                format,
                stored_as: "PNG",
                asked: "EXR",
            })
        }
    };
    let layer = Layer::new(
        size,
        LayerAttributes::default(),
        Encoding::FAST_LOSSLESS,
        AnyChannels::sort(channels),
    );
    let mut out = Cursor::new(Vec::new());
    exr::prelude::Image::from_layer(layer)
        .write()
        .non_parallel()
        .to_buffered(&mut out)?;
    Ok(out.into_inner())
}

fn decode_exr(bytes: &[u8], path: &Path) -> Result<Image, FormatError> {
    use exr::prelude::*;
    // Check the size the header claims before anything is allocated for it.
    let meta = exr::meta::MetaData::read_from_buffered(Cursor::new(bytes), false)
        .map_err(|e| FormatError::unusable(path, format!("not a complete, valid EXR: {e}")))?;
    for header in meta.headers.iter() {
        let size = header.layer_size;
        let channels = header.channels.list.len().max(1) as u64;
        if (size.width() as u64) * (size.height() as u64) * channels * 4 > MAX_FRAME_BYTES as u64 {
            return Err(FormatError::invalid(
                path,
                0,
                "EXR data window",
                format!("{}x{} x {channels} channels", size.width(), size.height()),
                format!("frames are at most {MAX_FRAME_BYTES} bytes"),
            ));
        }
    }
    let image = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .non_parallel()
        .from_buffered(Cursor::new(bytes))
        .map_err(|e| FormatError::unusable(path, format!("not a complete, valid EXR: {e}")))?;
    let layer = &image.layer_data;
    let (w, h) = (layer.size.width(), layer.size.height());
    let mut planes: Vec<(String, &[f32])> = Vec::new();
    for c in &layer.channel_data.list {
        let FlatSamples::F32(v) = &c.sample_data else {
            return Err(FormatError::invalid(
                path,
                0,
                format!("EXR channel {}", c.name),
                "f16/u32",
                "frames are f32",
            ));
        };
        planes.push((c.name.to_string(), v));
    }
    let names: Vec<&str> = planes.iter().map(|(n, _)| n.as_str()).collect();
    // Channels come sorted by name.
    let (format, order): (PixelFormat, Vec<usize>) = match names.as_slice() {
        ["Y"] => (PixelFormat::Mono32f, vec![0]),
        ["B", "G", "R"] => (PixelFormat::Rgb32f, vec![2, 1, 0]),
        other => {
            return Err(FormatError::invalid(
                path,
                0,
                "EXR channels",
                other.join(","),
                "frames have channel Y (grey) or R, G, B",
            ))
        }
    };
    let too_large = || FormatError::unusable(path, format!("EXR size {w}x{h} is too large"));
    let layout = ImageLayout::new(
        u32::try_from(w).map_err(|_| too_large())?,
        u32::try_from(h).map_err(|_| too_large())?,
        format,
    );
    let n = w * h;
    let mut data = Vec::with_capacity(checked_len(layout, path)?);
    for i in 0..n {
        for &c in &order {
            let v = planes[c].1.get(i).copied().unwrap_or(f32::NAN);
            data.extend_from_slice(&v.to_le_bytes());
        }
    }
    crate::device::Image::new(layout, data).map_err(|e| FormatError::unusable(path, e.to_string()))
}

/// Largest frame decoded (2 GiB): a corrupt header cannot make the reader allocate more.
const MAX_FRAME_BYTES: usize = 1 << 31;

fn checked_len(layout: ImageLayout, path: &Path) -> Result<usize, FormatError> {
    match layout.byte_len() {
        Ok(n) if n <= MAX_FRAME_BYTES => Ok(n),
        Ok(n) => Err(FormatError::invalid(
            path,
            0,
            "image size",
            layout,
            format!("{n} bytes: frames are at most {MAX_FRAME_BYTES} bytes"),
        )),
        Err(e) => Err(FormatError::unusable(path, e.to_string())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn round_trip(format: PixelFormat, data: Vec<u8>) {
        let layout = ImageLayout::new(5, 3, format);
        let img = Image::new(layout, data).unwrap();
        let bytes = encode_image(img.view(), PngCompression::Fast).unwrap();
        let back = decode_image(&bytes, Path::new("f")).unwrap();
        assert_eq!(back, img, "{format}");
    }

    #[test]
    fn every_format_is_pixel_exact() {
        for format in PixelFormat::ALL {
            let n = 15 * format.bytes_per_pixel();
            let data: Vec<u8> = if format.is_float() {
                let vals = [
                    0.0f32,
                    -1.5,
                    f32::MAX,
                    f32::MIN_POSITIVE,
                    1e-42,
                    f32::INFINITY,
                ];
                (0..n / 4)
                    .flat_map(|i| vals[i % vals.len()].to_le_bytes())
                    .collect()
            } else {
                (0..n).map(|i| (i * 37 + 11) as u8).collect()
            };
            round_trip(format, data);
        }
        // NaN payloads survive bit for bit.
        let nan = f32::from_bits(0x7fc0_1234);
        let data: Vec<u8> = (0..15).flat_map(|_| nan.to_le_bytes()).collect();
        round_trip(PixelFormat::Mono32f, data);
    }

    #[test]
    fn truncated_files_are_errors() {
        let img = Image::new(
            ImageLayout::new(64, 64, PixelFormat::Mono16),
            (0..64 * 64 * 2).map(|i| (i * 7) as u8).collect(),
        )
        .unwrap();
        let bytes = encode_image(img.view(), PngCompression::Fast).unwrap();
        for cut in [0, 10, bytes.len() / 2, bytes.len() - 1] {
            let err = decode_image(&bytes[..cut], Path::new("frames/000001.png"));
            assert!(err.is_err(), "cut at {cut}");
            assert!(err.unwrap_err().to_string().contains("frames/000001.png"));
        }
        let f = Image::new(
            ImageLayout::new(8, 8, PixelFormat::Rgb32f),
            vec![0; 8 * 8 * 12],
        )
        .unwrap();
        let bytes = encode_image(f.view(), PngCompression::Fast).unwrap();
        assert!(decode_image(&bytes[..bytes.len() - 3], Path::new("x.exr")).is_err());
    }
}
