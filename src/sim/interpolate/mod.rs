//! RS simulation from real GS sequences (the paper's RS-ERGB simulator, Sec. 4): a folder of
//! GS frames + timestamps in; sharp RS, blurry RS and GS ground truth at any t_ref out.
//!
//! 1. Dense optical flow both ways for each consecutive pair ([`crate::sim::flow`]).
//! 2. Steps per pair N ([`Interpolation`]): adaptive, N = ⌈max displacement / max_px⌉ so the
//!    latent frames are ≤ 1 px apart (vid2e), or a fixed factor for comparison.
//! 3. Latent frames at `i/N` by flow-based interpolation with visibility blending
//!    ([`PairMotion::synthesize_rows`]); the latent video is piecewise-linear in time between
//!    them ([`schedule`]).
//! 4. Eq. 1 per row: RS row y is the time average of the latent video over its exposure
//!    window `[s_y, s_y + T)` (exact hat-function weights); the sharp RS samples each row at
//!    exactly t_y; GS ground truth samples every row at t_ref ([`simulate`]).
mod motion;
pub mod schedule;
mod sequence;
pub mod simulate;
pub mod timestamps;

pub use motion::PairMotion;
pub use schedule::Interpolation;
pub use sequence::{FolderOptions, GsFrame, GsSequence, SequenceError};
pub use simulate::{
    plan_rs_frames, simulate_rs_from_gs, simulate_rs_streaming, simulate_rs_sweep, PairStats,
    RefTime, RsFrames, RsSimSettings, SimError, SimStats, SimulatedRs, Simulation, SweepItem,
};
pub use timestamps::{read_timestamps, TimeUnit, TimestampsError};

#[cfg(test)]
mod tests;
