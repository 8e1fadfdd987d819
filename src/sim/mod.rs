//! The simulation layer: the RS-ERGB-style simulator's exact scene renderer, the simulated-sequence
//! files, the event simulator and dense optical flow. It depends on the foundation only
//! ([`crate::image`], [`crate::timing`], [`crate::synthetic`]).
//!
//! A [`Scene`] is a textured background under a camera motion (a homography path: translation,
//! rotation, zoom, perspective tilt, each with a constant-velocity, accelerating, oscillating or
//! jerky profile), independently moving objects occluding each other by depth, and an optional
//! global illumination change. From it [`render`] gives, exactly rather than by interpolating
//! frames:
//! - the latent image at any time (GS frames, [`render_gs`], and luminance for the event
//!   simulator, [`render_luma`]);
//! - the rolling-shutter image of a [`RowTiming`](crate::timing::RowTiming), each row at its own
//!   time ([`render_rs`]);
//! - motion blur, each row averaged over its exposure window with adaptive time sub-sampling
//!   (content moves ≤ 0.5 px between samples: the paper's Eq. 1 without interpolation error).
//!
//! Readout and exposure are independent, so one scene gives sharp RS inputs, blurry RS inputs
//! and GS ground truth at any reference time. Scenes come from a TOML spec ([`spec`]) or by name
//! ([`builtin`]); [`output`] writes and reads simulated sequences (`docs/format.md` §9);
//! [`events`] turns luminance frames into an event camera's output (ESIM-style);
//! [`interpolate`] makes RS, blurry RS and GS ground truth from real GS frames, and
//! [`from_frames`] a whole simulated sequence (with events) from them; [`flow`] is the dense
//! optical flow (coarse-to-fine DIS) that interpolation rests on.
pub mod builtin;
pub mod events;
pub mod flow;
pub mod frame_timing;
pub mod from_frames;
pub mod interpolate;
mod motion;
pub mod output;
mod param;
pub mod pipeline;
pub mod render;
mod scene;
mod sequence_error;
mod shape;
pub mod spec;
pub mod strobe;
pub mod texture;

/// The workspace's one homography type (the calibration crate's), re-exported for scenes.
pub use evshutter_calibration::Homography;
pub use motion::{MotionPath, TILT_LIMIT, ZOOM_LIMIT_LOG2};
pub use param::{fold, splitmix64, Param, Profile};
pub use render::{render, render_gs, render_luma, render_rs, RenderStats, View};
pub use scene::{Illumination, Layer, Object, Region, Scene, Schedule, EV_LIMIT};
pub use sequence_error::SimSequenceError;
pub use shape::Shape;
pub use spec::SpecError;
pub use strobe::StrobeError;
pub use texture::Texture;

/// Why a render could not be made.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("the row timing has {timing} rows but the image {image}")]
    TimingHeight { timing: u32, image: usize },
    #[error("view: {0}")]
    View(String),
}
