//! A whole mock rig from a recorded sequence: event and frame cameras on one replay clock.
use std::path::Path;
use std::sync::Arc;

use evshutter_rig::device::{DeviceError, EventCameraInfo, TriggerChannel};
use evshutter_rig::formats::EventFormat;
use evshutter_rig::sequence::SequenceReader;

use crate::event_camera::MockEventCamera;
use crate::faults::{EventFaults, FrameFaults};
use crate::frame_camera::MockFrameCamera;
use crate::pacing::{Pacing, ReplayClock};
use crate::source::SequenceSource;

/// How a sequence is replayed.
#[derive(Clone, Debug, PartialEq)]
pub struct ReplayOptions {
    pub pacing: Pacing,
    /// Largest packet cut from `events.raw` (packets also end at index entries, so they span
    /// at most one index interval of event time).
    pub packet_bytes: usize,
    /// Frames the consumer may hold at once before the camera drops frames.
    pub frame_buffers: usize,
    pub event_faults: EventFaults,
    pub frame_faults: FrameFaults,
}

impl Default for ReplayOptions {
    fn default() -> Self {
        Self {
            pacing: Pacing::AsFastAsPossible,
            packet_bytes: 64 << 10,
            frame_buffers: 16,
            event_faults: EventFaults::default(),
            frame_faults: FrameFaults::default(),
        }
    }
}

/// The two cameras of a replayed rig.
pub struct MockRig {
    pub events: MockEventCamera,
    /// `None` for an events-only sequence.
    pub frames: Option<MockFrameCamera>,
    pub reader: Arc<SequenceReader>,
}

impl MockRig {
    /// Opens the sequence at `dir` (recovering it if the recording stopped) and builds cameras
    /// that replay it. Both are due on one timeline: event packets at their last event's time,
    /// frames at their exposure end.
    pub fn from_sequence(dir: &Path, options: &ReplayOptions) -> Result<Self, DeviceError> {
        let name = format!("mock rig ({})", dir.display());
        let reader = SequenceReader::open(dir).map_err(|e| DeviceError::data(&name, e))?;
        let reader = Arc::new(reader);
        let clock = Arc::new(ReplayClock::new(options.pacing));
        let first_frame = reader
            .frames()
            .iter()
            .filter_map(|f| f.exposure.map(|w| w.start))
            .min();
        let origin_us = [reader.time_range().map(|r| r.0), first_frame]
            .into_iter()
            .flatten()
            .min()
            .unwrap_or(0);
        let m = reader.manifest();
        let host_origin_ns = m
            .provenance
            .host_start_ns
            .or_else(|| reader.frames().first().and_then(|f| f.host_ns))
            .unwrap_or(0);
        let mut ids: Vec<u8> = reader.triggers().iter().map(|t| t.channel).collect();
        ids.extend(m.rig.strobe_channel);
        ids.sort_unstable();
        ids.dedup();
        let channels = ids
            .into_iter()
            .map(|id| TriggerChannel {
                id,
                name: if Some(id) == m.rig.strobe_channel {
                    "strobe".into()
                } else {
                    format!("channel {id}")
                },
            })
            .collect();
        let info = EventCameraInfo {
            name: format!("mock event camera ({})", dir.display()),
            model: format!(
                "replay of {}",
                if m.event_sensor.model.is_empty() {
                    "an event camera"
                } else {
                    &m.event_sensor.model
                }
            ),
            serial: m.event_sensor.serial.clone(),
            geometry: reader.geometry(),
            format: EventFormat::Evt3,
            system_id: m.event_sensor.system_id,
            time_base_us: reader.time_base_us(),
        };
        let source = SequenceSource::new(&reader, options.packet_bytes, origin_us, host_origin_ns)
            .map_err(|e| DeviceError::data(&info.name, e))?;
        let events = MockEventCamera::new(
            info,
            Box::new(source),
            channels,
            Arc::clone(&clock),
            options.event_faults.clone(),
        )?;
        let frames = if m.frame_sensor.is_some() {
            Some(MockFrameCamera::new(
                Arc::clone(&reader),
                clock,
                origin_us,
                host_origin_ns,
                options.frame_buffers,
                options.frame_faults.clone(),
            )?)
        } else {
            None
        };
        Ok(Self {
            events,
            frames,
            reader,
        })
    }
}
