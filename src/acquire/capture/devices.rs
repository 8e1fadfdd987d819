//! The devices a capture reads: the cameras a rig description names, or mock devices that
//! replay a recorded sequence through the same traits.
//!
//! Each camera is chosen by a small table (`event_camera.device`, `frame_camera.backend`), so a
//! new driver is one more arm here and nothing else changes.
use std::path::PathBuf;

use anyhow::{bail, Context as _, Result};
use evshutter_mock::{MockRig, ReplayOptions};
use evshutter_rig::device::{EventCamera, FrameCamera};
use evshutter_rig::prophesee::{self, CameraOptions};
use evshutter_rig::sequence::Manifest;

use crate::acquire::rigfile::{
    EventCameraSpec, FrameBackend, FrameCameraSpec, RigDescription, TriggerWiring,
};

/// Where the devices come from.
#[derive(Clone, Debug)]
pub enum DeviceSource {
    /// The cameras the description names.
    Rig,
    /// Mock cameras replaying `sequence` (both of them, whatever the description names).
    Mock {
        sequence: PathBuf,
        replay: ReplayOptions,
    },
}

/// Opened devices.
pub struct CaptureDevices {
    pub events: Box<dyn EventCamera>,
    pub frames: Option<Box<dyn FrameCamera>>,
    /// The replayed sequence's manifest (mock devices only).
    pub recorded: Option<Manifest>,
    /// What was recorded from, for the manifest's provenance.
    pub source: String,
}

/// Opens the devices of `rig`, or the mocks of `source`.
pub fn open_devices(rig: &RigDescription, source: &DeviceSource) -> Result<CaptureDevices> {
    match source {
        DeviceSource::Mock { sequence, replay } => {
            let mock = MockRig::from_sequence(sequence, replay)
                .with_context(|| format!("replaying {}", sequence.display()))?;
            let Some(frames) = mock.frames else {
                bail!(
                    "{} has no frames, but the rig description has a [frame_camera]",
                    sequence.display()
                );
            };
            Ok(CaptureDevices {
                events: Box::new(mock.events),
                frames: Some(Box::new(frames)),
                recorded: Some(mock.reader.manifest().clone()),
                source: format!(
                    "capture of rig {:?} on mock devices replaying {}",
                    rig.name,
                    sequence.display()
                ),
            })
        }
        DeviceSource::Rig => {
            let frames = open_frame_camera(&rig.frame_camera)?;
            let events = open_event_camera(&rig.event_camera, rig.trigger.as_ref())?;
            Ok(CaptureDevices {
                source: format!(
                    "capture of rig {:?}: {} {}, {} {}",
                    rig.name,
                    events.info().model,
                    events.info().serial,
                    frames.info().model,
                    frames.info().serial
                ),
                events,
                frames: Some(frames),
                recorded: None,
            })
        }
    }
}

/// The event camera `event_camera.device` names, with trigger-in on the channel the strobe
/// wire ends at (and off when the rig has no wire, so stray edges cannot be taken for frames).
pub fn open_event_camera(
    spec: &EventCameraSpec,
    trigger: Option<&TriggerWiring>,
) -> Result<Box<dyn EventCamera>> {
    match spec.driver.as_str() {
        "evk4" => {
            let options = evk4_options(spec, trigger);
            let backend = prophesee::default_backend();
            let cam = prophesee::open_camera(&*backend, spec.serial.as_deref(), options)
                .with_context(|| {
                    format!(
                        "event_camera.device = \"evk4{}\" ({} USB backend)",
                        spec.serial
                            .as_deref()
                            .map_or(String::new(), |s| format!(":{s}")),
                        backend.name()
                    )
                })?;
            Ok(Box::new(cam))
        }
        "mock" => {
            bail!("event_camera.device = \"mock\": give the sequence to replay with --mock SEQ")
        }
        other => bail!("event_camera.device: unknown driver {other:?}"),
    }
}

/// The EVK4 driver's settings for a rig: biases and ERC from `[event_camera]`, trigger-in from
/// `[trigger]`.
pub fn evk4_options(spec: &EventCameraSpec, trigger: Option<&TriggerWiring>) -> CameraOptions {
    let mut options = CameraOptions {
        trigger_in: trigger.map(|t| vec![t.event_channel]).unwrap_or_default(),
        ..CameraOptions::default()
    };
    options.settings.biases = spec.biases.clone();
    options.settings.event_rate_limit = spec.event_rate_limit;
    options.settings.bias_range_check_bypass = spec.bias_range_check_bypass;
    options
}

/// The frame camera `frame_camera.backend` names.
pub fn open_frame_camera(spec: &FrameCameraSpec) -> Result<Box<dyn FrameCamera>> {
    match spec.backend {
        FrameBackend::Aravis => open_aravis(spec),
        FrameBackend::V4l2 => open_v4l2(spec),
        FrameBackend::Mock => {
            bail!("frame_camera.backend = \"mock\": give the sequence to replay with --mock SEQ")
        }
    }
}

#[cfg(feature = "aravis")]
fn open_aravis(spec: &FrameCameraSpec) -> Result<Box<dyn FrameCamera>> {
    use evshutter_rig::aravis::{AravisCamera, AravisConfig, Region};
    let config = AravisConfig {
        id: spec.id.clone(),
        format: spec.pixel_format,
        store: spec.store,
        region: Region {
            offset_x: spec.region.offset_x,
            offset_y: spec.region.offset_y,
            width: spec.region.width,
            height: spec.region.height,
        },
        gain_db: spec.gain_db,
        buffers: spec.buffers,
        ..AravisConfig::default()
    };
    let cam = AravisCamera::open(&config).context("frame_camera (Aravis)")?;
    Ok(Box::new(cam))
}

#[cfg(not(feature = "aravis"))]
fn open_aravis(_: &FrameCameraSpec) -> Result<Box<dyn FrameCamera>> {
    bail!(
        "frame_camera.backend = \"aravis\": this evshutter was built without Aravis \
         (cargo build --features aravis; needs libaravis-dev)"
    )
}

#[cfg(feature = "v4l")]
fn open_v4l2(spec: &FrameCameraSpec) -> Result<Box<dyn FrameCamera>> {
    use evshutter_rig::v4l2::{V4l2Camera, V4l2Config};
    let readout_us = match spec.shutter {
        crate::acquire::rigfile::Shutter::Rolling { readout_us } => readout_us,
        crate::acquire::rigfile::Shutter::Global => 0,
    };
    let config = V4l2Config {
        path: spec.id.clone().unwrap_or_default().into(),
        format: spec.pixel_format,
        store: spec.store,
        width: spec.region.width.unwrap_or(0),
        height: spec.region.height.unwrap_or(0),
        readout_us,
        buffers: spec.buffers,
    };
    let cam = V4l2Camera::open(&config).context("frame_camera (V4L2)")?;
    Ok(Box::new(cam))
}

#[cfg(not(feature = "v4l"))]
fn open_v4l2(_: &FrameCameraSpec) -> Result<Box<dyn FrameCamera>> {
    bail!("frame_camera.backend = \"v4l2\": this evshutter was built without V4L2 (cargo build --features v4l)")
}

#[cfg(test)]
mod tests {
    use super::*;
    use evshutter_rig::device::{FrameTrigger, StrobeSettings, StrobeSource};

    fn evk4_spec() -> EventCameraSpec {
        EventCameraSpec {
            driver: "evk4".into(),
            serial: Some("00050423".into()),
            biases: [("diff_on".to_string(), 12), ("refr".to_string(), -5)].into(),
            event_rate_limit: Some(20_000_000),
            bias_range_check_bypass: false,
        }
    }

    #[test]
    fn the_evk4_gets_the_rigs_biases_erc_and_trigger_channel() {
        let wiring = TriggerWiring {
            strobe: StrobeSettings {
                line: "Line2".into(),
                source: StrobeSource::ExposureActive,
                inverted: false,
            },
            event_channel: 1,
            active_low: false,
            start_delay_us: 0,
            end_delay_us: 0,
            frame_start: FrameTrigger::FreeRun,
        };
        let o = evk4_options(&evk4_spec(), Some(&wiring));
        assert_eq!(o.trigger_in, vec![1]);
        assert_eq!(o.settings.biases.get("diff_on"), Some(&12));
        assert_eq!(o.settings.biases.get("refr"), Some(&-5));
        assert_eq!(o.settings.event_rate_limit, Some(20_000_000));
        // No wire: trigger-in stays off.
        assert!(evk4_options(&evk4_spec(), None).trigger_in.is_empty());
    }

    #[test]
    fn an_absent_evk4_is_an_error_naming_the_key_and_serial() {
        // No camera with this serial is on any test machine: the driver must say so, not hang.
        let err = match open_event_camera(&evk4_spec(), None) {
            Ok(_) => panic!("a camera with serial 00050423 is connected?"),
            Err(e) => format!("{e:#}"),
        };
        assert!(
            err.contains("event_camera.device = \"evk4:00050423\""),
            "{err}"
        );
    }
}
