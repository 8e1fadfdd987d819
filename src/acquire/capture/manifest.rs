//! The manifest of a captured sequence: the sensors as the devices report them, the wiring and
//! shutter as the rig description states them.
use evshutter_rig::device::{host_now_ns, EventCamera, FrameCamera};
use evshutter_rig::formats::date::utc_now_string;
use evshutter_rig::sequence::{EventSensor, FrameSensor, Manifest, RigInfo, Status};

use crate::acquire::rigfile::{FrameBackend, RigDescription, Shutter};

/// The manifest for a capture of `rig`. With `recorded` (a replay) the recorded sensor facts
/// are kept and the description's wiring and settings laid over them.
pub fn capture_manifest<E: EventCamera, F: FrameCamera>(
    rig: &RigDescription,
    events: &E,
    frames: Option<&F>,
    recorded: Option<&Manifest>,
    source: &str,
) -> Manifest {
    let mut m = match recorded {
        Some(r) => {
            let mut m = r.clone();
            m.status = Status::default();
            m.calibration = Default::default();
            m.simulation = Default::default();
            m
        }
        None => {
            let info = events.info();
            let mut sensor = EventSensor::new(info.geometry);
            sensor.model = info.model.clone();
            sensor.serial = info.serial.clone();
            sensor.system_id = info.system_id;
            let frame_sensor = frames.map(|f| {
                let info = f.info();
                let layout = f.frame_layout();
                let mut s = FrameSensor::new(layout.width, layout.height, layout.format);
                s.model = info.model.clone();
                s.serial = info.serial.clone();
                s
            });
            Manifest::new(sensor, frame_sensor)
        }
    };
    m.event_sensor.biases = rig.event_camera.biases.clone();
    m.rig = match &rig.trigger {
        Some(t) => RigInfo {
            name: rig.name.clone(),
            description: rig.description.clone(),
            strobe_channel: Some(t.event_channel),
            strobe_active_low: t.active_low,
            strobe_start_delay_us: t.start_delay_us,
            strobe_end_delay_us: t.end_delay_us,
        },
        None => RigInfo {
            name: rig.name.clone(),
            description: rig.description.clone(),
            ..RigInfo::default()
        },
    };
    if let (Some(f), Some(sensor)) = (frames, m.frame_sensor.as_mut()) {
        let settings = f.settings();
        sensor.exposure_us = Some(settings.exposure_us);
        sensor.frame_rate_hz = Some(settings.frame_rate_hz);
        let spec = &rig.frame_camera;
        if let Some(p) = spec.pixel_format.raw_bayer_pattern(spec.store) {
            sensor.bayer_pattern = Some(p.name().to_string());
        }
        match spec.shutter {
            Shutter::Global => {}
            Shutter::Rolling { readout_us } => {
                sensor.shutter = Some("rolling".into());
                sensor.readout_us = Some(readout_us);
            }
        }
        if spec.backend == FrameBackend::V4l2 && recorded.is_none() {
            if let Some(c) = m.clocks.iter_mut().find(|c| c.name == sensor.clock) {
                c.description =
                    "host CLOCK_MONOTONIC: V4L2 buffer timestamps, moved to the frame's row-0 exposure start"
                        .into();
            }
        }
    }
    m.provenance.created = utc_now_string();
    m.provenance.software = format!("evshutter {}", env!("CARGO_PKG_VERSION"));
    m.provenance.source = source.to_string();
    m.provenance.host_start_ns = Some(host_now_ns());
    m
}
