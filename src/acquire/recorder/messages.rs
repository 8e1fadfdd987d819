//! What the pipeline threads send each other.
use evshutter_rig::device::{Frame, RawPacket};
use evshutter_rig::events::{EventBuffer, TriggerEvent};
use evshutter_rig::formats::ResyncPoint;
use evshutter_rig::sequence::{FrameMeta, LossRecord};

/// Event reader → decoder.
pub enum PacketMsg {
    Packet(RawPacket),
    /// The device lost data before the next packet (its ring was full, a transfer failed).
    Lost {
        packets: u64,
        bytes: Option<u64>,
        host_ns: i64,
    },
}

/// A camera packet's bytes, to be stored as they came (see `EventsWriter::write_live`).
pub struct LiveBytes {
    /// Whole words: the packet's bytes after a byte held back from the previous packet, without
    /// a trailing odd byte (held back for the next).
    pub bytes: Vec<u8>,
    /// The decoder's state before and after these bytes.
    pub before: Option<ResyncPoint>,
    pub after: Option<ResyncPoint>,
    /// No loss and no decoder reset since the previous packet.
    pub continuous: bool,
}

/// Decoder → synchroniser.
pub enum EventMsg {
    Batch {
        events: EventBuffer,
        triggers: Vec<TriggerEvent>,
        /// `None` when the events must be re-encoded (another format, a packet cut short).
        raw: Option<LiveBytes>,
    },
    Loss(LossRecord),
}

/// Frame reader → synchroniser.
pub enum FrameMsg {
    Frame(Frame),
    Loss(LossRecord),
}

/// Synchroniser → events writer.
pub enum WriterMsg {
    Events {
        events: EventBuffer,
        triggers: Vec<TriggerEvent>,
        raw: Option<LiveBytes>,
    },
    /// Sync everything so far, then raise the watermark to this number.
    Checkpoint(u64),
    Loss(LossRecord),
}

/// Synchroniser → frame encoder: a frame, committed after checkpoint `seq`.
pub struct EncodeJob {
    pub seq: u64,
    pub frame: Frame,
}

/// Frame encoder → frames writer.
pub struct Encoded {
    pub seq: u64,
    pub meta: FrameMeta,
    pub bytes: Result<Vec<u8>, String>,
}
