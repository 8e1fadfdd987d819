//! Why a sequence (or one of its frames) cannot be corrected. Each refusal names the file,
//! field and value it is about; what a frame failed on is its `source()`.
use std::path::PathBuf;

use evshutter_rig::formats::FormatError;

use super::{MAX_IMAGE_PIXELS, MAX_VIDEO_FRAMES, MAX_WINDOW_EVENTS};
use crate::acquire::sequence_setup::SetupError;
use crate::correct::CorrectError;
use crate::image::io::ImageIoError;
use crate::image::ImageSizeError;

/// What the caller's `on_image` may fail with.
pub type BoxError = Box<dyn std::error::Error + Send + Sync>;

/// Why [`super::correct_sequence`] stopped.
#[derive(Debug, thiserror::Error)]
pub enum SequenceCorrectionError {
    /// The sequence or its events could not be read (the error names the file).
    #[error(transparent)]
    Read(#[from] FormatError),
    #[error("{}: this sequence has no frame camera (no [frame_sensor]): correct needs its RS frames", manifest.display())]
    NoFrameSensor { manifest: PathBuf },
    #[error("{}: frame_sensor.shutter is {shutter:?}, not \"rolling\": nothing to correct", manifest.display())]
    NotRolling {
        manifest: PathBuf,
        shutter: Option<String>,
    },
    #[error("{}: frame_sensor.readout_us is missing", manifest.display())]
    NoReadout { manifest: PathBuf },
    #[error("--video 0: a video needs at least one image (1 gives the middle row's time)")]
    EmptyVideo,
    #[error("--video {images}: at most {MAX_VIDEO_FRAMES} images per frame (each is a full image on disk)")]
    VideoTooLong { images: usize },
    #[error(
        "--video {images}: the readout is {readout_us} µs, so at most {} distinct t_ref (one per µs)",
        readout_us + 1
    )]
    VideoTooDense { images: usize, readout_us: i64 },
    #[error("{}: frame_sensor {width}x{height} is {pixels} pixels; correct handles at most {MAX_IMAGE_PIXELS}", manifest.display())]
    TooLarge {
        manifest: PathBuf,
        width: u32,
        height: u32,
        pixels: u64,
    },
    #[error(
        "{} fails its integrity checks (rerun with --salvage to correct it anyway):\n  {}",
        dir.display(),
        problems.join("\n  ")
    )]
    Integrity { dir: PathBuf, problems: Vec<String> },
    #[error("{}: {found} rows, but the complete sequence.toml records {expected} frames", frames_csv.display())]
    RowsMissing {
        frames_csv: PathBuf,
        found: u64,
        expected: u64,
    },
    #[error("{}: frame {frame_id}: {reason} ({count} bad frames; --skip-bad-frames skips them)", dir.display())]
    DroppedFrame {
        dir: PathBuf,
        frame_id: u64,
        reason: String,
        count: usize,
    },
    #[error("{}: no usable frame (frames.csv lists {rows} rows): nothing to correct", frames_csv.display())]
    NoUsableFrame { frames_csv: PathBuf, rows: usize },
    /// The corrector refused the options or the input (the error names the value).
    #[error(transparent)]
    Correct(#[from] CorrectError),
    /// The sequence's timing, alignment or event model (the error names the file or value).
    #[error(transparent)]
    Setup(#[from] SetupError),
    /// A frame that cannot be corrected, when frames are not skipped.
    #[error("frame {frame_id} ({file}) cannot be corrected (--skip-bad-frames skips such frames)")]
    BadFrame {
        frame_id: u64,
        file: String,
        #[source]
        source: Box<FrameError>,
    },
    #[error("frame {frame_id}: its window {lo} .. {hi} µs holds up to {events} events (index); correct reads at most {MAX_WINDOW_EVENTS} per frame")]
    TooManyEvents {
        frame_id: u64,
        lo: i64,
        hi: i64,
        events: u64,
    },
    #[error("{}: time runs backwards {count} times in frame {frame_id}'s window: the stream is corrupt (--salvage to go on)", events.display())]
    TimeRegressions {
        events: PathBuf,
        count: u64,
        frame_id: u64,
    },
    #[error("creating {}", path.display())]
    CreateDir {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A corrected image could not be written (the error names the file).
    #[error(transparent)]
    Save(#[from] ImageIoError),
    /// The caller's `on_image` failed.
    #[error(transparent)]
    OnImage(BoxError),
    #[error("writing {}", path.display())]
    WriteList {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// Why one frame cannot be corrected (skipped with `--skip-bad-frames`).
#[derive(Debug, thiserror::Error)]
pub enum FrameError {
    #[error("sim/: no blurry image of frame {frame_id}")]
    NoBlurry { frame_id: u64 },
    /// Its image could not be read (the error names the file).
    #[error(transparent)]
    Read(#[from] FormatError),
    #[error("no exposure window on the event clock")]
    NoWindow,
    /// Its pixels cannot be brought to linear light.
    #[error(transparent)]
    Pixels(#[from] ImageSizeError),
    /// Its window cannot give a row timing.
    #[error(transparent)]
    Timing(#[from] SetupError),
}
