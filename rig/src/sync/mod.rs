//! Trigger sync: putting the GS camera's frames on the event clock.
//!
//! The GS camera's exposure-active strobe is wired into the event camera's trigger-in, so every
//! exposure leaves a start and an end edge on the event clock, while the GS camera reports each
//! frame with an id and a timestamp on its own clock. Sync turns the two into one exposure window
//! per frame, in integer µs on the event clock, and says how each window was obtained.
//!
//! The steps, one module each:
//! - [`clean_channel`] (`edges`): one trigger channel → exposure windows, with duplicates dropped
//!   and lost edges filled where the constant exposure length makes that unambiguous;
//! - `alignment`: a first frame↔window pairing by exposure index (frame ids vs. window grid);
//! - [`fit_clock`] (`clock_model`): the robust linear clock model
//!   `event_t ≈ offset + (1 + drift)·device_t`;
//! - [`match_frames`] / [`sync_frames`] (`matching`): every frame gets the window nearest the
//!   model's prediction, or the prediction itself when the line lost it; `unclaimed` then sorts
//!   the windows no frame took into dropped frames, glitches and windows outside the frames;
//! - [`fit_periodic`] (`periodic`): the check of a frame-less periodic trigger stream.
//!
//! Small helpers: `channel` (one channel's edges, checked), `frames` ([`FrameStamp`] and its
//! checks), `grid` (times → period numbers), `robust` (medians, MAD, line fit).
//!
//! Timestamps are integer µs (`i64`) in and out; f64 is used only inside the fits, on values made
//! relative to a reference sample.
mod alignment;
mod channel;
mod clock_model;
mod edges;
mod error;
mod frames;
mod grid;
mod matching;
mod periodic;
mod robust;
mod unclaimed;

#[cfg(test)]
mod scenarios;
#[cfg(test)]
mod synth;

pub use clock_model::{fit_clock, ClockFit, ClockModel, FitConfig};
pub use edges::{
    clean_channel, ChannelWindows, EdgeConfig, EdgeStats, ExposureWindow, WindowOrigin,
};
pub use error::SyncError;
pub use frames::FrameStamp;
pub use matching::{
    match_frames, sync_frames, FrameExposure, FrameSync, MatchConfig, SyncConfig, SyncSummary,
};
pub use periodic::{fit_periodic, PeriodicEdge, PeriodicFit, Polarity};
pub use unclaimed::DroppedFrame;
