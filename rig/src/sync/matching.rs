//! Giving every frame of the GS camera its exposure window on the event clock.
//!
//! Three steps, each in its own module: index alignment pairs most frames with windows
//! (`alignment`), a robust fit turns those pairs into a clock model
//! (`clock_model`), and this module then matches each frame to the window whose start is
//! nearest the model's prediction. Matching by the model, not by the index pairing, is what makes
//! the result independent of the pairing's few mistakes; frames whose window is missing get the
//! predicted one, flagged, so that every frame has a window and the caller can tell which ones
//! the line did not confirm.
use crate::events::TriggerEvent;

use super::alignment::bootstrap_pairs;
use super::clock_model::{fit_clock, ClockFit, ClockModel, FitConfig};
use super::edges::{
    clean_channel, ChannelWindows, EdgeConfig, EdgeStats, ExposureWindow, WindowOrigin,
};
use super::frames::{validate_frames, FrameStamp};
use super::robust::rms_and_max;
use super::unclaimed::{place_unclaimed, DroppedFrame};
use super::SyncError;

/// How frames are matched to windows.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MatchConfig {
    /// Outlier rejection in the clock fit.
    pub fit: FitConfig,
    /// Coarse `event_t − device_t`, µs (e.g. from host arrival times), used only to choose among
    /// frame↔window alignments that the data cannot tell apart.
    pub offset_hint_us: Option<i64>,
    /// A frame takes the nearest window only if its start is within this of the model's
    /// prediction, µs; default a quarter of the event-clock frame period.
    pub match_tolerance_us: Option<i64>,
}

/// Edge cleaning and matching settings together, for [`sync_frames`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SyncConfig {
    /// How to read the strobe line.
    pub edges: EdgeConfig,
    /// How to match frames to windows.
    pub matching: MatchConfig,
}

/// A frame with its exposure on the event clock.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameExposure {
    /// The frame id.
    pub frame_id: u64,
    /// The frame's device time, µs.
    pub device_t: i64,
    /// Its exposure window on the event clock; `window.origin` says how it was obtained.
    pub window: ExposureWindow,
    /// Window start minus the clock model's prediction, µs; `None` when the window is itself the
    /// prediction.
    pub residual_us: Option<f64>,
    /// The residual is beyond the clock fit's rejection threshold (a jittered edge, or a window
    /// that is not this frame's).
    pub outlier: bool,
}

/// Counts over one sync run.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SyncSummary {
    /// Frames given.
    pub frames: usize,
    /// Windows found on the line.
    pub windows: usize,
    /// Frames whose window came from the line (measured or with one edge filled).
    pub matched: usize,
    /// Frames whose window has both edges measured.
    pub measured: usize,
    /// Frames whose window has one edge filled.
    pub filled: usize,
    /// Frames whose window was predicted from the clock model.
    pub predicted: usize,
    /// Predicted frames lying outside the span of the windows (the event recording did not cover
    /// them, as opposed to edges lost inside it).
    pub predicted_outside: usize,
    /// Frame ids missing between received frames.
    pub dropped_frames: usize,
    /// Dropped frames whose exposure window the line did record.
    pub dropped_with_window: usize,
    /// Windows inside the frames' span that belong to no frame and no dropped id (glitch pulses).
    pub spurious_windows: usize,
    /// Windows before the first or after the last frame.
    pub windows_outside_frames: usize,
    /// Duplicate edges dropped by edge cleaning.
    pub duplicate_edges: usize,
    /// Edges filled by edge cleaning.
    pub filled_edges: usize,
    /// Edges left unpaired by edge cleaning.
    pub unpaired_edges: usize,
    /// Matched frames whose residual is beyond the fit threshold.
    pub outliers: usize,
    /// RMS residual over matched frames, µs.
    pub rms_residual_us: f64,
    /// Largest residual magnitude over matched frames, µs.
    pub max_abs_residual_us: f64,
}

/// The full result of syncing frames to a strobe channel.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameSync {
    /// Every input frame, in input order, with its window.
    pub frames: Vec<FrameExposure>,
    /// Ids missing between received frames.
    pub dropped: Vec<DroppedFrame>,
    /// Windows claimed by no frame and no dropped id.
    pub unclaimed: Vec<ExposureWindow>,
    /// The clock model and its fit quality.
    pub clock: ClockFit,
    /// What edge cleaning did.
    pub edges: EdgeStats,
    /// Counts.
    pub summary: SyncSummary,
}

/// Clean the strobe `channel` of `triggers` and match `frames` to its windows.
pub fn sync_frames(
    triggers: &[TriggerEvent],
    channel: u8,
    frames: &[FrameStamp],
    config: &SyncConfig,
) -> Result<FrameSync, SyncError> {
    validate_frames(frames)?;
    let windows = clean_channel(triggers, channel, &config.edges)?;
    match_frames(frames, &windows, &config.matching)
}

/// Match `frames` (strictly increasing ids and device times) to cleaned windows.
pub fn match_frames(
    frames: &[FrameStamp],
    windows: &ChannelWindows,
    config: &MatchConfig,
) -> Result<FrameSync, SyncError> {
    validate_frames(frames)?;
    if let Some(tol) = config.match_tolerance_us {
        if tol < 0 {
            return Err(SyncError::config("match_tolerance_us", tol, "must be ≥ 0"));
        }
    }
    let mut sorted = windows.windows.clone();
    sorted.sort_by_key(|w| w.start);
    let exposure = windows.stats.expected_exposure_us;

    let boot = bootstrap_pairs(frames, &sorted, config.offset_hint_us)?;
    let samples: Vec<(i64, i64)> = boot
        .pairs
        .iter()
        .filter(|&&(_, j)| sorted[j].origin.start_measured())
        .map(|&(i, j)| (frames[i].device_t, sorted[j].start))
        .collect();
    let clock = fit_clock(&samples, &config.fit)?;
    let model = clock.model;
    let tolerance = config
        .match_tolerance_us
        .unwrap_or((boot.event_period_us / 4.0).floor() as i64);

    let starts: Vec<i64> = sorted.iter().map(|w| w.start).collect();
    let (window_of, claimed) = claim_nearest(frames, &starts, &model, tolerance);

    let first_start = starts.first().copied().unwrap_or(0);
    let last_start = starts.last().copied().unwrap_or(0);
    let mut summary = SyncSummary {
        frames: frames.len(),
        windows: sorted.len(),
        duplicate_edges: windows.stats.duplicates(),
        filled_edges: windows.stats.filled(),
        unpaired_edges: windows.stats.unpaired(),
        ..SyncSummary::default()
    };
    let mut out = Vec::with_capacity(frames.len());
    for (i, f) in frames.iter().enumerate() {
        let exposure_of = match window_of[i] {
            Some(j) => {
                let w = sorted[j];
                let r = model.residual_us(f.device_t, w.start);
                let outlier = r.abs() > clock.threshold_us;
                summary.matched += 1;
                summary.outliers += usize::from(outlier);
                if w.origin.is_filled() {
                    summary.filled += 1;
                } else {
                    summary.measured += 1;
                }
                FrameExposure {
                    frame_id: f.id,
                    device_t: f.device_t,
                    window: w,
                    residual_us: Some(r),
                    outlier,
                }
            }
            None => {
                let start = model.predict_us(f.device_t);
                summary.predicted += 1;
                if start < first_start || start > last_start {
                    summary.predicted_outside += 1;
                }
                FrameExposure {
                    frame_id: f.id,
                    device_t: f.device_t,
                    window: ExposureWindow {
                        start,
                        end: start + exposure,
                        origin: WindowOrigin::Predicted,
                    },
                    residual_us: None,
                    outlier: false,
                }
            }
        };
        out.push(exposure_of);
    }
    let (rms, max) = rms_and_max(out.iter().filter_map(|e| e.residual_us));
    summary.rms_residual_us = rms;
    summary.max_abs_residual_us = max;

    let unclaimed: Vec<ExposureWindow> = sorted
        .iter()
        .zip(&claimed)
        .filter(|(_, &c)| !c)
        .map(|(w, _)| *w)
        .collect();
    let placed = place_unclaimed(frames, &model, unclaimed);
    summary.dropped_frames = placed.dropped.len();
    summary.dropped_with_window = placed.dropped.iter().filter(|d| d.window.is_some()).count();
    summary.windows_outside_frames = placed.outside;
    summary.spurious_windows = placed.left.len() - placed.outside;

    Ok(FrameSync {
        frames: out,
        dropped: placed.dropped,
        unclaimed: placed.left,
        clock,
        edges: windows.stats,
        summary,
    })
}

/// Each frame proposes the window whose start is nearest its predicted start, within
/// `tolerance`; a window proposed twice goes to the closer frame, and the other frame is left
/// without one (it gets the prediction) rather than taking a second-best window that is likely
/// not its own. Returns each frame's window and which windows were claimed.
fn claim_nearest(
    frames: &[FrameStamp],
    starts: &[i64],
    model: &ClockModel,
    tolerance: i64,
) -> (Vec<Option<usize>>, Vec<bool>) {
    let mut claim: Vec<Option<(usize, i64)>> = vec![None; starts.len()];
    for (i, f) in frames.iter().enumerate() {
        let predicted = model.predict_us(f.device_t);
        if let Some(j) = nearest(starts, predicted) {
            let dist = (starts[j] - predicted).abs();
            if dist <= tolerance && claim[j].is_none_or(|(_, d)| dist < d) {
                claim[j] = Some((i, dist));
            }
        }
    }
    let mut window_of = vec![None; frames.len()];
    for (j, c) in claim.iter().enumerate() {
        if let Some((i, _)) = c {
            window_of[*i] = Some(j);
        }
    }
    (window_of, claim.iter().map(Option::is_some).collect())
}

/// Index of the sorted value nearest `t` (the earlier one on a tie).
fn nearest(sorted: &[i64], t: i64) -> Option<usize> {
    let pos = sorted.partition_point(|&s| s < t);
    match (pos.checked_sub(1), (pos < sorted.len()).then_some(pos)) {
        (Some(a), Some(b)) => Some(if t - sorted[a] <= sorted[b] - t { a } else { b }),
        (a, b) => a.or(b),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_picks_closest() {
        let s = [10, 20, 40];
        assert_eq!(nearest(&s, 0), Some(0));
        assert_eq!(nearest(&s, 15), Some(0));
        assert_eq!(nearest(&s, 16), Some(1));
        assert_eq!(nearest(&s, 31), Some(2));
        assert_eq!(nearest(&s, 99), Some(2));
        assert_eq!(nearest(&[], 5), None);
    }
}
