//! Applying a rig description to the devices, through the device traits only, so real cameras
//! and mocks are set up by the same code.
use evshutter_rig::device::{
    EventCamera, EventSettings, FrameCamera, FrameSettings, FrameTrigger, TransferSettings,
};

use super::error::CaptureError;
use crate::acquire::rigfile::RigDescription;

/// What setup did.
#[derive(Clone, Debug, PartialEq)]
pub struct Applied {
    /// The exposure the frame camera reports after configuration, µs (cameras round it; a
    /// replay keeps its recorded one): the length every strobe window is checked against.
    pub exposure_us: Option<f64>,
    pub notes: Vec<String>,
}

/// Relative difference beyond which a replay's recorded setting is worth a note.
const NOTE_TOLERANCE: f64 = 0.01;

/// Configures both cameras as `rig` says. `replay`: the devices replay a recording, whose
/// exposure and frame rate cannot change; the recorded values are kept (with a note where the
/// description differs), everything else is applied as for a live rig.
pub fn apply_settings<E: EventCamera, F: FrameCamera>(
    rig: &RigDescription,
    events: &mut E,
    frames: Option<&mut F>,
    replay: bool,
) -> Result<Applied, CaptureError> {
    let apply = |section: &'static str| {
        move |source| CaptureError::Apply {
            rig: rig.path.clone(),
            section,
            source: Box::new(source),
        }
    };
    let missing = |key: &'static str, device: String, what: &'static str| CaptureError::Missing {
        rig: rig.path.clone(),
        key,
        device,
        what,
    };
    let refused = |key: &'static str, value: String| {
        move |source| CaptureError::Trigger {
            rig: rig.path.clone(),
            key,
            value,
            source: Box::new(source),
        }
    };
    let mut notes = Vec::new();
    let ev = &rig.event_camera;
    events
        .configure(&EventSettings {
            biases: ev.biases.clone(),
            event_rate_limit: ev.event_rate_limit,
            bias_range_check_bypass: ev.bias_range_check_bypass,
            transfer: TransferSettings::default(),
        })
        .map_err(apply("[event_camera]"))?;
    if let Some(t) = &rig.trigger {
        let name = events.info().name.clone();
        let Some(input) = events.trigger_input() else {
            return Err(missing("trigger.event_channel", name, "trigger input"));
        };
        input.set_enabled(t.event_channel, true).map_err(refused(
            "trigger.event_channel",
            t.event_channel.to_string(),
        ))?;
    }

    let Some(frames) = frames else {
        return Ok(Applied {
            exposure_us: None,
            notes,
        });
    };
    let spec = &rig.frame_camera;
    let mut wanted = FrameSettings {
        exposure_us: spec.exposure_us,
        frame_rate_hz: spec.frame_rate_hz,
        pixel_format: spec.store,
    };
    if replay {
        let recorded = frames.settings();
        for (key, asked, had) in [
            ("exposure_us", spec.exposure_us, recorded.exposure_us),
            ("frame_rate_hz", spec.frame_rate_hz, recorded.frame_rate_hz),
        ] {
            if (asked - had).abs() > NOTE_TOLERANCE * had.abs() {
                notes.push(format!(
                    "frame_camera.{key} = {asked}: the replayed recording has {had}, which a replay keeps"
                ));
            }
        }
        wanted.exposure_us = recorded.exposure_us;
        wanted.frame_rate_hz = recorded.frame_rate_hz;
    }
    frames.configure(&wanted).map_err(apply("[frame_camera]"))?;
    let got = frames.settings();
    if !replay && (got.exposure_us - wanted.exposure_us).abs() > 1.0 {
        notes.push(format!(
            "frame_camera.exposure_us = {}: the camera set {:.1}",
            wanted.exposure_us, got.exposure_us
        ));
    }
    if let Some(t) = &rig.trigger {
        let name = frames.info().name.clone();
        let Some(strobe) = frames.strobe_output() else {
            return Err(missing("trigger.strobe_line", name, "strobe output"));
        };
        strobe.set_strobe(Some(&t.strobe)).map_err(refused(
            "trigger.strobe_line",
            format!("{:?}", t.strobe.line),
        ))?;
        match frames.frame_trigger_input() {
            Some(input) => input.set_frame_trigger(&t.frame_start).map_err(refused(
                "trigger.frame_start",
                format!("{:?}", t.frame_start),
            ))?,
            // A camera without triggering free-runs, which is what `free_run` asks for.
            None if t.frame_start == FrameTrigger::FreeRun => {}
            None if replay => notes.push(format!(
                "trigger.frame_start = {:?}: a replay runs as recorded",
                t.frame_start
            )),
            None => return Err(missing("trigger.frame_start", name, "frame trigger input")),
        }
    }
    Ok(Applied {
        exposure_us: Some(got.exposure_us),
        notes,
    })
}
