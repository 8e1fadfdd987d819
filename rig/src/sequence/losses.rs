//! `losses.csv`: data the recording knows it lost, as the recorder reported it (device
//! overflows, dropped frames, full queues), so a reader can tell "nothing happened here" from
//! "data was lost here".
//!
//! Columns (v1): `host_ns, t_us, source, kind, count, bytes, detail`; `host_ns`, `t_us` and
//! `bytes` may be empty; commas and line ends in text are replaced.
use crate::formats::FormatError;

use super::table::{clean_text, Row};

/// The columns of `losses.csv`, in order.
pub const LOSS_COLUMNS: [&str; 7] = [
    "host_ns", "t_us", "source", "kind", "count", "bytes", "detail",
];

/// One reported loss (serialised as is in `record`'s JSON report).
#[derive(Clone, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct LossRecord {
    /// Host time of the report, ns.
    pub host_ns: Option<i64>,
    /// Where on the event clock, if known, µs.
    pub t_us: Option<i64>,
    /// Which part lost it (`events`, `frames`, `recorder`, …).
    pub source: String,
    /// What kind of loss (`overflow`, `frame_dropped`, `queue_full`, …).
    pub kind: String,
    /// How many items (packets, frames, events).
    pub count: u64,
    pub bytes: Option<u64>,
    pub detail: String,
}

impl LossRecord {
    pub(crate) fn to_row(&self, out: &mut String) {
        use std::fmt::Write;
        let opt = |v: Option<i64>| v.map_or(String::new(), |v| v.to_string());
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{}",
            opt(self.host_ns),
            opt(self.t_us),
            clean_text(&self.source),
            clean_text(&self.kind),
            self.count,
            self.bytes.map_or(String::new(), |b| b.to_string()),
            clean_text(&self.detail)
        );
    }

    pub(crate) fn from_row(row: &Row<'_>) -> Result<Self, FormatError> {
        Ok(Self {
            host_ns: row.parse_opt(0)?,
            t_us: row.parse_opt(1)?,
            source: row.text(2).to_string(),
            kind: row.text(3).to_string(),
            count: row.parse(4)?,
            bytes: row.parse_opt(5)?,
            detail: row.text(6).to_string(),
        })
    }
}
