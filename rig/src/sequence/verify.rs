//! Verifying a sequence end to end: `events.raw` against `events.sums`, the whole stream decoded
//! and checked for time that runs backwards or leaves the recorded range, and every count of
//! the manifest against the files. Opening a sequence trusts a complete manifest (so a window
//! read costs the window); this is the check that proves that trust was deserved.
use std::io::Read;

use super::index;
use super::reader::SequenceReader;
use super::recovery::RecoveryIssue;
use super::sums::{self, SumsCheck};
use crate::events::EventBuffer;
use crate::formats::evt3::Evt3Decoder;
use crate::formats::{DecodeStats, FormatError, StreamDecoder, TimePolicy};

const CHUNK: usize = 4 << 20;

/// What was found in the stream after the last checkpoint of a recording that stopped: data
/// the recorder had written but not yet made durable. It reads back (it is in the file), but
/// nothing guarantees it is whole, and a recording killed at that moment lost what it still
/// held in memory beyond it.
#[derive(Clone, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct AfterCheckpoint {
    /// The checkpoint's time and byte offset (`None`: the recording stopped before its first).
    pub checkpoint_t_us: Option<i64>,
    pub checkpoint_offset: Option<u64>,
    /// Bytes, CD events and triggers in `events.raw` after the checkpoint (a torn last word
    /// included in the bytes).
    pub bytes: u64,
    pub events: u64,
    pub triggers: u64,
}

/// The result of [`SequenceReader::verify`].
#[derive(Clone, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct Verification {
    /// Integrity failures: each one means the sequence is not what was recorded.
    pub problems: Vec<String>,
    /// Facts worth a look that are not failures (decoder counters of a camera's own stream).
    pub notes: Vec<String>,
    /// Blocks checked against `events.sums` (`None`: no sums file).
    pub blocks_checked: Option<u64>,
    pub events: u64,
    pub on_events: u64,
    pub triggers: u64,
    pub t_first_us: Option<i64>,
    pub t_last_us: Option<i64>,
    pub after_checkpoint: Option<AfterCheckpoint>,
}

impl Verification {
    pub fn ok(&self) -> bool {
        self.problems.is_empty()
    }
}

impl SequenceReader {
    /// Checks `events.raw` against `events.sums` (cost: one sequential read of the file).
    /// `Ok(None)` where there are no sums (a recording that stopped, or an older writer).
    pub fn check_sums(&self) -> Result<Option<SumsCheck>, FormatError> {
        match sums::load(&self.contents.dir)? {
            Some(s) => sums::check(&self.events_path(), &s).map(Some),
            None => Ok(None),
        }
    }

    /// The integrity failures a reader must not silently work around in a complete sequence:
    /// checksum failures, and a stream whose size differs from the manifest's. Empty for a
    /// sequence that stopped (its recovery report says what is missing).
    pub fn integrity_problems(&self) -> Result<Vec<String>, FormatError> {
        let mut out = Vec::new();
        if !self.contents.report.complete {
            return Ok(out);
        }
        for issue in &self.contents.report.issues {
            if matches!(
                issue,
                RecoveryIssue::EventsShorter { .. }
                    | RecoveryIssue::IndexShorter { .. }
                    | RecoveryIssue::IndexRecordsDropped { .. }
                    | RecoveryIssue::IndexUnusable { .. }
                    | RecoveryIssue::IndexTorn { .. }
                    | RecoveryIssue::EventsTornWord { .. }
                    | RecoveryIssue::RowsMissing { .. }
                    | RecoveryIssue::FileMissing { .. }
            ) {
                out.push(format!("{}: {issue}", self.contents.dir.display()));
            }
        }
        let file_len = std::fs::metadata(self.events_path())
            .map_err(|e| FormatError::io(&self.events_path(), e))?
            .len();
        if let Some(recorded) = self.contents.manifest.status.events_raw_bytes {
            if recorded != file_len {
                out.push(format!(
                    "{}: events_raw_bytes = {recorded} in sequence.toml, but events.raw has {file_len} bytes",
                    self.contents.dir.display()
                ));
            }
        }
        if let Some(c) = self.check_sums()? {
            for p in c.problems() {
                out.push(format!("{}: {p}", self.contents.dir.display()));
            }
        }
        Ok(out)
    }

    /// Everything: [`SequenceReader::integrity_problems`], the whole stream decoded (time must
    /// not run backwards, and in a complete sequence must stay within the manifest's
    /// `t_first_us ..= t_last_us`), the manifest's counts against what was decoded and found,
    /// and for a recording that stopped, what lies after its last checkpoint.
    pub fn verify(&self) -> Result<Verification, FormatError> {
        let mut v = Verification {
            problems: self.integrity_problems()?,
            ..Verification::default()
        };
        let sums = self.check_sums()?;
        v.blocks_checked = sums.as_ref().map(|c| c.blocks);
        if self.contents.report.complete && sums.is_none() {
            v.notes.push(
                "no events.sums: the stream's bytes cannot be checked (a writer older than the checksums)"
                    .into(),
            );
        }
        let stats = self.decode_all(&mut v)?;
        let complete = self.contents.report.complete;
        let m = &self.contents.manifest.status;
        if stats.time_regressions > 0 {
            v.problems.push(format!(
                "{}: time runs backwards {} times in the stream (by up to {} µs): corrupt time words",
                self.events_path().display(),
                stats.time_regressions,
                stats.max_time_regression_us
            ));
        }
        for a in stats.anomalies() {
            if !a.contains("backwards") && !a.contains("regress") {
                v.notes.push(format!("decoder: {a}"));
            }
        }
        if complete {
            let dir = self.contents.dir.display();
            let mut problems = Vec::new();
            let mut differs = |key: &str, recorded: Option<String>, found: String| {
                if let Some(r) = recorded.filter(|r| *r != found) {
                    problems.push(format!(
                        "{dir}: sequence.toml [status] {key} = {r}, but the files hold {found}"
                    ));
                }
            };
            differs(
                "events",
                m.events.map(|x| x.to_string()),
                v.events.to_string(),
            );
            differs(
                "on_events",
                m.on_events.map(|x| x.to_string()),
                v.on_events.to_string(),
            );
            differs(
                "triggers",
                m.triggers.map(|x| x.to_string()),
                v.triggers.to_string(),
            );
            let first = [v.t_first_us].into_iter().flatten().min();
            differs(
                "t_first_us",
                m.t_first_us.map(|x| x.to_string()),
                first.map_or("no events".into(), |t| t.to_string()),
            );
            differs(
                "t_last_us",
                m.t_last_us.map(|x| x.to_string()),
                v.t_last_us.map_or("no events".into(), |t| t.to_string()),
            );
            differs(
                "index_entries",
                m.index_entries.map(|x| x.to_string()),
                self.contents.index.len().to_string(),
            );
            let rows = self.contents.frames.len() as u64 + self.dropped_frames() as u64;
            differs("frames", m.frames.map(|x| x.to_string()), rows.to_string());
            differs(
                "losses",
                m.losses.map(|x| x.to_string()),
                self.contents.losses.len().to_string(),
            );
            for issue in &self.contents.report.issues {
                if let RecoveryIssue::FrameDropped { .. } = issue {
                    problems.push(format!("{dir}: {issue}"));
                }
            }
            v.problems.extend(problems);
        } else {
            let cp = index::last_checkpoint(&self.contents.index).copied();
            let (offset, events, triggers) = cp.map_or((self.contents.header_len, 0, 0), |e| {
                (e.offset, e.events_before, e.triggers_before)
            });
            let file_len = std::fs::metadata(self.events_path())
                .map_err(|e| FormatError::io(&self.events_path(), e))?
                .len();
            v.after_checkpoint = Some(AfterCheckpoint {
                checkpoint_t_us: cp.map(|e| e.t_us),
                checkpoint_offset: cp.map(|e| e.offset),
                bytes: file_len.saturating_sub(offset),
                events: v.events.saturating_sub(events),
                triggers: v.triggers.saturating_sub(triggers),
            });
        }
        Ok(v)
    }

    fn dropped_frames(&self) -> usize {
        self.contents
            .report
            .issues
            .iter()
            .filter(|i| matches!(i, RecoveryIssue::FrameDropped { .. }))
            .count()
    }

    /// Decodes the whole stream, counting into `v` and checking each chunk's times against
    /// the complete manifest's range (one bad time word is enough to push later events out).
    fn decode_all(&self, v: &mut Verification) -> Result<DecodeStats, FormatError> {
        let path = self.events_path();
        let range = self
            .contents
            .manifest
            .status
            .t_first_us
            .zip(self.contents.manifest.status.t_last_us);
        let range = range.filter(|_| self.contents.report.complete);
        let mut decoder = Evt3Decoder::new(Some(self.contents.geometry), TimePolicy::Monotonic);
        let mut file = self.contents.open_stream(self.contents.header_len)?;
        let mut buf = vec![0u8; CHUNK];
        let (mut events, mut triggers) = (EventBuffer::new(), Vec::new());
        let mut pos = self.contents.header_len;
        let (mut outside, mut first_outside) = (0u64, None);
        while pos < self.contents.events_end {
            let n = ((self.contents.events_end - pos) as usize).min(buf.len());
            file.read_exact(&mut buf[..n])
                .map_err(|e| FormatError::io(&path, e))?;
            pos += n as u64;
            events.clear();
            triggers.clear();
            decoder.decode(&buf[..n], &mut events, &mut triggers);
            v.events += events.len() as u64;
            v.on_events += events.on.iter().filter(|&&o| o).count() as u64;
            v.triggers += triggers.len() as u64;
            let times = events.t.iter().copied().chain(triggers.iter().map(|t| t.t));
            for t in times {
                v.t_first_us = Some(v.t_first_us.map_or(t, |f| f.min(t)));
                v.t_last_us = Some(v.t_last_us.map_or(t, |l| l.max(t)));
                if let Some((lo, hi)) = range {
                    if t < lo || t > hi {
                        outside += 1;
                        first_outside.get_or_insert(t);
                    }
                }
            }
        }
        if let (Some((lo, hi)), Some(t)) = (range, first_outside) {
            v.problems.push(format!(
                "{}: {outside} events or triggers lie outside the recorded time range {lo} ..= {hi} µs (the first at {t} µs): a time word of the stream is corrupt",
                path.display()
            ));
        }
        Ok(decoder.stats().clone())
    }
}
