//! [`GsSequence`]: global-shutter frames with their times, in memory or loaded on demand from
//! a folder.
use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::timestamps::{read_timestamps, TimeUnit, TimestampsError};
use crate::image::io::{load, ImageIoError};
use crate::image::{FloatImage, Transfer};

/// Why a sequence cannot be built or a frame cannot be read; every variant names the
/// folder, file or frame.
#[derive(Debug, thiserror::Error)]
pub enum SequenceError {
    #[error("{path}: cannot list folder: {error}")]
    Folder { path: String, error: String },
    #[error("{path}: no frame images (.png, .jpg, .jpeg, .exr)")]
    NoFrames { path: String },
    #[error("{frames_path}: {frames} frame images but {times_path} holds {times} times")]
    CountMismatch {
        frames_path: String,
        frames: usize,
        times_path: String,
        times: usize,
    },
    #[error(transparent)]
    Timestamps(#[from] TimestampsError),
    #[error(transparent)]
    Image(#[from] ImageIoError),
    #[error("{what}: {got} but the sequence is {expected} (width x height x channels)")]
    Size {
        what: String,
        got: String,
        expected: String,
    },
    #[error("frame {index} at {t_us} µs does not come after the previous frame at {previous} µs")]
    NotIncreasing {
        index: usize,
        t_us: i64,
        previous: i64,
    },
    #[error("{what}: sample ({x}, {y}) channel {channel} is {value}")]
    NonFinite {
        what: String,
        x: usize,
        y: usize,
        channel: usize,
        value: f32,
    },
    #[error("an empty sequence")]
    Empty,
}

#[derive(Clone, Debug)]
enum Source {
    Memory(Arc<FloatImage>),
    File(PathBuf),
}

/// One frame: its mid-exposure time and where its pixels are.
#[derive(Clone, Debug)]
pub struct GsFrame {
    pub t_us: i64,
    source: Source,
}

/// Frames from a folder: what to read and how.
#[derive(Clone, Debug)]
pub struct FolderOptions {
    /// The timestamps file (default `<folder>/timestamps.txt`); see
    /// [`timestamps`](super::timestamps) for the format.
    pub timestamps: Option<PathBuf>,
    pub unit: TimeUnit,
    /// Encoding of PNG/JPEG codes (EXR is linear).
    pub transfer: Transfer,
}

impl FolderOptions {
    /// The timestamps file of the frames in `dir`: the one given, else `dir/timestamps.txt`
    /// (one place, so what a simulation records as its source is the file it read).
    pub fn timestamps_file(&self, dir: &Path) -> PathBuf {
        self.timestamps
            .clone()
            .unwrap_or_else(|| dir.join("timestamps.txt"))
    }
}

impl Default for FolderOptions {
    fn default() -> Self {
        Self {
            timestamps: None,
            unit: TimeUnit::Auto,
            transfer: Transfer::Srgb,
        }
    }
}

/// Global-shutter frames at strictly increasing times, all the same size, linear light.
///
/// A folder sequence keeps only paths and loads a frame when asked, so a long recording
/// costs no memory until the simulator reaches it.
#[derive(Clone, Debug)]
pub struct GsSequence {
    frames: Vec<GsFrame>,
    width: usize,
    height: usize,
    channels: usize,
    transfer: Transfer,
}

fn dims_text(w: usize, h: usize, c: usize) -> String {
    format!("{w}x{h}x{c}")
}

impl GsSequence {
    /// From images in memory: `(t_us, image)` in time order.
    pub fn from_images(frames: Vec<(i64, FloatImage)>) -> Result<Self, SequenceError> {
        let (w, h, c) = frames.first().ok_or(SequenceError::Empty)?.1.dims();
        let mut out = Vec::with_capacity(frames.len());
        for (index, (t_us, img)) in frames.into_iter().enumerate() {
            let what = || format!("frame {index} at {t_us} µs");
            if img.dims() != (w, h, c) {
                let (gw, gh, gc) = img.dims();
                return Err(SequenceError::Size {
                    what: what(),
                    got: dims_text(gw, gh, gc),
                    expected: dims_text(w, h, c),
                });
            }
            check_finite(&img, what)?;
            if let Some(prev) = out.last().map(|f: &GsFrame| f.t_us) {
                if t_us <= prev {
                    return Err(SequenceError::NotIncreasing {
                        index,
                        t_us,
                        previous: prev,
                    });
                }
            }
            out.push(GsFrame {
                t_us,
                source: Source::Memory(Arc::new(img)),
            });
        }
        Ok(Self {
            frames: out,
            width: w,
            height: h,
            channels: c,
            transfer: Transfer::Linear,
        })
    }

    /// A folder of frame images (`.png`, `.jpg`, `.jpeg`, `.exr`, sorted by name with digit
    /// runs compared as numbers, so `frame_2` < `frame_10`) and a timestamps file with one
    /// time per frame. Sizes are checked now from the image headers (PNG/JPEG) and again when
    /// a frame is loaded.
    pub fn load_folder(dir: &Path, options: &FolderOptions) -> Result<Self, SequenceError> {
        let folder_err = |e: std::io::Error| SequenceError::Folder {
            path: dir.display().to_string(),
            error: e.to_string(),
        };
        let mut paths: Vec<PathBuf> = Vec::new();
        for entry in std::fs::read_dir(dir).map_err(folder_err)? {
            let path = entry.map_err(folder_err)?.path();
            let is_frame = path.is_file()
                && path.extension().and_then(|e| e.to_str()).is_some_and(|e| {
                    ["png", "jpg", "jpeg", "exr"]
                        .iter()
                        .any(|k| e.eq_ignore_ascii_case(k))
                });
            if is_frame {
                paths.push(path);
            }
        }
        if paths.is_empty() {
            return Err(SequenceError::NoFrames {
                path: dir.display().to_string(),
            });
        }
        paths.sort_by(|a, b| natural_cmp(&a.to_string_lossy(), &b.to_string_lossy()));
        let ts_path = options.timestamps_file(dir);
        let times = read_timestamps(&ts_path, options.unit)?;
        if times.len() != paths.len() {
            return Err(SequenceError::CountMismatch {
                frames_path: dir.display().to_string(),
                frames: paths.len(),
                times_path: ts_path.display().to_string(),
                times: times.len(),
            });
        }
        // Size from the first frame (decoded, so EXR works too), then headers of the rest.
        let first = load(&paths[0], options.transfer)?;
        let (w, h, c) = first.dims();
        for p in &paths[1..] {
            if let Some((gw, gh, gc)) = header_dims(p) {
                if (gw, gh, gc) != (w, h, c) {
                    return Err(SequenceError::Size {
                        what: p.display().to_string(),
                        got: dims_text(gw, gh, gc),
                        expected: dims_text(w, h, c),
                    });
                }
            }
        }
        let frames = times
            .into_iter()
            .zip(paths)
            .map(|(t_us, p)| GsFrame {
                t_us,
                source: Source::File(p),
            })
            .collect();
        Ok(Self {
            frames,
            width: w,
            height: h,
            channels: c,
            transfer: options.transfer,
        })
    }

    pub fn len(&self) -> usize {
        self.frames.len()
    }
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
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
    /// Frame times, µs.
    pub fn times(&self) -> impl ExactSizeIterator<Item = i64> + '_ {
        self.frames.iter().map(|f| f.t_us)
    }
    pub fn time(&self, index: usize) -> i64 {
        self.frames[index].t_us
    }

    /// The pixels of frame `index` (loaded from its file if needed; checked for size and
    /// finite values).
    pub fn frame(&self, index: usize) -> Result<Arc<FloatImage>, SequenceError> {
        match &self.frames[index].source {
            Source::Memory(img) => Ok(Arc::clone(img)),
            Source::File(path) => {
                let img = load(path, self.transfer)?;
                if img.dims() != (self.width, self.height, self.channels) {
                    let (gw, gh, gc) = img.dims();
                    return Err(SequenceError::Size {
                        what: path.display().to_string(),
                        got: dims_text(gw, gh, gc),
                        expected: dims_text(self.width, self.height, self.channels),
                    });
                }
                check_finite(&img, || path.display().to_string())?;
                Ok(Arc::new(img))
            }
        }
    }
}

fn check_finite(img: &FloatImage, what: impl Fn() -> String) -> Result<(), SequenceError> {
    match img.first_non_finite() {
        Some((x, y, channel, value)) => Err(SequenceError::NonFinite {
            what: what(),
            x,
            y,
            channel,
            value,
        }),
        None => Ok(()),
    }
}

/// Width, height and channel count (1 grey, 3 colour; alpha ignored as [`load`] does) from a
/// PNG/JPEG header; `None` for formats whose header we do not read (EXR).
fn header_dims(path: &Path) -> Option<(usize, usize, usize)> {
    use image::ImageDecoder;
    let is_exr = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("exr"));
    if is_exr {
        return None;
    }
    let decoder = image::ImageReader::open(path)
        .ok()?
        .with_guessed_format()
        .ok()?
        .into_decoder()
        .ok()?;
    let (w, h) = decoder.dimensions();
    let c = if decoder.color_type().has_color() {
        3
    } else {
        1
    };
    Some((w as usize, h as usize, c))
}

/// Orders names with digit runs compared by value (`f2` < `f10`), then as plain text.
fn natural_cmp(a: &str, b: &str) -> std::cmp::Ordering {
    use std::cmp::Ordering;
    let (mut x, mut y) = (a.as_bytes(), b.as_bytes());
    loop {
        match (x.first(), y.first()) {
            (None, None) => return a.cmp(b),
            (None, _) => return Ordering::Less,
            (_, None) => return Ordering::Greater,
            (Some(p), Some(q)) if p.is_ascii_digit() && q.is_ascii_digit() => {
                let nx = x.iter().take_while(|c| c.is_ascii_digit()).count();
                let ny = y.iter().take_while(|c| c.is_ascii_digit()).count();
                let (dx, dy) = (&x[..nx], &y[..ny]);
                let tx = &dx[dx.iter().take_while(|&&c| c == b'0').count()..];
                let ty = &dy[dy.iter().take_while(|&&c| c == b'0').count()..];
                let ord = tx.len().cmp(&ty.len()).then(tx.cmp(ty));
                if ord != Ordering::Equal {
                    return ord;
                }
                x = &x[nx..];
                y = &y[ny..];
            }
            (Some(p), Some(q)) => {
                if p != q {
                    return p.cmp(q);
                }
                x = &x[1..];
                y = &y[1..];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::io::save_png;

    #[test]
    fn natural_order() {
        let mut v = vec!["f10.png", "f2.png", "f1.png", "f02.png", "g.png"];
        v.sort_by(|a, b| natural_cmp(a, b));
        assert_eq!(v, vec!["f1.png", "f02.png", "f2.png", "f10.png", "g.png"]);
    }

    #[test]
    fn in_memory_checks() {
        let a = FloatImage::zeros(4, 3, 1).unwrap();
        let b = FloatImage::zeros(4, 2, 1).unwrap();
        let e = GsSequence::from_images(vec![(0, a.clone()), (10, b)]).unwrap_err();
        assert!(e.to_string().contains("frame 1 at 10 µs: 4x2x1"), "{e}");
        let e = GsSequence::from_images(vec![(5, a.clone()), (5, a.clone())]).unwrap_err();
        assert!(
            matches!(e, SequenceError::NotIncreasing { index: 1, .. }),
            "{e}"
        );
        let mut nan = a.clone();
        nan.pixel_mut(2, 1)[0] = f32::NAN;
        let e = GsSequence::from_images(vec![(0, nan)]).unwrap_err();
        assert!(e.to_string().contains("(2, 1)"), "{e}");
        let s = GsSequence::from_images(vec![(0, a.clone()), (7, a)]).unwrap();
        assert_eq!(s.times().collect::<Vec<_>>(), vec![0, 7]);
        assert_eq!(s.frame(1).unwrap().dims(), (4, 3, 1));
    }

    #[test]
    fn folder_loading_and_errors() {
        let dir = tempfile::tempdir().unwrap();
        let img = FloatImage::from_fn(6, 4, 3, |x, y, p| {
            p.copy_from_slice(&[x as f32 / 6.0, y as f32 / 4.0, 0.5]);
        })
        .unwrap();
        for i in [2, 10, 1] {
            save_png(
                &dir.path().join(format!("frame_{i}.png")),
                &img,
                16,
                Transfer::Srgb,
            )
            .unwrap();
        }
        std::fs::write(dir.path().join("notes.txt"), "not a frame").unwrap();
        let opts = FolderOptions::default();
        // No timestamps yet.
        let e = GsSequence::load_folder(dir.path(), &opts)
            .unwrap_err()
            .to_string();
        assert!(e.contains("timestamps.txt"), "{e}");
        std::fs::write(dir.path().join("timestamps.txt"), "0.0\n0.00625\n").unwrap();
        let e = GsSequence::load_folder(dir.path(), &opts)
            .unwrap_err()
            .to_string();
        assert!(e.contains("3 frame images") && e.contains("2 times"), "{e}");
        std::fs::write(dir.path().join("timestamps.txt"), "0.0\n0.00625\n0.0125\n").unwrap();
        let s = GsSequence::load_folder(dir.path(), &opts).unwrap();
        assert_eq!(s.times().collect::<Vec<_>>(), vec![0, 6250, 12500]);
        assert_eq!((s.width(), s.height(), s.channels()), (6, 4, 3));
        let f = s.frame(2).unwrap();
        assert!((f.pixel(3, 2)[0] - 0.5).abs() < 1e-3);
        // A frame of the wrong size is named.
        let small = FloatImage::zeros(5, 4, 3).unwrap();
        save_png(&dir.path().join("frame_10.png"), &small, 8, Transfer::Srgb).unwrap();
        let e = GsSequence::load_folder(dir.path(), &opts)
            .unwrap_err()
            .to_string();
        assert!(e.contains("frame_10.png") && e.contains("5x4x3"), "{e}");
        let e = GsSequence::load_folder(&dir.path().join("missing"), &opts).unwrap_err();
        assert!(e.to_string().contains("missing"), "{e}");
    }
}
