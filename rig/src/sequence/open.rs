//! Opening a sequence: every file checked, and whatever a stopped recording left recovered,
//! with each finding recorded as a [`RecoveryIssue`] (the rules are in `docs/format.md` §8).
use std::collections::HashSet;
use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use super::frames::{FrameRecord, FRAMES_DIR, FRAME_COLUMNS};
use super::index::{self, IndexEntry};
use super::losses::{LossRecord, LOSS_COLUMNS};
use super::manifest::{EventSensor, Manifest};
use super::recovery::{RecoveryIssue, RecoveryReport};
use super::table::{self, TableRead};
use super::triggers::{self, TRIGGER_COLUMNS};
use super::{EVENTS_FILE, FRAMES_FILE, INDEX_FILE, LOSSES_FILE, MANIFEST_FILE, TRIGGERS_FILE};
use crate::events::{EventBuffer, Geometry, TriggerEvent};
use crate::formats::evt3::Evt3Decoder;
use crate::formats::raw_header::RawHeader;
use crate::formats::{EventFormat, FormatError, StreamDecoder, TimePolicy};

/// Bytes decoded per step of a linear scan.
const SCAN_CHUNK: usize = 4 << 20;

/// What a linear scan of part of the stream found.
#[derive(Default)]
struct Scan {
    events: u64,
    triggers: u64,
    first: Option<i64>,
    last: Option<i64>,
}

/// What opening a sequence found and recovered: the files' contents a
/// [`super::SequenceReader`] serves.
pub(super) struct Contents {
    pub(super) dir: PathBuf,
    pub(super) manifest: Manifest,
    pub(super) report: RecoveryReport,
    pub(super) geometry: Geometry,
    pub(super) header_len: u64,
    /// `events.raw`'s time base (header `evshutter_time_base_us`), µs.
    pub(super) time_base: i64,
    /// End of the usable stream (a torn last byte excluded).
    pub(super) events_end: u64,
    pub(super) index: Vec<IndexEntry>,
    pub(super) triggers: Vec<TriggerEvent>,
    pub(super) frames: Vec<FrameRecord>,
    pub(super) losses: Vec<LossRecord>,
    pub(super) events_total: Option<u64>,
    pub(super) time_range: Option<(i64, i64)>,
}

pub(super) fn open(dir: &Path) -> Result<Contents, FormatError> {
    if !dir.is_dir() {
        return Err(FormatError::unusable(
            dir,
            "not a folder: a sequence is a folder",
        ));
    }
    let mut issues = Vec::new();
    let events_path = dir.join(EVENTS_FILE);
    let manifest_path = dir.join(MANIFEST_FILE);
    let manifest = if manifest_path.exists() {
        Some(Manifest::load(&manifest_path)?)
    } else {
        None
    };
    if !events_path.exists() {
        return Err(FormatError::unusable(
            dir,
            if manifest.is_some() {
                "events.raw is missing"
            } else {
                "not a sequence: neither sequence.toml nor events.raw"
            },
        ));
    }
    let (header_len, geometry, time_base, file_len) = read_events_header(&events_path)?;
    let manifest = match manifest {
        Some(m) => {
            if m.event_sensor.geometry() != geometry {
                return Err(FormatError::invalid(
                    &manifest_path,
                    0,
                    "event_sensor width x height",
                    m.event_sensor.geometry(),
                    format!("events.raw's header says {geometry}"),
                ));
            }
            m
        }
        None => {
            issues.push(RecoveryIssue::ManifestMissing);
            Manifest::new(EventSensor::new(geometry), None)
        }
    };
    let complete = manifest.status.complete;
    if !complete {
        issues.push(RecoveryIssue::Incomplete);
    }
    let torn = (file_len - header_len) % 2;
    if torn != 0 {
        issues.push(RecoveryIssue::EventsTornWord { bytes: torn });
    }
    let events_end = file_len - torn;
    if let Some(recorded) = manifest
        .status
        .events_raw_bytes
        .filter(|&r| complete && r > file_len)
    {
        issues.push(RecoveryIssue::EventsShorter {
            recorded,
            found: file_len,
        });
    }

    let loaded = index::load(&dir.join(INDEX_FILE), header_len, events_end);
    if let Some(reason) = loaded.unusable.clone() {
        issues.push(RecoveryIssue::IndexUnusable { reason });
    }
    if loaded.torn_bytes > 0 {
        issues.push(RecoveryIssue::IndexTorn {
            bytes: loaded.torn_bytes,
        });
    }
    if let Some((first, reason)) = loaded.bad_record.clone() {
        issues.push(RecoveryIssue::IndexRecordsDropped {
            first,
            count: loaded.dropped_records,
            reason,
        });
    }
    let index = loaded.entries;
    if let Some(recorded) = manifest.status.index_entries {
        if complete && (index.len() as u64) < recorded {
            issues.push(RecoveryIssue::IndexShorter {
                recorded,
                found: index.len() as u64,
            });
        }
    }
    let checkpoint = index::last_checkpoint(&index).copied();

    let mut reader = Contents {
        dir: dir.to_path_buf(),
        manifest,
        report: RecoveryReport::default(),
        geometry,
        header_len,
        time_base,
        events_end,
        index,
        triggers: Vec::new(),
        frames: Vec::new(),
        losses: Vec::new(),
        events_total: None,
        time_range: None,
    };
    reader.recover_events(complete, &mut issues)?;
    reader.read_triggers(complete, checkpoint.as_ref(), &mut issues)?;
    reader.read_frames(complete, &mut issues)?;
    reader.read_losses(&mut issues)?;
    reader.report = RecoveryReport {
        complete,
        issues,
        durable_until_us: checkpoint.map(|e| e.t_us),
    };
    Ok(reader)
}

impl Contents {
    pub(super) fn events_path(&self) -> PathBuf {
        self.dir.join(EVENTS_FILE)
    }

    /// `events.raw`, opened and positioned at byte `from`.
    pub(super) fn open_stream(&self, from: u64) -> Result<File, FormatError> {
        let path = self.events_path();
        let mut file = File::open(&path).map_err(|e| FormatError::io(&path, e))?;
        file.seek(SeekFrom::Start(from))
            .map_err(|e| FormatError::io(&path, e))?;
        Ok(file)
    }

    /// A decoder of `events.raw` from index point `entry` (`None`: from the start).
    pub(super) fn decoder_at(&self, entry: Option<&IndexEntry>) -> Evt3Decoder {
        match entry {
            Some(e) => Evt3Decoder::resume_at(Some(self.geometry), TimePolicy::Monotonic, e.t_us),
            None => Evt3Decoder::new(Some(self.geometry), TimePolicy::Monotonic)
                .with_time_base(self.time_base),
        }
    }

    /// Reads bytes `from..to` of `events.raw` in steps of at most `step` bytes, handing each to
    /// `each`, until `to` or until `each` returns `false`.
    pub(super) fn read_steps(
        &self,
        from: u64,
        to: u64,
        step: usize,
        mut each: impl FnMut(&[u8]) -> bool,
    ) -> Result<(), FormatError> {
        let mut file = self.open_stream(from)?;
        // Small steps: the buffer stays in the allocator's reused memory (no fresh pages per
        // call).
        let mut buf = vec![0u8; ((to - from) as usize).min(step)];
        let mut pos = from;
        while pos < to {
            let n = ((to - pos) as usize).min(buf.len());
            file.read_exact(&mut buf[..n])
                .map_err(|e| FormatError::io(&self.events_path(), e))?;
            pos += n as u64;
            if !each(&buf[..n]) {
                break;
            }
        }
        Ok(())
    }

    /// Totals and time range: from the complete manifest, else by decoding the first chunk and
    /// the unindexed tail (cost: the tail, at most one checkpoint interval for a recording that
    /// stopped; the whole file only if the index is gone).
    fn recover_events(
        &mut self,
        complete: bool,
        issues: &mut Vec<RecoveryIssue>,
    ) -> Result<(), FormatError> {
        let status = &self.manifest.status;
        let shorter = issues
            .iter()
            .any(|i| matches!(i, RecoveryIssue::EventsShorter { .. }));
        if complete && !shorter {
            self.events_total = status.events;
            self.time_range = status.t_first_us.zip(status.t_last_us);
            return Ok(());
        }
        let last = self.index.last().copied();
        let from = last.map_or(self.header_len, |e| e.offset);
        let tail = self.scan(last.as_ref(), from, self.events_end)?;
        let before = last.map_or((0, 0), |e| (e.events_before, e.triggers_before));
        self.events_total = Some(before.0 + tail.events);
        let bytes = self.events_end - from;
        if bytes > 0 && last.is_some() {
            issues.push(RecoveryIssue::EventsUnindexedTail {
                from_offset: from,
                bytes,
                events: tail.events,
                triggers: tail.triggers,
            });
        }
        let t_last = tail.last.max(last.map(|e| e.t_us));
        let t_first = match (last, self.index.first()) {
            // The tail is the whole stream.
            (None, _) => tail.first,
            (Some(_), Some(first)) => self
                .scan(None, self.header_len, first.offset)?
                .first
                .or(Some(first.t_us)),
            (Some(_), None) => None,
        };
        self.time_range = t_first.zip(t_last);
        Ok(())
    }

    /// Counts and time range of `from..to` of `events.raw`, decoded in steps (nothing is kept,
    /// so even a whole file without index costs no memory).
    fn scan(&self, entry: Option<&IndexEntry>, from: u64, to: u64) -> Result<Scan, FormatError> {
        let mut out = Scan::default();
        if from >= to {
            return Ok(out);
        }
        let mut decoder = self.decoder_at(entry);
        let (mut events, mut triggers) = (EventBuffer::new(), Vec::new());
        self.read_steps(from, to, SCAN_CHUNK, |bytes| {
            events.clear();
            triggers.clear();
            decoder.decode(bytes, &mut events, &mut triggers);
            out.events += events.len() as u64;
            out.triggers += triggers.len() as u64;
            let first = [events.t.first().copied(), triggers.first().map(|t| t.t)];
            let last = [events.t.last().copied(), triggers.last().map(|t| t.t)];
            out.first = out.first.or(first.into_iter().flatten().min());
            out.last = out.last.max(last.into_iter().flatten().max());
            true
        })?;
        Ok(out)
    }

    fn read_triggers(
        &mut self,
        complete: bool,
        checkpoint: Option<&IndexEntry>,
        issues: &mut Vec<RecoveryIssue>,
    ) -> Result<(), FormatError> {
        let path = self.dir.join(TRIGGERS_FILE);
        if !path.exists() {
            issues.push(RecoveryIssue::FileMissing {
                file: TRIGGERS_FILE,
            });
            return Ok(());
        }
        let mut rows = Vec::new();
        let read = table::read(&path, &TRIGGER_COLUMNS, |row| {
            rows.push(triggers::from_row(row)?);
            Ok(())
        })?;
        table_issues(TRIGGERS_FILE, &read, issues);
        let expected = if complete {
            self.manifest.status.triggers
        } else {
            checkpoint.map(|e| e.triggers_before)
        };
        if let Some(expected) = expected.filter(|&e| e > read.rows) {
            issues.push(RecoveryIssue::RowsMissing {
                file: TRIGGERS_FILE,
                expected,
                found: read.rows,
            });
        }
        self.triggers = rows;
        Ok(())
    }

    fn read_frames(
        &mut self,
        complete: bool,
        issues: &mut Vec<RecoveryIssue>,
    ) -> Result<(), FormatError> {
        let path = self.dir.join(FRAMES_FILE);
        if !path.exists() {
            issues.push(RecoveryIssue::FileMissing { file: FRAMES_FILE });
            return Ok(());
        }
        let mut rows = Vec::new();
        let read = table::read(&path, &FRAME_COLUMNS, |row| {
            rows.push((row.line, FrameRecord::from_row(row)?));
            Ok(())
        })?;
        table_issues(FRAMES_FILE, &read, issues);
        if let Some(expected) = self
            .manifest
            .status
            .frames
            .filter(|&e| complete && e > read.rows)
        {
            issues.push(RecoveryIssue::RowsMissing {
                file: FRAMES_FILE,
                expected,
                found: read.rows,
            });
        }
        let mut named = HashSet::new();
        for (line, record) in rows {
            named.insert(record.file.clone());
            let reason = match std::fs::metadata(self.dir.join(&record.file)) {
                Err(_) => Some("is missing".to_string()),
                Ok(m) if m.len() != record.file_bytes => Some(format!(
                    "has {} bytes, the row records {} (not whole)",
                    m.len(),
                    record.file_bytes
                )),
                Ok(_) => None,
            };
            match reason {
                Some(reason) => issues.push(RecoveryIssue::FrameDropped {
                    line,
                    frame_id: record.frame_id,
                    file: record.file,
                    reason,
                }),
                None => self.frames.push(record),
            }
        }
        let frames_dir = self.dir.join(FRAMES_DIR);
        if let Ok(entries) = std::fs::read_dir(&frames_dir) {
            let mut orphans: Vec<(String, u64)> = entries
                .flatten()
                .filter_map(|e| {
                    let name = format!("{FRAMES_DIR}/{}", e.file_name().to_string_lossy());
                    let len = e.metadata().map_or(0, |m| m.len());
                    (!named.contains(&name)).then_some((name, len))
                })
                .collect();
            orphans.sort();
            for (file, bytes) in orphans {
                issues.push(RecoveryIssue::OrphanFrameFile { file, bytes });
            }
        }
        Ok(())
    }

    fn read_losses(&mut self, issues: &mut Vec<RecoveryIssue>) -> Result<(), FormatError> {
        let path = self.dir.join(LOSSES_FILE);
        if !path.exists() {
            issues.push(RecoveryIssue::FileMissing { file: LOSSES_FILE });
            return Ok(());
        }
        let mut rows = Vec::new();
        let read = table::read(&path, &LOSS_COLUMNS, |row| {
            rows.push(LossRecord::from_row(row)?);
            Ok(())
        })?;
        table_issues(LOSSES_FILE, &read, issues);
        self.losses = rows;
        Ok(())
    }
}

fn table_issues(file: &'static str, read: &TableRead, issues: &mut Vec<RecoveryIssue>) {
    if read.header_torn {
        issues.push(RecoveryIssue::TableHeaderTorn { file });
    } else if let Some(t) = &read.torn {
        issues.push(RecoveryIssue::TableTornLine {
            file,
            line: t.line,
            bytes: t.bytes,
        });
    }
}

/// (header length, geometry, time base, file length) of `events.raw`; it must be EVT 3.0 with a
/// geometry.
fn read_events_header(path: &Path) -> Result<(u64, Geometry, i64, u64), FormatError> {
    let mut probe = Vec::new();
    let file_len = File::open(path)
        .and_then(|f| {
            let len = f.metadata()?.len();
            f.take(64 << 10).read_to_end(&mut probe)?;
            Ok(len)
        })
        .map_err(|e| FormatError::io(path, e))?;
    let header = RawHeader::parse(&probe);
    let described = header
        .describe()
        .map_err(|reason| FormatError::unusable(path, reason))?;
    match described {
        Some(d) if d.format == EventFormat::Evt3 => match d.geometry {
            Some(g) => {
                let base = header
                    .time_base_us(EventFormat::Evt3)
                    .map_err(|reason| FormatError::unusable(path, reason.to_string()))?;
                Ok((header.len as u64, g, base, file_len))
            }
            None => Err(FormatError::unusable(
                path,
                "the header gives no sensor geometry",
            )),
        },
        Some(d) => Err(FormatError::invalid(
            path,
            0,
            "format",
            d.format,
            "a sequence's events.raw is EVT 3.0",
        )),
        None => Err(FormatError::unusable(
            path,
            "no Prophesee header naming the format: not a sequence's events.raw",
        )),
    }
}
