//! After a capture: is every frame matched to its own strobe window?
//!
//! Trigger sync gives every frame a window; this check re-reads the finished sequence and asks
//! of each window what a rig operator would: did it come from the line, is it as long as the
//! exposure the camera reported, and does its start sit where the fitted clock model puts the
//! frame? A frame that fails either test is a *mismatch* (wrong pairing, a jittered or foreign
//! edge, a wrong polarity); a healthy rig has none. Losses are counted alongside: frame-id gaps
//! (dropped frames) and strobe edges the event camera never recorded (lost edges).
use std::fmt::Write as _;
use std::path::Path;

use evshutter_rig::sequence::SequenceReader;
use evshutter_rig::sync::WindowOrigin;
use serde::Serialize;

use super::error::CaptureError;
use crate::acquire::recorder::RecordReport;

/// Window length tolerance, µs (the edge cleaner's default: both edges quantise to 1 µs and a
/// GPIO line adds about 1 µs of its own).
pub const LENGTH_TOLERANCE_US: f64 = 5.0;

/// One frame whose window disagrees with the frame.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Mismatch {
    pub frame_id: u64,
    pub window_start_us: i64,
    pub window_len_us: i64,
    /// Window start minus the clock model's prediction, µs.
    pub residual_us: f64,
    pub reason: String,
}

/// What the check found.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct SyncCheck {
    /// The rig has a strobe wire (without one there is nothing to check).
    pub wired: bool,
    pub frames: usize,
    /// Frames whose window came from the strobe line (both edges, or one edge plus the exposure).
    pub matched: usize,
    pub measured: usize,
    pub filled: usize,
    /// Frames the line has no window for (their window is the clock model's prediction).
    pub predicted: usize,
    pub mismatches: usize,
    /// The first mismatches, for the report.
    pub mismatch_examples: Vec<Mismatch>,
    /// Frame-id gaps between delivered frames.
    pub dropped_frames: usize,
    /// Frames the camera itself reported lost (ids it skipped, or no free buffer).
    pub dropped_by_camera: u64,
    /// Strobe edges the event camera did not record (filled from the exposure, or unpaired).
    pub lost_edges: usize,
    pub duplicate_edges: usize,
    /// Windows inside the frames' span that belong to no frame (glitches).
    pub spurious_windows: usize,
    /// The exposure the windows were checked against, µs.
    pub exposure_us: Option<f64>,
    /// Why sync did not run or failed.
    pub error: Option<String>,
}

impl SyncCheck {
    /// Checks the sequence `out` that `report` describes; `exposure_us` is what the camera
    /// reported after setup.
    pub fn of(
        report: &RecordReport,
        out: &Path,
        exposure_us: Option<f64>,
        wired: bool,
    ) -> Result<Self, CaptureError> {
        let mut c = SyncCheck {
            wired,
            exposure_us,
            error: report.sync.error.clone(),
            ..Self::default()
        };
        if let Some(f) = &report.frame_device {
            c.dropped_by_camera = f.frames_lost + f.frames_lost_no_buffer;
        }
        let reader = SequenceReader::open(out).map_err(|source| CaptureError::ReadBack {
            out: out.to_path_buf(),
            source: Box::new(source),
        })?;
        c.frames = reader.frames().len();
        let Some(sync) = &report.sync.frames else {
            return Ok(c);
        };
        c.dropped_frames = sync.dropped_frames;
        c.lost_edges = sync.filled_edges + sync.unpaired_edges;
        c.duplicate_edges = sync.duplicate_edges;
        c.spurious_windows = sync.spurious_windows;
        let clock = &sync.clock;
        let drift = clock.drift_ppm * 1e-6;
        for f in reader.frames() {
            let Some(w) = f.exposure else {
                continue;
            };
            match w.origin {
                WindowOrigin::Predicted => {
                    c.predicted += 1;
                    continue;
                }
                WindowOrigin::Measured => c.measured += 1,
                WindowOrigin::StartFilled | WindowOrigin::EndFilled => c.filled += 1,
            }
            c.matched += 1;
            let device_us = f.device_ns as f64 * 1e-3;
            let residual = w.start as f64 - (clock.offset_us + (1.0 + drift) * device_us);
            let len = w.len_us();
            let mut reasons = Vec::new();
            if let Some(e) = exposure_us {
                if (len as f64 - e).abs() > LENGTH_TOLERANCE_US {
                    reasons.push(format!("lasts {len} µs, the exposure is {e:.1} µs"));
                }
            }
            if residual.abs() > clock.threshold_us.max(LENGTH_TOLERANCE_US) {
                reasons.push(format!(
                    "starts {residual:+.1} µs from the clock model (threshold {:.1} µs)",
                    clock.threshold_us
                ));
            }
            if !reasons.is_empty() {
                c.mismatches += 1;
                if c.mismatch_examples.len() < 10 {
                    c.mismatch_examples.push(Mismatch {
                        frame_id: f.frame_id,
                        window_start_us: w.start,
                        window_len_us: len,
                        residual_us: residual,
                        reason: reasons.join("; "),
                    });
                }
            }
        }
        Ok(c)
    }

    /// Every frame came from the line and agrees with it, and nothing was lost.
    pub fn is_clean(&self) -> bool {
        self.error.is_none()
            && self.mismatches == 0
            && self.predicted == 0
            && self.matched == self.frames
            && self.dropped_frames == 0
            && self.dropped_by_camera == 0
            && self.lost_edges == 0
    }

    pub fn to_text(&self) -> String {
        let mut s = String::new();
        if !self.wired {
            let _ = writeln!(
                s,
                "capture     {} frames; no strobe wire in the rig description: sync the frames by scene activity (evshutter calibrate)",
                self.frames
            );
            return s;
        }
        let _ = writeln!(
            s,
            "capture     {} frames: {} matched to strobe windows ({} measured, {} with a filled edge), {} mismatches, {} predicted; {} dropped frames (camera reported {}), {} lost edges",
            self.frames,
            self.matched,
            self.measured,
            self.filled,
            self.mismatches,
            self.predicted,
            self.dropped_frames,
            self.dropped_by_camera,
            self.lost_edges
        );
        if self.duplicate_edges + self.spurious_windows > 0 {
            let _ = writeln!(
                s,
                "capture     {} duplicate edges dropped, {} spurious windows",
                self.duplicate_edges, self.spurious_windows
            );
        }
        for m in &self.mismatch_examples {
            let _ = writeln!(
                s,
                "mismatch    frame {}: window at {} µs {}",
                m.frame_id, m.window_start_us, m.reason
            );
        }
        if let Some(e) = &self.error {
            let _ = writeln!(s, "capture     sync failed: {e}");
        }
        s
    }
}
