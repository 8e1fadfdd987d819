//! After the recording: trigger sync puts every frame on the event clock (the strobe edges are
//! all known only then), and periodic trigger lines are checked. Edges the line lost become
//! loss records; the windows go into `frames.csv` with `update_exposures`.
use std::collections::BTreeSet;

use evshutter_rig::events::TriggerEvent;
use evshutter_rig::sequence::{FrameRecord, LossRecord, Manifest};
use evshutter_rig::sync::{
    fit_periodic, sync_frames, EdgeConfig, ExposureWindow, FrameSync, PeriodicFit, Polarity,
    SyncConfig,
};
use serde::Serialize;

use super::losses::{loss, EDGE_MISSING, EXPOSURE_PREDICTED, FRAME_GAP};

/// The fitted clock model `event_t = offset + (1 + drift)·device_t` and its residuals.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ClockReport {
    pub offset_us: f64,
    pub drift_ppm: f64,
    pub samples: usize,
    pub inliers: usize,
    pub rms_residual_us: f64,
    pub max_abs_residual_us: f64,
    pub threshold_us: f64,
}

/// Frames matched to the strobe channel.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FrameSyncReport {
    pub channel: u8,
    pub frames: usize,
    pub windows: usize,
    pub measured: usize,
    pub filled: usize,
    pub predicted: usize,
    pub predicted_outside: usize,
    pub dropped_frames: usize,
    pub duplicate_edges: usize,
    pub filled_edges: usize,
    pub unpaired_edges: usize,
    pub spurious_windows: usize,
    pub outliers: usize,
    pub clock: ClockReport,
}

/// A periodic trigger line (e.g. a 1 kHz loopback) fitted as `t_k = t0 + k·period`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PeriodicReport {
    pub channel: u8,
    pub edges: usize,
    pub period_us: f64,
    pub missing: usize,
    pub duplicates: usize,
    pub off_grid: usize,
    pub rms_residual_us: f64,
    pub max_abs_residual_us: f64,
}

impl From<&PeriodicFit> for PeriodicReport {
    fn from(f: &PeriodicFit) -> Self {
        Self {
            channel: f.channel,
            edges: f.edges.len(),
            period_us: f.period_us,
            missing: f.missing,
            duplicates: f.duplicates,
            off_grid: f.off_grid,
            rms_residual_us: f.rms_residual_us,
            max_abs_residual_us: f.max_abs_residual_us,
        }
    }
}

/// Everything trigger sync found.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct TriggerSyncReport {
    pub strobe_channel: Option<u8>,
    pub frames: Option<FrameSyncReport>,
    /// Why frames could not be synced (no strobe channel, too few edges, …).
    pub error: Option<String>,
    pub periodic: Vec<PeriodicReport>,
}

/// What sync gives the recorder to store.
pub struct SyncOutcome {
    pub report: TriggerSyncReport,
    pub updates: Vec<(String, Option<ExposureWindow>)>,
    pub losses: Vec<LossRecord>,
}

/// Syncs `frames` to the manifest's strobe channel and fits every other trigger channel as a
/// periodic line. `frames_lost_by_device`: frame losses already recorded from the camera, so a
/// frame-id gap sync finds is recorded only where the camera did not report it.
/// `event_minus_host_us`: the event clock minus the host clock (from packet arrival times); with
/// the frames' host times it gives sync a coarse offset hint, which tells apart alignments the
/// strobe alone cannot (e.g. when the first or last frame was dropped).
pub fn sync_exposures(
    manifest: &Manifest,
    frames: &[FrameRecord],
    triggers: &[TriggerEvent],
    frames_lost_by_device: u64,
    event_minus_host_us: Option<i64>,
) -> SyncOutcome {
    let strobe = manifest.rig.strobe_channel;
    let mut out = SyncOutcome {
        report: TriggerSyncReport {
            strobe_channel: strobe,
            ..Default::default()
        },
        updates: Vec::new(),
        losses: Vec::new(),
    };
    if !frames.is_empty() {
        match strobe {
            None => {
                out.report.error = Some(
                    "the manifest names no [rig] strobe_channel: exposures stay unknown".into(),
                )
            }
            Some(ch) => {
                let mut config = strobe_sync_config(manifest);
                config.matching.offset_hint_us = offset_hint(frames, event_minus_host_us);
                let stamps: Vec<_> = frames.iter().map(|f| f.stamp()).collect();
                match sync_frames(triggers, ch, &stamps, &config) {
                    Ok(sync) => {
                        out.updates = frames
                            .iter()
                            .zip(&sync.frames)
                            .map(|(r, e)| (r.file.clone(), Some(e.window)))
                            .collect();
                        out.losses = sync_losses(&sync, ch, frames_lost_by_device);
                        out.report.frames = Some(frame_report(&sync, ch));
                    }
                    Err(e) => out.report.error = Some(format!("trigger sync on channel {ch}: {e}")),
                }
            }
        }
    }
    let channels: BTreeSet<u8> = triggers.iter().map(|t| t.channel).collect();
    for ch in channels {
        if Some(ch) == strobe && !frames.is_empty() {
            continue;
        }
        if let Ok(fit) = fit_periodic(triggers, ch, Polarity::Rising) {
            out.report.periodic.push(PeriodicReport::from(&fit));
        }
    }
    out
}

/// Event clock minus device clock, coarse: (event − host) from packets plus (host − device)
/// from frames (median over frames; host times are arrival times, ms-accurate).
fn offset_hint(frames: &[FrameRecord], event_minus_host_us: Option<i64>) -> Option<i64> {
    let e = event_minus_host_us?;
    let mut v: Vec<i64> = frames
        .iter()
        .filter_map(|f| {
            f.host_ns
                .map(|h| h.div_euclid(1000) - f.device_ns.div_euclid(1000))
        })
        .collect();
    if v.is_empty() {
        return None;
    }
    let mid = v.len() / 2;
    let host_minus_device = *v.select_nth_unstable(mid).1;
    Some(e + host_minus_device)
}

/// Event clock minus device clock, coarse, from the exposure windows a sequence already stores
/// (`frames.csv`, synced when it was recorded, with host arrival times at hand): the median of
/// window start − device time. Re-syncing the sequence later (`evshutter calibrate`) has no
/// host clock relation any more, and a regular strobe with more windows than frames fits
/// several pairings equally well; this settles it as the recording's hint did.
pub fn stored_offset_hint(frames: &[FrameRecord]) -> Option<i64> {
    let mut v: Vec<i64> = frames
        .iter()
        .filter_map(|f| f.exposure.map(|w| w.start - f.stamp().device_t))
        .collect();
    if v.is_empty() {
        return None;
    }
    let mid = v.len() / 2;
    Some(*v.select_nth_unstable(mid).1)
}

fn frame_report(sync: &FrameSync, channel: u8) -> FrameSyncReport {
    let s = &sync.summary;
    let c = &sync.clock;
    FrameSyncReport {
        channel,
        frames: s.frames,
        windows: s.windows,
        measured: s.measured,
        filled: s.filled,
        predicted: s.predicted,
        predicted_outside: s.predicted_outside,
        dropped_frames: s.dropped_frames,
        duplicate_edges: s.duplicate_edges,
        filled_edges: s.filled_edges,
        unpaired_edges: s.unpaired_edges,
        spurious_windows: s.spurious_windows,
        outliers: s.outliers,
        clock: ClockReport {
            offset_us: c.model.offset_us(),
            drift_ppm: c.model.drift_ppm(),
            samples: c.inliers.len(),
            inliers: c.inlier_count,
            rms_residual_us: c.rms_us,
            max_abs_residual_us: c.max_abs_us,
            threshold_us: c.threshold_us,
        },
    }
}

fn sync_losses(sync: &FrameSync, channel: u8, frames_lost_by_device: u64) -> Vec<LossRecord> {
    let s = &sync.summary;
    let mut out = Vec::new();
    let missing = (s.filled_edges + s.unpaired_edges) as u64;
    if missing > 0 {
        out.push(loss(
            "triggers",
            EDGE_MISSING,
            missing,
            format!(
                "strobe channel {channel}: {} edges filled from the exposure length, {} left unpaired",
                s.filled_edges, s.unpaired_edges
            ),
        ));
    }
    let predicted_inside = s.predicted.saturating_sub(s.predicted_outside) as u64;
    if predicted_inside > 0 {
        out.push(loss(
            "triggers",
            EXPOSURE_PREDICTED,
            predicted_inside,
            format!("strobe channel {channel}: frames without a window on the line; their exposure is predicted by the clock model"),
        ));
    }
    let gaps = s.dropped_frames as u64;
    if gaps > frames_lost_by_device {
        out.push(loss(
            "frames",
            FRAME_GAP,
            gaps - frames_lost_by_device,
            "frame-id gaps the camera did not report",
        ));
    }
    out
}

/// Trigger-sync settings for the strobe wiring a manifest's `[rig]` describes.
pub fn strobe_sync_config(manifest: &Manifest) -> SyncConfig {
    SyncConfig {
        edges: EdgeConfig {
            active_low: manifest.rig.strobe_active_low,
            start_delay_us: manifest.rig.strobe_start_delay_us,
            end_delay_us: manifest.rig.strobe_end_delay_us,
            ..EdgeConfig::default()
        },
        ..SyncConfig::default()
    }
}
