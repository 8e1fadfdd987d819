//! `evshutter capture`: a rig description in, a synchronised sequence out.
//!
//! 1. open the cameras the description names (or, for `--mock SEQ`, mock devices replaying a
//!    recorded sequence: the same pipeline without hardware), as [`DeviceSpec::open_for`];
//! 2. `setup`: apply the description through the device traits — event-camera biases and
//!    trigger-in, frame-camera exposure, rate, format, strobe output and frame trigger;
//! 3. `manifest`: describe the new sequence (rig wiring, sensors, readout);
//! 4. the recorder ([`crate::acquire::recorder::record`]) records with live counters and runs trigger
//!    sync;
//! 5. `check`: every frame's window is checked against the frame ([`SyncCheck`]): matched
//!    frames, mismatches, dropped frames and lost strobe edges.
mod check;
mod error;
mod manifest;
mod setup;

use std::path::Path;

use evshutter_rig::device::{EventCamera, FrameCamera};
use evshutter_rig::sequence::{Durability, Manifest, WriterOptions};

use crate::acquire::devices::DeviceSpec;
use crate::acquire::recorder::{record, RecordConfig, RecordReport, Recording};
use crate::acquire::rigfile::RigDescription;

pub use check::{Mismatch, SyncCheck};
pub use error::CaptureError;
pub use manifest::capture_manifest;
pub use setup::{apply_settings, Applied};

/// How a capture runs (the description says what is captured).
#[derive(Clone, Debug, Default)]
pub struct CaptureOptions {
    /// Stop after this much event time, s (`None`: the description's `duration_s`, else until
    /// the devices end, which only replays do).
    pub duration_s: Option<f64>,
    /// Show the live counters.
    pub progress: bool,
}

/// A finished capture.
#[derive(Clone, Debug)]
pub struct CaptureReport {
    pub record: RecordReport,
    pub check: SyncCheck,
    /// What setup had to say (settings a replay cannot change, values a camera rounded).
    pub notes: Vec<String>,
}

impl CaptureReport {
    pub fn to_text(&self) -> String {
        let mut s = String::new();
        for n in &self.notes {
            s.push_str("note        ");
            s.push_str(n);
            s.push('\n');
        }
        s.push_str(&self.record.to_text());
        s.push_str(&self.check.to_text());
        s
    }

    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "notes": self.notes,
            "record": self.record.to_json(),
            "check": serde_json::to_value(&self.check).unwrap_or(serde_json::Value::Null),
        })
    }
}

/// Opens `devices` for `rig` (its cameras, [`DeviceSpec::Rig`], or a mock sequence in their
/// place) and captures into `out`.
pub fn capture(
    rig: &RigDescription,
    devices: &DeviceSpec,
    out: &Path,
    options: &CaptureOptions,
) -> Result<CaptureReport, CaptureError> {
    if devices.is_live() && options.duration_s.or(rig.output.duration_s).is_none() {
        return Err(CaptureError::NeedsDuration);
    }
    let devices = devices.open_for(rig)?;
    let (report, _) = capture_with(
        rig,
        devices.events,
        devices.frames,
        devices.recorded.as_ref(),
        &devices.source,
        out,
        options,
    )?;
    Ok(report)
}

/// Captures from devices already open: applies `rig`'s settings, records, syncs and checks.
/// `recorded` is the manifest of a replayed sequence (mock devices): its sensor facts are kept.
/// Returns the report and the devices (stopped).
pub fn capture_with<E: EventCamera, F: FrameCamera>(
    rig: &RigDescription,
    mut events: E,
    mut frames: Option<F>,
    recorded: Option<&Manifest>,
    source: &str,
    out: &Path,
    options: &CaptureOptions,
) -> Result<(CaptureReport, Recording<E, F>), CaptureError> {
    let applied = apply_settings(rig, &mut events, frames.as_mut(), recorded.is_some())?;
    let manifest = capture_manifest(rig, &events, frames.as_ref(), recorded, source);
    let duration_s = options.duration_s.or(rig.output.duration_s);
    let duration_us = match duration_s {
        None => None,
        Some(s) if s.is_finite() && s > 0.0 => Some((s * 1e6).round() as i64),
        Some(seconds) => return Err(CaptureError::Duration { seconds }),
    };
    let config = RecordConfig {
        writer: WriterOptions {
            durability: if rig.output.fsync {
                Durability::Fsync
            } else {
                Durability::Flush
            },
            digests: rig.output.digests,
            png_compression: rig.output.png_compression,
            ..WriterOptions::default()
        },
        duration_us,
        progress: options.progress,
        ..RecordConfig::default()
    };
    let rec =
        record(events, frames, &manifest, out, &config).map_err(|source| CaptureError::Record {
            out: out.to_path_buf(),
            source: Box::new(source),
        })?;
    let check = SyncCheck::of(&rec.report, out, applied.exposure_us, rig.trigger.is_some())?;
    Ok((
        CaptureReport {
            record: rec.report.clone(),
            check,
            notes: applied.notes,
        },
        rec,
    ))
}
