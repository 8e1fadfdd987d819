//! Which devices a recording reads, and the manifest they describe.
//!
//! The recorder only sees the [`EventCamera`] and [`FrameCamera`] traits; this module turns a
//! user's choice ([`DeviceSpec`]) into boxed devices. Real drivers (EVK4 over USB, an Aravis GS
//! camera) become further variants here (the EVK4 is: [`DeviceSpec::UsbCamera`], and on an
//! emulated camera [`DeviceSpec::EmulatedCamera`]) and nothing else changes: the CLI maps its flags to a
//! `DeviceSpec`, the pipeline records whatever the traits deliver.
use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{Context, Result};
use evshutter_mock::prophesee::{EmulatedCamera, EmulatedConfig};
use evshutter_mock::{ChunkedStream, MockEventCamera, MockRig, Pacing, ReplayClock, ReplayOptions};
use evshutter_rig::device::{
    host_now_ns, EventCamera, EventCameraInfo, FrameCamera, TriggerChannel,
};
use evshutter_rig::formats::date::utc_now_string;
use evshutter_rig::prophesee::{self, CameraOptions, PropheseeCamera};
use evshutter_rig::sequence::{EventSensor, Manifest};
use evshutter_rig::Geometry;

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
}

/// Opened devices and the manifest of the sequence they will fill.
pub struct Devices {
    pub events: Box<dyn EventCamera>,
    pub frames: Option<Box<dyn FrameCamera>>,
    pub manifest: Manifest,
}

impl DeviceSpec {
    /// Opens the devices. Errors name the file and what is wrong with it.
    pub fn open(&self) -> Result<Devices> {
        match self {
            Self::MockSequence { dir, replay } => {
                let rig = MockRig::from_sequence(dir, replay)
                    .with_context(|| format!("replaying {}", dir.display()))?;
                let mut manifest = rig.reader.manifest().clone();
                manifest.calibration = Default::default();
                stamp_provenance(&mut manifest, format!("mock replay of {}", dir.display()));
                Ok(Devices {
                    events: Box::new(rig.events),
                    frames: rig.frames.map(|f| Box::new(f) as Box<dyn FrameCamera>),
                    manifest,
                })
            }
            Self::MockStream {
                stream,
                chunks,
                geometry,
                pacing,
                faults,
            } => {
                let cam = open_stream(stream, chunks, *geometry, *pacing, faults.clone())?;
                let manifest = manifest_for(
                    cam.info(),
                    format!(
                        "mock replay of {} at the packet boundaries of {}",
                        stream.display(),
                        chunks.display()
                    ),
                );
                Ok(Devices {
                    events: Box::new(cam),
                    frames: None,
                    manifest,
                })
            }
            Self::UsbCamera { serial, options } => {
                let backend = prophesee::default_backend();
                let cam = prophesee::open_camera(&*backend, serial.as_deref(), options.clone())?;
                let manifest = manifest_for(
                    cam.info(),
                    format!("{} over USB ({})", cam.info().model, backend.name()),
                );
                Ok(Devices {
                    events: Box::new(cam),
                    frames: None,
                    manifest,
                })
            }
            Self::EmulatedCamera {
                file,
                chunks,
                config,
                options,
            } => {
                let emulated =
                    EmulatedCamera::from_file(file, chunks.as_deref(), (**config).clone())
                        .with_context(|| {
                            format!("loading the emulated camera's {}", file.display())
                        })?;
                let cam = PropheseeCamera::open(
                    emulated.transport(),
                    "emulated camera",
                    options.clone(),
                )?;
                let cut = chunks.as_ref().map_or_else(
                    || "128 KiB transfers".to_string(),
                    |c| format!("the packet sizes of {}", c.display()),
                );
                let manifest = manifest_for(
                    cam.info(),
                    format!(
                        "EVK4 driver on an emulated camera streaming {} at {cut}",
                        file.display()
                    ),
                );
                Ok(Devices {
                    events: Box::new(cam),
                    frames: None,
                    manifest,
                })
            }
        }
    }
}

/// The packet list beside an emulated camera's file: `NAME.chunks.txt` for `NAME.evt3`.
pub fn chunks_beside(file: &std::path::Path) -> Option<PathBuf> {
    let c = file.with_extension("chunks.txt");
    (c != file && c.is_file()).then_some(c)
}

/// The mock event camera of a raw stream; every EVT 3.0 trigger channel (0..=15) is an input,
/// since a stream does not say which ones its camera had.
pub fn open_stream(
    stream: &std::path::Path,
    chunks: &std::path::Path,
    geometry: Option<Geometry>,
    pacing: Pacing,
    faults: evshutter_mock::EventFaults,
) -> Result<MockEventCamera> {
    let source = ChunkedStream::load(stream, chunks)?;
    let channels = (0..16)
        .map(|id| TriggerChannel {
            id,
            name: format!("channel {id}"),
        })
        .collect();
    let clock = Arc::new(ReplayClock::new(pacing));
    Ok(MockEventCamera::from_chunks(
        source, geometry, channels, clock, faults,
    )?)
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
pub fn pacing_for_speed(speed: f64) -> Result<Pacing> {
    if speed == 0.0 {
        Ok(Pacing::AsFastAsPossible)
    } else if speed.is_finite() && speed > 0.0 {
        Ok(Pacing::RealTime { speed })
    } else {
        anyhow::bail!("--speed {speed}: must be 0 (as fast as possible) or a positive factor")
    }
}
