//! The recorder: records an event camera and a GS frame camera into a sequence
//! (`docs/format.md`), with back-pressure accounting, live counters and trigger sync.
//!
//! - [`record`] (`pipeline`): the threads and queues; returns a [`RecordReport`].
//! - the devices it records come from [`crate::acquire::devices`] (mock replays, the EVK4
//!   over USB or on an emulated camera, a rig description's cameras).
//! - [`replay_sequence`] (`replay`): plays a sequence through the mock devices and counts it.
//! - [`sequence_info`] (`info`): what a sequence holds, for `evshutter info`.
//! - [`stream_live`] (`live`): the same readers and decoder without writers, feeding a
//!   [`Tap`] (the preview without `--record`); [`RecordConfig::tap`] taps a recording.
//! - [`bench`]: recorder throughput against the disk, and window-read latency.
//! - [`RecordError`] (`error`): why one of these could not start or finish.
//!
//! Nothing acknowledged is lost: every count in [`Written`] is durable on disk when `record`
//! returns, and everything a device or writer lost is a [`evshutter_rig::sequence::LossRecord`]
//! in `losses.csv` and in the report.
//!
//! Recording a replay of a sequence through the mock devices, exactly as a live rig is
//! recorded (the mocks stand in for the cameras behind the same device traits):
//!
//! ```
//! use evshutter::mock::{MockRig, ReplayOptions};
//! use evshutter::acquire::recorder::{record, RecordConfig};
//! use evshutter::rig::sequence::{EventSensor, Manifest, SequenceReader, SequenceWriter};
//! use evshutter::rig::{EventBuffer, Geometry};
//!
//! let dir = tempfile::tempdir()?;
//! let (recorded, copy) = (dir.path().join("recorded"), dir.path().join("copy"));
//! // A recorded sequence (written directly here): 10,000 events of a 640×480 sensor.
//! let manifest = Manifest::new(EventSensor::new(Geometry::new(640, 480)), None);
//! let mut writer = SequenceWriter::create(&recorded, &manifest, Default::default())?;
//! let mut events = EventBuffer::new();
//! for i in 0..10_000u32 {
//!     events.push((i % 640) as u16, (i / 640) as u16, 1_000 + 5 * i as i64, i % 3 == 0);
//! }
//! writer.write_events(events.as_slice(), &[])?;
//! writer.finish()?;
//!
//! let rig = MockRig::from_sequence(&recorded, &ReplayOptions::default())?;
//! let recording = record(rig.events, rig.frames, &manifest, &copy, &RecordConfig::default())?;
//! assert_eq!(recording.report.error, None);
//! let (mut again, mut triggers) = (EventBuffer::new(), Vec::new());
//! SequenceReader::open(&copy)?.read_window(0, i64::MAX, &mut again, &mut triggers)?;
//! assert_eq!(again.t, events.t);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
pub(crate) mod context;
mod counters;
mod decode;
mod error;
mod exposures;
mod info;
mod live;
mod losses;
mod messages;
pub(crate) mod pipeline;
mod progress;
mod queue;
mod readers;
mod replay;
mod report;
mod synchroniser;
pub(crate) mod tap;
mod watermark;
mod writers;

pub use context::RecordConfig;
pub use counters::{CounterSnapshot, QueueSnapshot};
pub use error::RecordError;
pub use exposures::{
    stored_offset_hint, strobe_sync_config, ClockReport, FrameSyncReport, PeriodicReport,
    TriggerSyncReport,
};
pub use info::{sequence_info, SequenceInfo};
pub use live::{stream_live, LiveReport};
pub use pipeline::{record, Recording};
pub use readers::DeviceEnd;
pub use replay::{replay_sequence, ReplayReport};
pub use report::{EventDeviceReport, FrameDeviceReport, RecordReport, Written};
pub use tap::{tap, Tap, TapDrops, TapMsg};

/// Loss kinds the recorder writes to `losses.csv`.
pub mod loss_kinds {
    pub use super::losses::{
        DECODE, DISCONNECT, EDGE_MISSING, ENCODE_FAILED, EXPOSURE_PREDICTED, FRAME_DROPPED,
        FRAME_GAP, OVERFLOW, STALL, WRITE_FAILED,
    };
}
