//! Why a whole simulated sequence ([`super::pipeline`] from a scene, [`super::from_frames`]
//! from GS frames) could not be made. Both pipelines share it: they check the same settings and
//! feed the same two sinks (the sequence writer and the event simulator).
//!
//! Each variant names the setting, frame or time at fault. Errors of the parts below (renderer,
//! interpolation, event simulator, sequence files) are kept whole: as they are where the
//! pipeline adds nothing, as the `source()` of a variant that says where they happened. They
//! are boxed, so the error every call of a pipeline returns stays small (some are over 100
//! bytes: paths and field texts).
use std::path::PathBuf;

use evshutter_rig::formats::FormatError;

use super::events::EventSimError;
use super::strobe::StrobeError;

#[derive(Debug, thiserror::Error)]
pub enum SimSequenceError {
    #[error("frames = 0: nothing to simulate")]
    NoFrames,
    #[error("frame_rate_hz = {value}: must be positive")]
    FrameRate { value: f64 },
    #[error("t_refs is empty: name at least one ground-truth time")]
    NoTRefs,
    /// Without an event sensor of its own the events share the frame's grid, and EVT 3.0
    /// addresses at most 2048 pixels per side.
    #[error(
        "{source_name}: {width}×{height} frames are too large for an EVT 3.0 event sensor of the same grid (≤ 2048 per side)"
    )]
    FrameTooLarge {
        /// The scene or the folder of GS frames.
        source_name: String,
        width: u32,
        height: u32,
    },
    /// Event times start at 0: the earliest exposure, strobe edge or t_ref is before it.
    #[error("the first exposure starts at {first_us} µs: choose start_us ≥ {min_start_us}")]
    StartTooEarly { first_us: i64, min_start_us: i64 },
    #[error(
        "{timestamps}: the first frame is at {first_us} µs, but event times start at 0 (shift the timestamps)"
    )]
    NegativeFrameTime { timestamps: String, first_us: i64 },
    /// A rolling shutter reads frame k + 1 only after the last row of frame k.
    #[error(
        "readout_us = {readout_us} is longer than the {gap_us} µs between RS frames at {from_us} and {to_us} µs: a rolling shutter reads the next frame only after the last row of this one (lower the readout or the RS frame rate)"
    )]
    ReadoutOverlap {
        readout_us: i64,
        gap_us: i64,
        from_us: i64,
        to_us: i64,
    },
    #[error(transparent)]
    Strobe(#[from] StrobeError),
    #[error("creating {}", path.display())]
    Create {
        path: PathBuf,
        #[source]
        source: Box<FormatError>,
    },
    /// Writing the sequence's events or frames, or finishing it.
    #[error(transparent)]
    Write(Box<FormatError>),
    /// The event simulator refused its configuration or a luminance image.
    #[error(transparent)]
    Events(Box<EventSimError>),
    #[error("simulating events for frame {frame}")]
    FrameEvents {
        frame: usize,
        #[source]
        source: Box<EventSimError>,
    },
    #[error("simulating events up to the latent frame at {t_us} µs")]
    LatentEvents {
        t_us: i64,
        #[source]
        source: Box<EventSimError>,
    },
    /// Rendering a frame's sharp, blurry or GS images from the scene.
    #[error(transparent)]
    Render(Box<super::SimError>),
    /// Planning or interpolating the RS frames from the GS frames.
    #[error(transparent)]
    Interpolation(Box<super::interpolate::SimError>),
}

impl From<FormatError> for SimSequenceError {
    fn from(e: FormatError) -> Self {
        Self::Write(Box::new(e))
    }
}

impl From<EventSimError> for SimSequenceError {
    fn from(e: EventSimError) -> Self {
        Self::Events(Box::new(e))
    }
}

impl From<super::SimError> for SimSequenceError {
    fn from(e: super::SimError) -> Self {
        Self::Render(Box::new(e))
    }
}

impl From<super::interpolate::SimError> for SimSequenceError {
    fn from(e: super::interpolate::SimError) -> Self {
        Self::Interpolation(Box::new(e))
    }
}
