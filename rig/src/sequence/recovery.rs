//! What a reader found missing, torn or inconsistent in a sequence, and what it did about it.
//!
//! Opening a sequence never silently drops anything: every record it could not use, and every
//! sign that the recording did not finish, is listed here.
use std::fmt;

/// One thing the reader found and worked around.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum RecoveryIssue {
    /// The manifest has no completion marker: the recording stopped before it finished (crash,
    /// kill, full disk, device error). Data after the last checkpoint may be missing.
    Incomplete,
    /// There is no `sequence.toml`; a minimal manifest was rebuilt from the `events.raw`
    /// header.
    ManifestMissing,
    /// A file of the sequence is missing.
    FileMissing { file: &'static str },
    /// `events.raw` ends in the middle of a 16-bit word; those bytes are ignored.
    EventsTornWord { bytes: u64 },
    /// `events.raw` is shorter than the complete manifest records: data was lost after the
    /// recording finished (copy error, truncation).
    EventsShorter { recorded: u64, found: u64 },
    /// Bytes after the last index entry, decoded linearly (a recording that stopped leaves an
    /// unindexed tail; nothing in it is lost, window reads in it just cost more).
    EventsUnindexedTail {
        from_offset: u64,
        bytes: u64,
        events: u64,
        triggers: u64,
    },
    /// The index cannot be used at all; window reads decode from the start.
    IndexUnusable { reason: String },
    /// The index ends in a partial record.
    IndexTorn { bytes: u64 },
    /// Index records from `first` on failed their checks and were dropped.
    IndexRecordsDropped {
        first: u64,
        count: u64,
        reason: String,
    },
    /// The complete manifest records more index entries than were found.
    IndexShorter { recorded: u64, found: u64 },
    /// A table's header line is missing or torn (the file was cut right after creation).
    TableHeaderTorn { file: &'static str },
    /// A table ends in an unterminated line, which was dropped.
    TableTornLine {
        file: &'static str,
        line: u64,
        bytes: u64,
    },
    /// A `frames.csv` row whose file is missing or not whole; the frame was dropped.
    FrameDropped {
        line: u64,
        frame_id: u64,
        file: String,
        reason: String,
    },
    /// A file in `frames/` that no row names: the frame being written when the recording
    /// stopped.
    OrphanFrameFile { file: String, bytes: u64 },
    /// Fewer rows in a table than the manifest (complete) or the last checkpoint records.
    RowsMissing {
        file: &'static str,
        expected: u64,
        found: u64,
    },
}

impl fmt::Display for RecoveryIssue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Incomplete => write!(
                f,
                "the recording did not finish (no completion marker in sequence.toml): data after the last checkpoint may be missing"
            ),
            Self::ManifestMissing => write!(
                f,
                "sequence.toml is missing: sensor facts rebuilt from the events.raw header"
            ),
            Self::FileMissing { file } => write!(f, "{file} is missing"),
            Self::EventsTornWord { bytes } => {
                write!(f, "events.raw ends with {bytes} byte(s) of a torn word, ignored")
            }
            Self::EventsShorter { recorded, found } => write!(
                f,
                "events.raw has {found} bytes but the complete manifest records {recorded}: {} bytes lost",
                recorded.saturating_sub(*found)
            ),
            Self::EventsUnindexedTail {
                from_offset,
                bytes,
                events,
                triggers,
            } => write!(
                f,
                "events.raw: {bytes} bytes after the last index entry (byte {from_offset}) decoded linearly: {events} events, {triggers} triggers recovered"
            ),
            Self::IndexUnusable { reason } => {
                write!(f, "events.idx unusable ({reason}): window reads decode from the start")
            }
            Self::IndexTorn { bytes } => {
                write!(f, "events.idx ends with a torn record of {bytes} bytes, dropped")
            }
            Self::IndexRecordsDropped {
                first,
                count,
                reason,
            } => write!(
                f,
                "events.idx: {count} record(s) from record {first} dropped ({reason})"
            ),
            Self::IndexShorter { recorded, found } => write!(
                f,
                "events.idx has {found} entries but the complete manifest records {recorded}"
            ),
            Self::TableHeaderTorn { file } => {
                write!(f, "{file}: header line missing or torn; no rows")
            }
            Self::TableTornLine { file, line, bytes } => write!(
                f,
                "{file}: line {line} is torn ({bytes} bytes without a line end), dropped"
            ),
            Self::FrameDropped {
                line,
                frame_id,
                file,
                reason,
            } => write!(
                f,
                "frames.csv line {line}: frame {frame_id} dropped: {file} {reason}"
            ),
            Self::OrphanFrameFile { file, bytes } => write!(
                f,
                "{file} ({bytes} bytes) has no frames.csv row (frame being written when the recording stopped), ignored"
            ),
            Self::RowsMissing {
                file,
                expected,
                found,
            } => write!(
                f,
                "{file} has {found} rows, {expected} were recorded: {} lost",
                expected.saturating_sub(*found)
            ),
        }
    }
}

/// Everything [`super::SequenceReader::open`] found and worked around.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct RecoveryReport {
    /// The manifest carries the completion marker.
    pub complete: bool,
    pub issues: Vec<RecoveryIssue>,
    /// Event time of the last checkpoint: everything up to it was synced to disk before the
    /// checkpoint was recorded.
    pub durable_until_us: Option<i64>,
}

impl RecoveryReport {
    /// A finished sequence in which nothing was missing or repaired.
    pub fn is_clean(&self) -> bool {
        self.complete && self.issues.is_empty()
    }

    /// One line per issue, for a user.
    pub fn lines(&self) -> Vec<String> {
        self.issues.iter().map(|i| i.to_string()).collect()
    }

    /// Frames dropped because their file was missing or not whole.
    pub fn frames_dropped(&self) -> usize {
        self.issues
            .iter()
            .filter(|i| matches!(i, RecoveryIssue::FrameDropped { .. }))
            .count()
    }
}
