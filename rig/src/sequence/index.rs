//! `events.idx`: the seek index of `events.raw`.
//!
//! Each entry marks a byte offset of `events.raw` where the EVT 3.0 encoder had just been
//! resynchronised ([`crate::formats::evt3::Evt3Encoder::force_resync`]): the words that follow
//! restate TIME_HIGH, TIME_LOW and EVT_ADDR_Y, so a decoder started there with
//! [`crate::formats::evt3::Evt3Decoder::resume_at`]`(entry.t_us)` decodes exactly what a decoder
//! that read the whole file would. With one entry every few ms of event time (and every few
//! hundred KiB), the events of a time window cost a read proportional to the window.
//!
//! Layout (little-endian): a 16-byte header (`EVSHIDX1`, version u32 = 1, record size u32 =
//! 40), then fixed-size records: `t_us` i64, `offset` u64, `events_before` u64,
//! `triggers_before` u64, `kind` u32 (1 = periodic, 2 = checkpoint), CRC-32 of the first 36
//! bytes u32. Records are appended while recording, so a crash leaves a valid prefix; a torn or
//! zero-filled tail fails the length or CRC check and is dropped by the reader.
use std::path::Path;

pub(crate) const MAGIC: &[u8; 8] = b"EVSHIDX1";
pub(crate) const VERSION: u32 = 1;
pub(crate) const HEADER_BYTES: usize = 16;
pub(crate) const RECORD_BYTES: usize = 40;

const KIND_PERIODIC: u32 = 1;
const KIND_CHECKPOINT: u32 = 2;

/// One resume point of `events.raw`.
///
/// Invariants: every event and trigger before `offset` has `t ≤ t_us`, every one after has
/// `t ≥ t_us`; `events_before` CD events and `triggers_before` triggers come before `offset`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct IndexEntry {
    /// The time the decoder holds at `offset`, µs on the event clock.
    pub t_us: i64,
    /// Byte offset in `events.raw` (header included).
    pub offset: u64,
    pub events_before: u64,
    pub triggers_before: u64,
    /// A checkpoint: `events.raw` and `triggers.csv` were synced to disk up to here before this
    /// entry was written.
    pub checkpoint: bool,
}

impl IndexEntry {
    pub(crate) fn encode(&self) -> [u8; RECORD_BYTES] {
        let mut r = [0u8; RECORD_BYTES];
        r[0..8].copy_from_slice(&self.t_us.to_le_bytes());
        r[8..16].copy_from_slice(&self.offset.to_le_bytes());
        r[16..24].copy_from_slice(&self.events_before.to_le_bytes());
        r[24..32].copy_from_slice(&self.triggers_before.to_le_bytes());
        let kind = if self.checkpoint {
            KIND_CHECKPOINT
        } else {
            KIND_PERIODIC
        };
        r[32..36].copy_from_slice(&kind.to_le_bytes());
        let crc = crc32fast::hash(&r[..36]);
        r[36..40].copy_from_slice(&crc.to_le_bytes());
        r
    }

    pub(crate) fn decode(r: &[u8]) -> Result<Self, String> {
        let u64_at = |i: usize| u64::from_le_bytes(r[i..i + 8].try_into().unwrap_or([0; 8]));
        let u32_at = |i: usize| u32::from_le_bytes(r[i..i + 4].try_into().unwrap_or([0; 4]));
        if r.len() != RECORD_BYTES {
            return Err(format!(
                "record of {} bytes, expected {RECORD_BYTES}",
                r.len()
            ));
        }
        let crc = crc32fast::hash(&r[..36]);
        if crc != u32_at(36) {
            return Err(format!(
                "CRC {:08x} does not match the record's {:08x} (torn or overwritten)",
                crc,
                u32_at(36)
            ));
        }
        let checkpoint = match u32_at(32) {
            KIND_PERIODIC => false,
            KIND_CHECKPOINT => true,
            other => return Err(format!("unknown entry kind {other}")),
        };
        Ok(Self {
            t_us: u64_at(0) as i64,
            offset: u64_at(8),
            events_before: u64_at(16),
            triggers_before: u64_at(24),
            checkpoint,
        })
    }
}

pub(crate) fn header() -> [u8; HEADER_BYTES] {
    let mut h = [0u8; HEADER_BYTES];
    h[..8].copy_from_slice(MAGIC);
    h[8..12].copy_from_slice(&VERSION.to_le_bytes());
    h[12..16].copy_from_slice(&(RECORD_BYTES as u32).to_le_bytes());
    h
}

/// What reading `events.idx` gave: the usable entries and what was dropped, and why.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct LoadedIndex {
    pub entries: Vec<IndexEntry>,
    /// The index cannot be used at all (missing, wrong magic or version); the reader falls back
    /// to decoding from the start of `events.raw`.
    pub unusable: Option<String>,
    /// Bytes at the end that form no whole record.
    pub torn_bytes: u64,
    /// The first record that failed its checks, and why; it and every record after it are
    /// dropped.
    pub bad_record: Option<(u64, String)>,
    /// Records dropped from the first bad one on (including it).
    pub dropped_records: u64,
}

/// Reads the index at `path` against `events.raw` of `events_len` bytes whose stream starts at
/// `body_start`. Never fails: everything unusable is reported in the result.
pub(crate) fn load(path: &Path, body_start: u64, events_len: u64) -> LoadedIndex {
    let bytes = match std::fs::read(path) {
        Ok(b) => b,
        Err(e) => {
            return LoadedIndex {
                unusable: Some(format!("cannot read {}: {e}", path.display())),
                ..LoadedIndex::default()
            }
        }
    };
    parse(&bytes, body_start, events_len)
}

pub(crate) fn parse(bytes: &[u8], body_start: u64, events_len: u64) -> LoadedIndex {
    let mut out = LoadedIndex::default();
    if bytes.len() < HEADER_BYTES {
        out.unusable = Some(format!(
            "{} bytes: shorter than the {HEADER_BYTES}-byte header (torn at creation)",
            bytes.len()
        ));
        return out;
    }
    if &bytes[..8] != MAGIC {
        out.unusable = Some("wrong magic: not an evshutter seek index".into());
        return out;
    }
    let version = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
    let record = u32::from_le_bytes([bytes[12], bytes[13], bytes[14], bytes[15]]);
    if version != VERSION || record as usize != RECORD_BYTES {
        out.unusable = Some(format!(
            "version {version} with {record}-byte records: this reader knows version {VERSION} with {RECORD_BYTES}-byte records"
        ));
        return out;
    }
    let body = &bytes[HEADER_BYTES..];
    out.torn_bytes = (body.len() % RECORD_BYTES) as u64;
    let records = body.len() / RECORD_BYTES;
    for (i, r) in body.chunks_exact(RECORD_BYTES).enumerate() {
        let checked = IndexEntry::decode(r)
            .and_then(|e| check_order(&e, out.entries.last(), body_start, events_len).map(|()| e));
        match checked {
            Ok(e) => out.entries.push(e),
            Err(reason) => {
                out.bad_record = Some((i as u64, reason));
                out.dropped_records = (records - i) as u64;
                break;
            }
        }
    }
    out
}

fn check_order(
    e: &IndexEntry,
    prev: Option<&IndexEntry>,
    body_start: u64,
    events_len: u64,
) -> Result<(), String> {
    if e.t_us < 0 {
        return Err(format!("t_us = {} is negative", e.t_us));
    }
    if e.offset < body_start || !(e.offset - body_start).is_multiple_of(2) {
        return Err(format!(
            "offset = {} is not a word boundary of the stream (which starts at byte {body_start})",
            e.offset
        ));
    }
    if e.offset > events_len {
        return Err(format!(
            "offset = {} lies beyond the end of events.raw ({events_len} bytes)",
            e.offset
        ));
    }
    if let Some(p) = prev {
        if e.offset <= p.offset
            || e.t_us < p.t_us
            || e.events_before < p.events_before
            || e.triggers_before < p.triggers_before
        {
            return Err(format!(
                "entry (t_us {}, offset {}, events {}, triggers {}) does not follow the previous one (t_us {}, offset {}, events {}, triggers {})",
                e.t_us, e.offset, e.events_before, e.triggers_before, p.t_us, p.offset, p.events_before, p.triggers_before
            ));
        }
    }
    Ok(())
}

/// The byte range of `events.raw` that holds every event with `t0 ≤ t < t1`, with the decoder
/// time at its start (`None`: start of the stream, decode from scratch). `end = None` means to
/// the end of the file.
pub(crate) fn window(
    entries: &[IndexEntry],
    t0: i64,
    t1: i64,
) -> (Option<&IndexEntry>, Option<&IndexEntry>) {
    // The last entry strictly before t0: everything before it has t ≤ its t < t0.
    let start = entries.partition_point(|e| e.t_us < t0);
    let start = start.checked_sub(1).map(|i| &entries[i]);
    // First entry at or after t1: everything after it is ≥ its t ≥ t1.
    let end = entries.partition_point(|e| e.t_us < t1);
    let end = entries.get(end);
    (start, end)
}

/// The last checkpoint entry.
pub(crate) fn last_checkpoint(entries: &[IndexEntry]) -> Option<&IndexEntry> {
    entries.iter().rev().find(|e| e.checkpoint)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn e(t_us: i64, offset: u64) -> IndexEntry {
        IndexEntry {
            t_us,
            offset,
            events_before: offset,
            triggers_before: 0,
            checkpoint: offset.is_multiple_of(4),
        }
    }

    fn file(entries: &[IndexEntry]) -> Vec<u8> {
        let mut b = header().to_vec();
        for x in entries {
            b.extend_from_slice(&x.encode());
        }
        b
    }

    #[test]
    fn records_round_trip_and_torn_tails_are_dropped() {
        let entries = [e(10, 102), e(20, 200), e(20, 302)];
        let mut b = file(&entries);
        let got = parse(&b, 100, 1000);
        assert_eq!(got.entries, entries);
        assert_eq!((got.torn_bytes, got.bad_record), (0, None));

        b.extend_from_slice(&e(30, 400).encode()[..17]);
        let got = parse(&b, 100, 1000);
        assert_eq!((got.entries.len(), got.torn_bytes), (3, 17));

        let mut zeroed = file(&entries);
        zeroed.extend_from_slice(&[0; RECORD_BYTES]);
        let got = parse(&zeroed, 100, 1000);
        assert_eq!(got.entries.len(), 3);
        assert_eq!(got.dropped_records, 1);
        assert!(got.bad_record.unwrap().1.contains("CRC"));
    }

    #[test]
    fn bad_order_and_offsets_stop_the_index() {
        let got = parse(&file(&[e(10, 102), e(5, 200), e(30, 300)]), 100, 1000);
        assert_eq!(got.entries.len(), 1);
        assert_eq!(got.dropped_records, 2);
        let got = parse(&file(&[e(10, 102), e(20, 2000)]), 100, 1000);
        assert_eq!(got.entries.len(), 1);
        assert!(got.bad_record.unwrap().1.contains("beyond"));
        assert!(parse(b"nonsense-header!", 0, 0).unusable.is_some());
        assert!(parse(b"EVS", 0, 0).unusable.is_some());
    }

    #[test]
    fn window_brackets() {
        let entries = [e(10, 102), e(20, 200), e(20, 302), e(40, 400)];
        let (s, end) = window(&entries, 20, 30);
        assert_eq!(s.map(|x| x.offset), Some(102));
        assert_eq!(end.map(|x| x.offset), Some(400));
        let (s, end) = window(&entries, 0, 10);
        assert_eq!((s, end.map(|x| x.offset)), (None, Some(102)));
        let (s, end) = window(&entries, 41, 50);
        assert_eq!((s.map(|x| x.offset), end), (Some(400), None));
    }
}
