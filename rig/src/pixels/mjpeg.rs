//! `MJPEG` (V4L2 `V4L2_PIX_FMT_MJPEG`): one baseline JPEG per frame, decoded with zune-jpeg.
//!
//! The one MJPEG quirk that matters: many UVC cameras leave out the Huffman tables (no DHT
//! segment) because the AVI/OpenDML MJPEG profile fixes them to the JPEG standard's example
//! tables (ITU T.81 Annex K.3). A plain JPEG decoder then fails. Such a frame is marked as MJPEG
//! with an `AVI1` APP0 segment, the marker AVI MJPEG frames carry, which makes the decoder use
//! those default tables.
use zune_jpeg::zune_core::bytestream::ZCursor;
use zune_jpeg::zune_core::colorspace::ColorSpace;
use zune_jpeg::zune_core::options::DecoderOptions;
use zune_jpeg::JpegDecoder;

use super::ConvertError;

const SOI: u8 = 0xD8;
const DHT: u8 = 0xC4;
const SOS: u8 = 0xDA;
const EOI: u8 = 0xD9;

/// Whether the JPEG declares Huffman tables before its first scan, or marks itself as AVI MJPEG
/// (whose decoder supplies the defaults). `false` also for bytes that are not a JPEG.
pub fn has_huffman_tables(jpeg: &[u8]) -> bool {
    let mut at = 2;
    if jpeg.len() < 4 || jpeg[0] != 0xFF || jpeg[1] != SOI {
        return false;
    }
    while at + 4 <= jpeg.len() {
        if jpeg[at] != 0xFF {
            return false;
        }
        let marker = jpeg[at + 1];
        if marker == 0xFF {
            at += 1; // fill byte
            continue;
        }
        if marker == SOS || marker == EOI {
            return false;
        }
        let len = usize::from(u16::from_be_bytes([jpeg[at + 2], jpeg[at + 3]]));
        if marker == DHT || (marker == 0xE0 && jpeg.get(at + 4..at + 8) == Some(b"AVI1")) {
            return true;
        }
        at += 2 + len;
    }
    false
}

/// The frame with an `AVI1` APP0 segment after SOI when it lacks Huffman tables (borrowed
/// unchanged otherwise).
fn with_default_tables(jpeg: &[u8]) -> std::borrow::Cow<'_, [u8]> {
    if has_huffman_tables(jpeg) || jpeg.len() < 2 {
        return std::borrow::Cow::Borrowed(jpeg);
    }
    // APP0, length 16: "AVI1", then polarity/reserved bytes (zero: progressive frame).
    let mut app0 = vec![0xFF, 0xE0, 0x00, 0x10];
    app0.extend_from_slice(b"AVI1");
    app0.resize(4 + 14, 0);
    let mut v = Vec::with_capacity(jpeg.len() + app0.len());
    v.extend_from_slice(&jpeg[..2]);
    v.extend_from_slice(&app0);
    v.extend_from_slice(&jpeg[2..]);
    std::borrow::Cow::Owned(v)
}

fn decode(
    jpeg: &[u8],
    colorspace: ColorSpace,
    expect: Option<(u32, u32)>,
    out: &mut Vec<u8>,
) -> Result<(u32, u32), ConvertError> {
    let jpeg = with_default_tables(jpeg);
    let options = DecoderOptions::default().jpeg_set_out_colorspace(colorspace);
    let mut decoder = JpegDecoder::new_with_options(ZCursor::new(&jpeg[..]), options);
    decoder
        .decode_headers()
        .map_err(|e| ConvertError::Jpeg(e.to_string()))?;
    let info = decoder
        .info()
        .ok_or_else(|| ConvertError::Jpeg("no frame header".into()))?;
    let (w, h) = (u32::from(info.width), u32::from(info.height));
    if let Some((width, height)) = expect.filter(|&e| e != (w, h)) {
        return Err(ConvertError::JpegSize {
            width,
            height,
            got_width: w,
            got_height: h,
        });
    }
    let size = decoder
        .output_buffer_size()
        .ok_or_else(|| ConvertError::Jpeg(format!("a {w}x{h} frame does not fit in memory")))?;
    out.clear();
    out.resize(size, 0);
    decoder
        .decode_into(out)
        .map_err(|e| ConvertError::Jpeg(e.to_string()))?;
    Ok((w, h))
}

/// Decodes one MJPEG frame into packed RGB8 (Mono8 when `grey`: the luma alone); `expect` is the size the stream was set up for
/// (a frame of another size is an error, not a silently different image). Returns the size.
pub fn decode_mjpeg(
    jpeg: &[u8],
    grey: bool,
    expect: Option<(u32, u32)>,
    out: &mut Vec<u8>,
) -> Result<(u32, u32), ConvertError> {
    let cs = if grey {
        ColorSpace::Luma
    } else {
        ColorSpace::RGB
    };
    decode(jpeg, cs, expect, out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::codecs::jpeg::JpegEncoder;
    use image::ExtendedColorType;

    fn encode(pixels: &[u8], w: u32, h: u32, colour: ExtendedColorType) -> Vec<u8> {
        let mut jpeg = Vec::new();
        JpegEncoder::new_with_quality(&mut jpeg, 100)
            .encode(pixels, w, h, colour)
            .unwrap();
        jpeg
    }

    /// The same JPEG with every DHT segment cut out (as a UVC camera sends it).
    fn strip_dht(jpeg: &[u8]) -> Vec<u8> {
        let mut out = jpeg[..2].to_vec();
        let mut at = 2;
        loop {
            let marker = jpeg[at + 1];
            if marker == SOS {
                out.extend_from_slice(&jpeg[at..]);
                return out;
            }
            let len = usize::from(u16::from_be_bytes([jpeg[at + 2], jpeg[at + 3]]));
            if marker != DHT {
                out.extend_from_slice(&jpeg[at..at + 2 + len]);
            }
            at += 2 + len;
        }
    }

    /// Grey levels in flat 16×16 blocks: at quality 100 (all quantisers 1) each block is its DC
    /// coefficient alone, so the decode is exact.
    fn blocks(w: u32, h: u32) -> Vec<u8> {
        (0..w * h)
            .map(|i| {
                let (bx, by) = ((i % w) / 16, (i / w) / 16);
                [16u8, 40, 128, 200, 235, 0, 255, 77][((bx + 3 * by) % 8) as usize]
            })
            .collect()
    }

    #[test]
    fn grey_frames_decode_pixel_exactly() {
        let (w, h) = (64, 32);
        let src = blocks(w, h);
        let jpeg = encode(&src, w, h, ExtendedColorType::L8);
        let mut out = Vec::new();
        assert_eq!(
            decode_mjpeg(&jpeg, true, Some((w, h)), &mut out),
            Ok((w, h))
        );
        assert!(out == src, "grey decodes exactly");
        // A colour JPEG of a grey scene gives the same values in every channel.
        let rgb: Vec<u8> = src.iter().flat_map(|&v| [v, v, v]).collect();
        let jpeg = encode(&rgb, w, h, ExtendedColorType::Rgb8);
        decode_mjpeg(&jpeg, false, None, &mut out).unwrap();
        assert!(out == rgb, "grey RGB decodes exactly");
        decode_mjpeg(&jpeg, true, None, &mut out).unwrap();
        assert!(out == src, "and its luma too");
    }

    /// JFIF (full-range BT.601) RGB → YCbCr → RGB, each step rounded to 8 bits: what a flat
    /// colour becomes in any JPEG, independent of the decoder.
    fn jfif_round_trip(rgb: [u8; 3]) -> [u8; 3] {
        let [r, g, b] = rgb.map(f64::from);
        let q = |v: f64| (v + 0.5).floor().clamp(0.0, 255.0);
        let y = q(0.299 * r + 0.587 * g + 0.114 * b);
        let cb = q(128.0 - 0.168736 * r - 0.331264 * g + 0.5 * b) - 128.0;
        let cr = q(128.0 + 0.5 * r - 0.418688 * g - 0.081312 * b) - 128.0;
        [
            y + 1.402 * cr,
            y - 0.344136 * cb - 0.714136 * cr,
            y + 1.772 * cb,
        ]
        .map(|v| q(v) as u8)
    }

    #[test]
    fn flat_colour_frames_decode_pixel_exactly() {
        let (w, h) = (48, 32);
        let colours = [
            [255u8, 0, 0],
            [0, 255, 0],
            [0, 0, 255],
            [255, 0, 255],
            [200, 100, 50],
            [10, 250, 10],
            [128, 64, 192],
            [16, 32, 64],
        ];
        for colour in colours {
            let rgb: Vec<u8> = (0..w * h).flat_map(|_| colour).collect();
            let jpeg = encode(&rgb, w, h, ExtendedColorType::Rgb8);
            let mut out = Vec::new();
            decode_mjpeg(&jpeg, false, Some((w, h)), &mut out).unwrap();
            let expected = jfif_round_trip(colour);
            let wrong = out.chunks_exact(3).position(|p| p != expected);
            assert_eq!(wrong, None, "{colour:?} should decode as {expected:?}");
        }
    }

    #[test]
    fn frames_without_huffman_tables_use_the_standard_ones() {
        let (w, h) = (64, 48);
        // A busy image, so that the AC tables are exercised too.
        let rgb: Vec<u8> = (0..w * h * 3).map(|i| ((i * 37) ^ (i / 7)) as u8).collect();
        let jpeg = encode(&rgb, w, h, ExtendedColorType::Rgb8);
        assert!(has_huffman_tables(&jpeg));
        let bare = strip_dht(&jpeg);
        assert!(!has_huffman_tables(&bare));
        assert!(bare.len() < jpeg.len());
        assert!(
            JpegDecoder::new(ZCursor::new(&bare[..])).decode().is_err(),
            "a plain decoder cannot read it"
        );
        let (mut a, mut b) = (Vec::new(), Vec::new());
        decode_mjpeg(&jpeg, false, None, &mut a).unwrap();
        decode_mjpeg(&bare, false, None, &mut b).unwrap();
        assert!(a == b, "identical to the decode with the tables present");
    }

    #[test]
    fn broken_and_resized_frames_are_errors() {
        let src = blocks(32, 16);
        let jpeg = encode(&src, 32, 16, ExtendedColorType::L8);
        let mut out = Vec::new();
        assert_eq!(
            decode_mjpeg(&jpeg, true, Some((640, 480)), &mut out),
            Err(ConvertError::JpegSize {
                width: 640,
                height: 480,
                got_width: 32,
                got_height: 16
            })
        );
        let e = decode_mjpeg(&[0xFF, 0xD8, 0xFF], true, None, &mut out).unwrap_err();
        assert!(matches!(e, ConvertError::Jpeg(_)), "{e}");
        assert!(decode_mjpeg(b"not a jpeg", false, None, &mut out).is_err());
    }
}
