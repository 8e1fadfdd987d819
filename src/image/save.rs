//! Writing an image in the format its file name asks for (`.png`, `.exr`, `.jpg`/`.jpeg`),
//! whole or not at all: the bytes go to a temporary name beside the target and are renamed over
//! it when complete, so a full disk or a kill never leaves a partial file under the final name.
use std::io::Write as _;
use std::path::{Path, PathBuf};

use evshutter_rig::device::PixelFormat;

use super::io::{to_rig_image, ImageIoError};
use super::{FloatImage, Transfer};

/// JPEG quality of saved images (high: a correction is a measurement, not a preview).
const JPEG_QUALITY: u8 = 95;

/// The file formats an output image may have, picked by extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImageFileKind {
    /// 16-bit PNG, codes encoded with the source's transfer.
    Png,
    /// 32-bit float OpenEXR, linear light.
    Exr,
    /// 8-bit baseline JPEG, codes encoded with the source's transfer (lossy).
    Jpeg,
}

impl ImageFileKind {
    /// The kind `path`'s extension names; any other extension is refused (writing PNG bytes
    /// under `x.exr` made files no EXR reader opens).
    pub fn of_path(path: &Path) -> Result<Self, ImageIoError> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("png") => Ok(Self::Png),
            Some("exr") => Ok(Self::Exr),
            Some("jpg" | "jpeg") => Ok(Self::Jpeg),
            other => Err(ImageIoError::Unsupported {
                path: path.display().to_string(),
                what: format!(
                    "extension {:?}: name the output .png (16-bit), .exr (float) or .jpg/.jpeg (8-bit)",
                    other.unwrap_or("")
                ),
            }),
        }
    }

    pub fn extension(self) -> &'static str {
        match self {
            Self::Png => "png",
            Self::Exr => "exr",
            Self::Jpeg => "jpg",
        }
    }
}

/// Encodes `img` as `kind`.
pub fn encode(
    img: &FloatImage,
    kind: ImageFileKind,
    transfer: Transfer,
    path: &Path,
) -> Result<Vec<u8>, ImageIoError> {
    let grey = img.channels() == 1;
    let write_err = |error: String| ImageIoError::Write {
        path: path.display().to_string(),
        error,
    };
    match kind {
        ImageFileKind::Png | ImageFileKind::Exr => {
            let format = match (kind, grey) {
                (ImageFileKind::Png, true) => PixelFormat::Mono16,
                (ImageFileKind::Png, false) => PixelFormat::Rgb16,
                (_, true) => PixelFormat::Mono32f,
                (_, false) => PixelFormat::Rgb32f,
            };
            let rig = to_rig_image(img, format, transfer);
            evshutter_rig::sequence::encode_image(
                rig.view(),
                evshutter_rig::sequence::PngCompression::Fast,
            )
            .map_err(|e| write_err(e.to_string()))
        }
        ImageFileKind::Jpeg => {
            let (w, h, _) = img.dims();
            let (w16, h16) = (
                u16::try_from(w).map_err(|_| write_err(format!("width {w} > 65535 for JPEG")))?,
                u16::try_from(h).map_err(|_| write_err(format!("height {h} > 65535 for JPEG")))?,
            );
            let format = if grey {
                PixelFormat::Mono8
            } else {
                PixelFormat::Rgb8
            };
            let rig = to_rig_image(img, format, transfer);
            let colour = if grey {
                jpeg_encoder::ColorType::Luma
            } else {
                jpeg_encoder::ColorType::Rgb
            };
            let mut out = Vec::new();
            jpeg_encoder::Encoder::new(&mut out, JPEG_QUALITY)
                .encode(rig.bytes(), w16, h16, colour)
                .map_err(|e| write_err(e.to_string()))?;
            Ok(out)
        }
    }
}

/// Writes `img` to `path` in the format its extension names, through a temporary file renamed
/// over `path` once every byte is written.
pub fn save(path: &Path, img: &FloatImage, transfer: Transfer) -> Result<(), ImageIoError> {
    let kind = ImageFileKind::of_path(path)?;
    let bytes = encode(img, kind, transfer, path)?;
    write_whole(path, &bytes).map_err(|e| ImageIoError::Write {
        path: path.display().to_string(),
        error: e.to_string(),
    })
}

/// `.NAME.partial-PID` beside `path`: hidden, and never a name an output has.
pub fn temporary_name(path: &Path) -> PathBuf {
    let name = path.file_name().unwrap_or_default().to_string_lossy();
    path.with_file_name(format!(".{name}.partial-{}", std::process::id()))
}

/// Writes `bytes` to a temporary name and renames it to `path`; on any error the temporary
/// file is removed and `path` is untouched.
pub fn write_whole(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = temporary_name(path);
    let result = std::fs::File::create(&tmp)
        .and_then(|mut f| f.write_all(bytes).and_then(|()| f.flush()))
        .and_then(|()| std::fs::rename(&tmp, path));
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_extension_picks_the_format_and_others_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let img =
            FloatImage::from_vec(4, 2, 3, (0..24).map(|i| i as f32 / 24.0).collect()).unwrap();
        for (name, magic) in [
            ("a.png", &b"\x89PNG"[..]),
            ("a.exr", &[0x76, 0x2f, 0x31, 0x01][..]),
            ("a.JPG", &[0xff, 0xd8][..]),
            ("a.jpeg", &[0xff, 0xd8][..]),
        ] {
            let p = dir.path().join(name);
            save(&p, &img, Transfer::Linear).unwrap();
            let bytes = std::fs::read(&p).unwrap();
            assert!(bytes.starts_with(magic), "{name}: {:?}", &bytes[..4]);
        }
        let e = save(&dir.path().join("a.tif"), &img, Transfer::Linear).unwrap_err();
        assert!(e.to_string().contains("\"tif\""), "{e}");
        assert!(!dir.path().join("a.tif").exists());
        let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().flatten().collect();
        assert_eq!(names.len(), 4, "no temporary file left behind");
    }
}
