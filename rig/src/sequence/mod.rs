//! The sequence format: one recording of the rig (events, triggers, GS frames) as a folder that
//! other tools open, that survives a crash at any point, and whose events of any time window
//! are read in time proportional to the window. `docs/format.md` is the specification.
//!
//! ```text
//! SEQ/
//!   sequence.toml   manifest: format_version, rig, sensors, clocks, provenance, [calibration],
//!                   and the completion marker [status] complete = true (written last)
//!   events.raw      EVT 3.0 with a Prophesee `%` header (Metavision, OpenEB, faery open it);
//!                   CD events and trigger edges on the event clock
//!   events.idx      seek index: resume points of events.raw (time, byte offset, counts)
//!   events.sums     CRC-32 per MiB block of events.raw (written when the recording finishes)
//!   triggers.csv    the trigger edges again as text: t,channel,rising
//!   frames.csv      one row per frame: id, exposure start/end (event clock), device and host
//!                   timestamps, file, file size
//!   frames/         000000.png … (8/16-bit grey/RGB) or 000000.exr (f32)
//!   losses.csv      losses the recorder reported (device overflows, dropped frames, …)
//! ```
//!
//! Writing ([`SequenceWriter`]) is append-only with syncs at commit points (every frame, every
//! checkpoint of the event stream); reading ([`SequenceReader`]) recovers whatever a stopped
//! recording left and lists what it found in a [`RecoveryReport`].
mod durable;
mod edit;
mod events_writer;
mod frames;
mod frames_writer;
mod image_file;
mod index;
mod losses;
mod manifest;
mod open;
mod reader;
mod recovery;
mod shared;
mod sums;
mod table;
mod triggers;
mod verify;
mod writer;
mod writer_options;

pub use durable::{write_atomic, write_new_file, Durability};
pub use edit::{update_exposures, update_manifest};
pub use events_writer::{EventCounts, EventsWriter, LiveChunk};
pub use frames::{FrameMeta, FrameRecord, FRAMES_DIR, FRAME_COLUMNS};
pub use frames_writer::FramesWriter;
pub use image_file::{decode_image, encode_image, EncodeError, FrameFileFormat, PngCompression};
pub use index::IndexEntry;
pub use losses::{LossRecord, LOSS_COLUMNS};
pub use manifest::{
    ClockDomain, Digests, EventSensor, FrameSensor, Manifest, Provenance, RigInfo, Status,
    FORMAT_NAME, FORMAT_VERSION,
};
pub use reader::{SequenceReader, WindowRead};
pub use recovery::{RecoveryIssue, RecoveryReport};
pub use sums::{BadBlock, BlockSums, SumsCheck, BLOCK_BYTES, SUMS_FILE};
pub use table::TornLine;
pub use triggers::TRIGGER_COLUMNS;
pub use verify::{AfterCheckpoint, Verification};
pub use writer::SequenceWriter;
pub use writer_options::WriterOptions;

/// The manifest.
pub const MANIFEST_FILE: &str = "sequence.toml";
/// The event stream.
pub const EVENTS_FILE: &str = "events.raw";
/// The seek index of the event stream.
pub const INDEX_FILE: &str = "events.idx";
pub const TRIGGERS_FILE: &str = "triggers.csv";
pub const FRAMES_FILE: &str = "frames.csv";
pub const LOSSES_FILE: &str = "losses.csv";
