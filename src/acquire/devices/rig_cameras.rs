//! The cameras a rig description names: the event camera of `event_camera.device` and the
//! frame camera of `frame_camera.backend`, each chosen by a small table, so a new driver is one
//! more arm here (and one more name in [`crate::acquire::rigfile`]).
//!
//! The functions take one section of the description and name its keys in their errors;
//! [`open`] opens both and names the description's file too.
use evshutter_rig::device::{EventCamera, FrameCamera};
use evshutter_rig::prophesee::{self, CameraOptions};

use super::{Devices, DevicesError};
use crate::acquire::errors::Origin;
use crate::acquire::rigfile::{
    EventCameraSpec, FrameBackend, FrameCameraSpec, RigDescription, TriggerWiring, EVENT_DRIVERS,
};

/// Opens the frame and the event camera of `rig`; errors name its file and key.
pub(super) fn open(rig: &RigDescription) -> Result<Devices, DevicesError> {
    let in_file = |e: DevicesError| e.in_file(&rig.path);
    let frames = open_frame_camera(&rig.frame_camera).map_err(in_file)?;
    let events = open_event_camera(&rig.event_camera, rig.trigger.as_ref()).map_err(in_file)?;
    Ok(Devices {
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

/// The event camera `event_camera.device` names, with trigger-in on the channel the strobe
/// wire ends at (and off when the rig has no wire, so stray edges cannot be taken for frames).
pub fn open_event_camera(
    spec: &EventCameraSpec,
    trigger: Option<&TriggerWiring>,
) -> Result<Box<dyn EventCamera>, DevicesError> {
    match spec.driver.as_str() {
        "evk4" => {
            let options = evk4_options(spec, trigger);
            let backend = prophesee::default_backend();
            let cam = prophesee::open_camera(&*backend, spec.serial.as_deref(), options).map_err(
                |source| DevicesError::EventCamera {
                    at: Origin::none(),
                    device: format!(
                        "evk4{}",
                        spec.serial
                            .as_deref()
                            .map_or(String::new(), |s| format!(":{s}"))
                    ),
                    backend: backend.name().to_string(),
                    source: Box::new(source),
                },
            )?;
            Ok(Box::new(cam))
        }
        "mock" => Err(DevicesError::MockInRig {
            at: Origin::none(),
            key: "event_camera.device",
        }),
        other => Err(DevicesError::UnknownDriver {
            at: Origin::none(),
            driver: other.to_string(),
            known: EVENT_DRIVERS.join(", "),
        }),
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
pub fn open_frame_camera(spec: &FrameCameraSpec) -> Result<Box<dyn FrameCamera>, DevicesError> {
    match spec.backend {
        FrameBackend::Aravis => open_aravis(spec),
        FrameBackend::V4l2 => open_v4l2(spec),
        FrameBackend::Mock => Err(DevicesError::MockInRig {
            at: Origin::none(),
            key: "frame_camera.backend",
        }),
    }
}

#[cfg(feature = "aravis")]
fn open_aravis(spec: &FrameCameraSpec) -> Result<Box<dyn FrameCamera>, DevicesError> {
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
    let cam = AravisCamera::open(&config).map_err(|source| DevicesError::FrameCamera {
        at: Origin::none(),
        backend: "Aravis",
        source: Box::new(source),
    })?;
    Ok(Box::new(cam))
}

#[cfg(not(feature = "aravis"))]
fn open_aravis(_: &FrameCameraSpec) -> Result<Box<dyn FrameCamera>, DevicesError> {
    Err(DevicesError::NotBuilt {
        at: Origin::none(),
        backend: "aravis",
        name: "Aravis",
        how: "cargo build --features aravis; needs libaravis-dev",
    })
}

#[cfg(feature = "v4l")]
fn open_v4l2(spec: &FrameCameraSpec) -> Result<Box<dyn FrameCamera>, DevicesError> {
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
    let cam = V4l2Camera::open(&config).map_err(|source| DevicesError::FrameCamera {
        at: Origin::none(),
        backend: "V4L2",
        source: Box::new(source),
    })?;
    Ok(Box::new(cam))
}

#[cfg(not(feature = "v4l"))]
fn open_v4l2(_: &FrameCameraSpec) -> Result<Box<dyn FrameCamera>, DevicesError> {
    Err(DevicesError::NotBuilt {
        at: Origin::none(),
        backend: "v4l2",
        name: "V4L2",
        how: "cargo build --features v4l",
    })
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

    fn rig(event_device: &str, backend: &str) -> RigDescription {
        let text = format!(
            "[event_camera]\ndevice = \"{event_device}\"\n\n[frame_camera]\nbackend = \"{backend}\"\n\
             pixel_format = \"Mono8\"\nexposure_us = 5000\nframe_rate_hz = 30\n"
        );
        RigDescription::parse(&text, std::path::Path::new("lab/rig.toml")).unwrap()
    }

    fn message(r: Result<Devices, DevicesError>) -> String {
        match r {
            Ok(_) => panic!("opened"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn a_mock_without_a_sequence_names_the_file_and_key() {
        let e = message(open(&rig("mock", "mock")));
        assert_eq!(
            e,
            "lab/rig.toml: frame_camera.backend = \"mock\": give the sequence to replay with --mock SEQ"
        );
    }

    #[test]
    fn an_unknown_driver_names_the_file_the_key_the_value_and_the_known_ones() {
        // The parser refuses such a name; a description built in memory can still hold one.
        let spec = EventCameraSpec {
            driver: "dvs128".into(),
            ..evk4_spec()
        };
        let e = match open_event_camera(&spec, None) {
            Ok(_) => panic!("opened"),
            Err(e) => e.in_file(std::path::Path::new("lab/rig.toml")).to_string(),
        };
        assert_eq!(
            e,
            "lab/rig.toml: event_camera.device = \"dvs128\": unknown driver (known: evk4, mock)"
        );
    }

    #[cfg(not(feature = "aravis"))]
    #[test]
    fn a_backend_left_out_of_the_build_names_the_file_and_the_feature() {
        let e = message(open(&rig("evk4", "aravis")));
        assert!(
            e.starts_with("lab/rig.toml: frame_camera.backend = \"aravis\"")
                && e.contains("--features aravis"),
            "{e}"
        );
    }
}
