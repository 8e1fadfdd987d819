//! `triggers.csv`: the trigger edges again, as text, for tools that do not decode EVT 3.0.
//!
//! The edges are also in `events.raw` (EVT 3.0 EXT_TRIGGER words), which stays the reference;
//! the columns are those of [`crate::formats::csv`]'s trigger files (`t,channel,rising`), so
//! [`crate::formats::csv::CsvReader::open_triggers`] reads a complete `triggers.csv` too.
use crate::events::TriggerEvent;
use crate::formats::FormatError;

use super::table::Row;

/// The columns of `triggers.csv`, in order.
pub const TRIGGER_COLUMNS: [&str; 3] = ["t", "channel", "rising"];

pub(crate) fn push_row(out: &mut Vec<u8>, t: &TriggerEvent) {
    let mut b = itoa::Buffer::new();
    out.extend_from_slice(b.format(t.t).as_bytes());
    out.push(b',');
    out.extend_from_slice(b.format(t.channel).as_bytes());
    out.extend_from_slice(if t.rising { b",1\n" } else { b",0\n" });
}

pub(crate) fn from_row(row: &Row<'_>) -> Result<TriggerEvent, FormatError> {
    let rising = match row.text(2).trim() {
        "1" => true,
        "0" => false,
        _ => return Err(row.invalid(2, "expected 1 (rising) or 0 (falling)")),
    };
    Ok(TriggerEvent {
        t: row.parse(0)?,
        channel: row.parse(1)?,
        rising,
    })
}
