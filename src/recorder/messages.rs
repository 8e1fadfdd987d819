//! What the pipeline threads send each other.
use evshutter_rig::device::{Frame, RawPacket};
use evshutter_rig::events::{EventBuffer, TriggerEvent};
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

/// Decoder → synchroniser.
pub enum EventMsg {
    Batch {
        events: EventBuffer,
        triggers: Vec<TriggerEvent>,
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
