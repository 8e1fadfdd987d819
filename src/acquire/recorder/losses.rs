//! Turning what devices report into [`LossRecord`]s, in one place, so every kind of loss has
//! one name in `losses.csv` and in the report.
use evshutter_rig::device::host_now_ns;
use evshutter_rig::sequence::LossRecord;

pub const OVERFLOW: &str = "overflow";
pub const FRAME_DROPPED: &str = "frame_dropped";
pub const DISCONNECT: &str = "disconnect";
pub const STALL: &str = "stall";
pub const EDGE_MISSING: &str = "edge_missing";
pub const EXPOSURE_PREDICTED: &str = "exposure_predicted";
pub const FRAME_GAP: &str = "frame_gap";
pub const DECODE: &str = "decode";
pub const ENCODE_FAILED: &str = "encode_failed";
pub const WRITE_FAILED: &str = "write_failed";

pub fn loss(source: &str, kind: &str, count: u64, detail: impl Into<String>) -> LossRecord {
    LossRecord {
        host_ns: Some(host_now_ns()),
        t_us: None,
        source: source.into(),
        kind: kind.into(),
        count,
        bytes: None,
        detail: detail.into(),
    }
}
