//! The one way `record`, `capture` and `preview` name and open their devices.
//!
//! The recorder only sees the [`EventCamera`] and [`FrameCamera`] traits; this module turns a
//! user's choice ([`DeviceSpec`]) into boxed devices and says what they are. A new driver is
//! one more variant of [`DeviceSpec`] (a device of its own, as the EVK4 over USB is) or one
//! more arm of [`rig_cameras`] (a camera a rig description names); the commands and the
//! pipeline do not change.
//!
//! - [`DeviceSpec::open`]: the devices on their own (`record`, a preview without a rig): the
//!   manifest they record is [`Devices::manifest`];
//! - [`DeviceSpec::open_for`]: the devices of a rig description (`capture`, `preview --rig`):
//!   its cameras, or mock devices replaying a sequence in their place; the capture's manifest
//!   then comes from the description ([`crate::acquire::capture::capture_manifest`]).
mod error;
mod replays;
pub mod rig_cameras;

use std::path::PathBuf;

use evshutter_mock::prophesee::{EmulatedConfig, EmulatedPacing};
use evshutter_mock::{Pacing, ReplayOptions};
use evshutter_rig::device::{host_now_ns, EventCamera, EventCameraInfo, FrameCamera};
use evshutter_rig::formats::date::utc_now_string;
use evshutter_rig::prophesee::{self, CameraOptions, PropheseeCamera};
use evshutter_rig::sequence::{EventSensor, Manifest};
use evshutter_rig::Geometry;

use crate::acquire::rigfile::RigDescription;

pub use error::{DevicesError, ReplayOpenError};
pub use replays::{chunks_beside, mock_rig, open_stream};
pub use rig_cameras::{evk4_options, open_event_camera, open_frame_camera};

/// The devices to record from.
#[derive(Clone, Debug)]
pub enum DeviceSpec {
    /// Replay a recorded sequence through the mock event and frame cameras.
    MockSequence { dir: PathBuf, replay: ReplayOptions },
    /// Replay a raw EVT 3.0 stream at its recorded USB packet boundaries (`.chunks.txt`).
    MockStream {
        stream: PathBuf,
        chunks: PathBuf,
        geometry: Option<Geometry>,
        pacing: Pacing,
        faults: evshutter_mock::EventFaults,
    },
    /// A Prophesee EVK4 over USB (nusb): the one with this serial, or the only one connected.
    UsbCamera {
        serial: Option<String>,
        options: CameraOptions,
    },
    /// The EVK4 driver on an emulated camera streaming a recorded EVT 3.0 file (cut at the
    /// packet sizes of `chunks`, or at 128 KiB without one).
    EmulatedCamera {
        file: PathBuf,
        chunks: Option<PathBuf>,
        config: Box<EmulatedConfig>,
        options: CameraOptions,
    },
    /// The cameras a rig description names (`event_camera.device`, `frame_camera.backend`);
    /// opened with [`DeviceSpec::open_for`] that description.
    Rig,
}

/// Opened devices, and what they are.
pub struct Devices {
    pub events: Box<dyn EventCamera>,
    pub frames: Option<Box<dyn FrameCamera>>,
    /// The replayed sequence's manifest (a mock sequence only): its sensor facts, which a
    /// recording of the replay keeps.
    pub recorded: Option<Manifest>,
    /// What is recorded from, for the manifest's provenance.
    pub source: String,
}

impl DeviceSpec {
    /// The `--event-camera` of `record` and `preview`: `usb` (the only Prophesee camera
    /// connected), `usb:SERIAL`, or `emulated:FILE` (the EVK4 driver on an emulated camera
    /// streaming the EVT 3.0 FILE at `pacing`; a `NAME.chunks.txt` beside `NAME.evt3` gives its
    /// packet sizes and times).
    pub fn event_camera(
        name: &str,
        options: CameraOptions,
        pacing: EmulatedPacing,
    ) -> Result<Self, DevicesError> {
        if name == "usb" || name.starts_with("usb:") {
            let serial = name.strip_prefix("usb:").filter(|s| !s.is_empty());
            return Ok(Self::UsbCamera {
                serial: serial.map(str::to_string),
                options,
            });
        }
        let Some(file) = name.strip_prefix("emulated:").filter(|f| !f.is_empty()) else {
            return Err(DevicesError::EventCameraName {
                name: name.to_string(),
            });
        };
        let file = PathBuf::from(file);
        Ok(Self::EmulatedCamera {
            chunks: chunks_beside(&file),
            file,
            config: Box::new(EmulatedConfig {
                pacing,
                ..EmulatedConfig::default()
            }),
            options,
        })
    }

    /// Live cameras, which never end on their own (a recording of them needs a duration).
    pub fn is_live(&self) -> bool {
        matches!(self, Self::Rig | Self::UsbCamera { .. })
    }

    /// Opens the devices on their own. Errors name the file and what is wrong with it;
    /// [`DeviceSpec::Rig`] needs its description ([`DeviceSpec::open_for`]).
    pub fn open(&self) -> Result<Devices, DevicesError> {
        match self {
            Self::MockSequence { dir, replay } => replays::open_sequence(dir, replay),
            Self::MockStream {
                stream,
                chunks,
                geometry,
                pacing,
                faults,
            } => {
                let cam = open_stream(stream, chunks, *geometry, *pacing, faults.clone())?;
                Ok(Devices {
                    events: Box::new(cam),
                    frames: None,
                    recorded: None,
                    source: format!(
                        "mock replay of {} at the packet boundaries of {}",
                        stream.display(),
                        chunks.display()
                    ),
                })
            }
            Self::UsbCamera { serial, options } => {
                let backend = prophesee::default_backend();
                let cam = prophesee::open_camera(&*backend, serial.as_deref(), options.clone())?;
                let source = format!("{} over USB ({})", cam.info().model, backend.name());
                Ok(Devices {
                    events: Box::new(cam),
                    frames: None,
                    recorded: None,
                    source,
                })
            }
            Self::EmulatedCamera {
                file,
                chunks,
                config,
                options,
            } => {
                let emulated = replays::open_emulated(file, chunks.as_deref(), config)?;
                let cam = PropheseeCamera::open(
                    emulated.transport(),
                    "emulated camera",
                    options.clone(),
                )?;
                let cut = chunks.as_ref().map_or_else(
                    || "128 KiB transfers".to_string(),
                    |c| format!("the packet sizes of {}", c.display()),
                );
                Ok(Devices {
                    events: Box::new(cam),
                    frames: None,
                    recorded: None,
                    source: format!(
                        "EVK4 driver on an emulated camera streaming {} at {cut}",
                        file.display()
                    ),
                })
            }
            Self::Rig => Err(DevicesError::NoRig),
        }
    }

    /// Opens the devices of a capture of `rig`: its cameras ([`DeviceSpec::Rig`]), or these
    /// devices in their place — a mock sequence replays both cameras, whatever the description
    /// names. The rig has a frame camera, so devices without one are an error.
    pub fn open_for(&self, rig: &RigDescription) -> Result<Devices, DevicesError> {
        if let Self::Rig = self {
            return rig_cameras::open(rig);
        }
        let mut devices = self.open()?;
        if devices.frames.is_none() {
            return Err(DevicesError::NoFrames {
                devices: self.name(),
                rig: rig.path.clone(),
            });
        }
        devices.source = match self {
            Self::MockSequence { dir, .. } => format!(
                "capture of rig {:?} on mock devices replaying {}",
                rig.name,
                dir.display()
            ),
            _ => format!("capture of rig {:?} on {}", rig.name, devices.source),
        };
        Ok(devices)
    }

    /// The devices in a few words, for errors.
    fn name(&self) -> String {
        match self {
            Self::MockSequence { dir, .. } => dir.display().to_string(),
            Self::MockStream { stream, .. } => stream.display().to_string(),
            Self::UsbCamera { serial: None, .. } => "usb".into(),
            Self::UsbCamera {
                serial: Some(s), ..
            } => format!("usb:{s}"),
            Self::EmulatedCamera { file, .. } => format!("emulated:{}", file.display()),
            Self::Rig => "the rig's cameras".into(),
        }
    }
}

impl Devices {
    /// The manifest of a recording of these devices on their own: the replayed sequence's
    /// (without its calibration, which belongs to the recorded rig), else an events-only one
    /// from the event camera's facts.
    pub fn manifest(&self) -> Manifest {
        match &self.recorded {
            Some(recorded) => {
                let mut m = recorded.clone();
                m.calibration = Default::default();
                stamp_provenance(&mut m, self.source.clone());
                m
            }
            None => manifest_for(self.events.info(), self.source.clone()),
        }
    }
}

/// A manifest for an events-only recording from a camera's facts.
pub fn manifest_for(info: &EventCameraInfo, source: String) -> Manifest {
    let mut sensor = EventSensor::new(info.geometry);
    sensor.model = info.model.clone();
    sensor.serial = info.serial.clone();
    sensor.system_id = info.system_id;
    let mut m = Manifest::new(sensor, None);
    m.clocks.retain(|c| c.name != "gs");
    stamp_provenance(&mut m, source);
    m
}

fn stamp_provenance(m: &mut Manifest, source: String) {
    m.provenance.created = utc_now_string();
    m.provenance.software = format!("evshutter {}", env!("CARGO_PKG_VERSION"));
    m.provenance.source = source;
    m.provenance.host_start_ns = Some(host_now_ns());
}

/// The replay pacing a `--speed` value means: `0` is as fast as possible.
pub fn pacing_for_speed(speed: f64) -> Result<Pacing, DevicesError> {
    if speed == 0.0 {
        Ok(Pacing::AsFastAsPossible)
    } else if speed.is_finite() && speed > 0.0 {
        Ok(Pacing::RealTime { speed })
    } else {
        Err(DevicesError::Speed { speed })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn event_camera_names_parse_to_one_spec() {
        let usb = DeviceSpec::event_camera(
            "usb:00050423",
            CameraOptions::default(),
            EmulatedPacing::Unlimited,
        )
        .unwrap();
        assert!(
            matches!(&usb, DeviceSpec::UsbCamera { serial: Some(s), .. } if s == "00050423"),
            "{usb:?}"
        );
        assert!(matches!(
            DeviceSpec::event_camera("usb", CameraOptions::default(), EmulatedPacing::Unlimited),
            Ok(DeviceSpec::UsbCamera { serial: None, .. })
        ));
        let emulated = DeviceSpec::event_camera(
            "emulated:/nowhere/rec.evt3",
            CameraOptions::default(),
            EmulatedPacing::Recorded { speed: 2.0 },
        )
        .unwrap();
        let DeviceSpec::EmulatedCamera {
            file,
            chunks,
            config,
            ..
        } = emulated
        else {
            panic!("{emulated:?}");
        };
        assert_eq!(file, PathBuf::from("/nowhere/rec.evt3"));
        assert_eq!(chunks, None);
        assert_eq!(config.pacing, EmulatedPacing::Recorded { speed: 2.0 });
    }

    #[test]
    fn a_bad_event_camera_or_speed_names_the_flag_and_value() {
        let e = DeviceSpec::event_camera(
            "gige:1",
            CameraOptions::default(),
            EmulatedPacing::Unlimited,
        )
        .unwrap_err()
        .to_string();
        assert_eq!(
            e,
            "--event-camera gige:1: expected usb, usb:SERIAL or emulated:FILE"
        );
        let e = pacing_for_speed(-2.0).unwrap_err().to_string();
        assert!(e.starts_with("--speed -2:"), "{e}");
    }

    #[test]
    fn a_missing_sequence_names_it() {
        let spec = DeviceSpec::MockSequence {
            dir: PathBuf::from("/nowhere/seq"),
            replay: ReplayOptions::default(),
        };
        let e = match spec.open() {
            Ok(_) => panic!("opened"),
            Err(e) => e,
        };
        assert_eq!(e.to_string(), "replaying /nowhere/seq");
        let all = crate::acquire::errors::chain(&e);
        assert!(
            all.starts_with("replaying /nowhere/seq: ") && all.len() > 26,
            "{all}"
        );
        assert!(matches!(DeviceSpec::Rig.open(), Err(DevicesError::NoRig)));
    }
}
