//! Writing `events.raw` (EVT 3.0 with a Prophesee header), its seek index and `triggers.csv`.
use std::sync::Arc;

use super::durable::AppendFile;
use super::index::{self, IndexEntry};
use super::shared::Shared;
use super::triggers;
use super::{LossRecord, EVENTS_FILE, INDEX_FILE, TRIGGERS_FILE};
use crate::events::{EventSlice, Geometry, StreamSummary, TriggerEvent};
use crate::formats::evt3::{Evt3Encoder, MAX_GAP_US};
use crate::formats::raw_header::{RawHeader, TIME_BASE_KEY};
use crate::formats::{EventFormat, FormatError, Restatement, ResyncPoint, StreamEncoder};

/// Times at or beyond this cannot come from a sensor (146 000 years of µs), and refusing them
/// keeps every sum and difference of times in range.
const MAX_TIME_US: i64 = 1 << 62;

/// Digits of the time base in `events.raw`'s header: written as zeros when the sequence is
/// created, overwritten in place by the first event's time base (i64 has at most 19 digits).
const TIME_BASE_DIGITS: usize = 19;

/// Totals of the event stream written so far.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EventCounts {
    pub events: u64,
    pub on_events: u64,
    pub triggers: u64,
    /// Earliest / latest time of any event or trigger, µs.
    pub t_first_us: Option<i64>,
    pub t_last_us: Option<i64>,
    /// Bytes of `events.raw`, header included.
    pub raw_bytes: u64,
    pub index_entries: u64,
}

/// The event half of a sequence writer: CD events and triggers, time-sorted across calls.
///
/// Events are EVT 3.0-encoded into `events.raw`; every `index_interval_us` of event time (or
/// `index_interval_bytes`) the encoder is resynchronised and an index entry appended; every
/// `checkpoint_interval_us`, and on [`EventsWriter::checkpoint`], `events.raw` and
/// `triggers.csv` are synced and a checkpoint entry written after them.
pub struct EventsWriter {
    pub(super) shared: Arc<Shared>,
    raw: AppendFile,
    idx: AppendFile,
    triggers_csv: AppendFile,
    encoder: Evt3Encoder,
    geometry: Geometry,
    header_len: u64,
    buf: Vec<u8>,
    csv: Vec<u8>,
    last_entry_offset: u64,
    next_index_t: i64,
    next_checkpoint_t: i64,
    counts: EventCounts,
    summary: Option<StreamSummary>,
    /// Set after an I/O error: the files' state is unknown, so nothing more is written.
    failed: Option<String>,
    /// `Some` while the end of `events.raw` is a camera's bytes stored as they came
    /// ([`EventsWriter::write_live`]): the live decoder's state there.
    live_tail: Option<ResyncPoint>,
    /// Byte offset of the time base's digits in the header, until the first data fixed it.
    time_base_at: Option<u64>,
}

/// A camera packet for [`EventsWriter::write_live`]: its bytes and what the live decoder made
/// of them.
#[derive(Clone, Copy, Debug)]
pub struct LiveChunk<'a> {
    /// Whole EVT 3.0 words, exactly the bytes the decoder consumed for `events` and `triggers`
    /// (a word split across packets belongs to the packet that completes it).
    pub bytes: &'a [u8],
    pub events: EventSlice<'a>,
    pub triggers: &'a [TriggerEvent],
    /// The decoder's state before these bytes, and after them.
    pub before: Option<ResyncPoint>,
    pub after: Option<ResyncPoint>,
    /// These bytes directly follow the previous chunk's in the camera's stream (no loss, no
    /// decoder reset in between).
    pub continuous: bool,
}

impl EventsWriter {
    pub(super) fn create(shared: Arc<Shared>) -> Result<Self, FormatError> {
        let dir = &shared.dir;
        let durability = shared.options.durability;
        let sensor = &shared.manifest.event_sensor;
        let geometry = sensor.geometry();
        let mut base = RawHeader::default();
        if !sensor.serial.is_empty() {
            base.set("serial_number", sensor.serial.clone());
        }
        if let Some(id) = sensor.system_id {
            base.set("system_ID", id.to_string());
        }
        base.set("evshutter_sequence", super::FORMAT_VERSION.to_string());
        let mut header = RawHeader::for_stream(EventFormat::Evt3, geometry, Some(&base));
        header.set(TIME_BASE_KEY, "0".repeat(TIME_BASE_DIGITS));
        let header = header.to_bytes();
        let key = format!("% {TIME_BASE_KEY} ");
        let time_base_at = header
            .windows(key.len())
            .position(|w| w == key.as_bytes())
            .map(|p| (p + key.len()) as u64);
        let mut raw = AppendFile::create(&dir.join(EVENTS_FILE), durability, 1 << 20)?;
        raw.write(&header)?;
        let mut idx = AppendFile::create(&dir.join(INDEX_FILE), durability, 1 << 14)?;
        idx.write(&index::header())?;
        let mut triggers_csv = AppendFile::create(&dir.join(TRIGGERS_FILE), durability, 1 << 16)?;
        triggers_csv.write(format!("{}\n", triggers::TRIGGER_COLUMNS.join(",")).as_bytes())?;
        for f in [&mut raw, &mut idx, &mut triggers_csv] {
            f.sync()?;
        }
        let header_len = header.len() as u64;
        let summary = shared.options.digests.then(StreamSummary::new);
        Ok(Self {
            shared,
            raw,
            idx,
            triggers_csv,
            encoder: Evt3Encoder::new(),
            geometry,
            header_len,
            buf: Vec::with_capacity(1 << 20),
            csv: Vec::new(),
            last_entry_offset: header_len,
            next_index_t: 0,
            next_checkpoint_t: 0,
            counts: EventCounts {
                raw_bytes: header_len,
                ..EventCounts::default()
            },
            summary,
            failed: None,
            live_tail: None,
            time_base_at,
        })
    }

    /// Stores a camera packet's EVT 3.0 bytes as they came instead of re-encoding its events,
    /// which costs a copy instead of an encode. Index points fall between packets, where the
    /// decoder's state is restated ([`ResyncPoint`]). Returns `Ok(false)`, writing nothing, when
    /// the packet cannot be stored so (the state before it is unknown, it does not continue the
    /// stream stored so far, or it ends inside a word): then store its events with
    /// [`EventsWriter::write`], which stays exact.
    pub fn write_live(&mut self, chunk: &LiveChunk<'_>) -> Result<bool, FormatError> {
        self.check_usable()?;
        let Some(after) = chunk.after else {
            return Ok(false);
        };
        let joins = self.live_tail.is_some() && chunk.continuous;
        let restate = match chunk.before.and_then(|b| b.words.map(|w| (b, w))) {
            _ if joins => None,
            Some(bw) => Some(bw),
            None => return Ok(false),
        };
        if !chunk.bytes.len().is_multiple_of(2) {
            return Ok(false);
        }
        self.validate(chunk.events, chunk.triggers)?;
        let result = self.write_live_valid(chunk, restate, after);
        self.poison_on_error(result)?;
        Ok(true)
    }

    fn write_live_valid(
        &mut self,
        chunk: &LiveChunk<'_>,
        restate: Option<(ResyncPoint, Restatement)>,
        after: ResyncPoint,
    ) -> Result<(), FormatError> {
        let started = self.last_time().is_some();
        if let Some((before, words)) = restate {
            // The file's decoder state (from the encoder or an earlier live section) is
            // replaced by the camera's.
            self.write_words(words.as_slice())?;
            self.live_tail = Some(before);
        }
        let first = [chunk.events.t.first(), chunk.triggers.first().map(|t| &t.t)]
            .into_iter()
            .flatten()
            .min()
            .copied();
        if let Some(next_t) = first {
            self.place_due(next_t, started)?;
        }
        self.raw.write(chunk.bytes)?;
        self.account(chunk.events, chunk.triggers)?;
        self.live_tail = Some(after);
        Ok(())
    }

    /// Before writing data that starts at `next_t`: a checkpoint or an index entry if one is
    /// due (by event time or by bytes since the last entry); on the first data, the schedule.
    fn place_due(&mut self, next_t: i64, started: bool) -> Result<(), FormatError> {
        let opts = self.shared.options;
        if !started {
            self.next_index_t = next_t.saturating_add(opts.index_interval_us);
            self.next_checkpoint_t = next_t.saturating_add(opts.checkpoint_interval_us);
        } else if next_t >= self.next_checkpoint_t {
            self.checkpoint_inner()?;
            self.next_index_t = next_t.saturating_add(opts.index_interval_us);
            self.next_checkpoint_t = next_t.saturating_add(opts.checkpoint_interval_us);
        } else if next_t >= self.next_index_t
            || self.raw.len() - self.last_entry_offset >= opts.index_interval_bytes
        {
            self.place_entry(false)?;
            self.next_index_t = next_t.saturating_add(opts.index_interval_us);
        }
        Ok(())
    }

    fn write_words(&mut self, words: &[u16]) -> Result<(), FormatError> {
        let mut bytes = [0u8; 8];
        for (i, w) in words.iter().take(4).enumerate() {
            bytes[2 * i..2 * i + 2].copy_from_slice(&w.to_le_bytes());
        }
        self.raw.write(&bytes[..2 * words.len().min(4)])
    }

    /// The time a decoder holds at the end of the stream written so far.
    fn last_time(&self) -> Option<i64> {
        match self.live_tail {
            Some(p) => Some(p.t_us),
            None => self.encoder.time_us(),
        }
    }

    /// Appends events and triggers. Each list must be sorted by time and start no earlier than
    /// everything written before; coordinates must lie on the sensor and trigger channels be
    /// 0..=15. A refused call writes nothing.
    pub fn write(
        &mut self,
        events: EventSlice<'_>,
        triggers: &[TriggerEvent],
    ) -> Result<(), FormatError> {
        self.check_usable()?;
        self.validate(events, triggers)?;
        let result = self.write_valid(events, triggers);
        self.poison_on_error(result)
    }

    fn write_valid(
        &mut self,
        events: EventSlice<'_>,
        triggers: &[TriggerEvent],
    ) -> Result<(), FormatError> {
        let opts = self.shared.options;
        if let Some(tail) = self.live_tail.take() {
            self.encoder.continue_at(tail.t_us);
        }
        let (n, m) = (events.len(), triggers.len());
        // Sub-chunks hold at most this many events (an event costs at most 8 bytes), so index
        // entries are at most about two byte intervals apart.
        let cap = (opts.index_interval_bytes as usize / 8).max(1);
        let (mut i, mut k) = (0, 0);
        loop {
            let next_t = match (events.t.get(i), triggers.get(k)) {
                (Some(&a), Some(b)) => a.min(b.t),
                (Some(&a), None) => a,
                (None, Some(b)) => b.t,
                (None, None) => break,
            };
            let started = self.last_time().is_some();
            self.place_due(next_t, started)?;
            let limit = self.next_index_t.min(self.next_checkpoint_t);
            let j_cap = n.min(i + cap);
            let j = i + events.t[i..j_cap].partition_point(|&t| t < limit);
            let trigger_bound = if j < n { limit.min(events.t[j]) } else { limit };
            let kk = k + triggers[k..].partition_point(|t| t.t < trigger_bound);
            self.encode(events.range(i, j), &triggers[k..kk])?;
            i = j;
            k = kk;
        }
        debug_assert!(i == n && k == m);
        Ok(())
    }

    fn encode(
        &mut self,
        events: EventSlice<'_>,
        triggers: &[TriggerEvent],
    ) -> Result<(), FormatError> {
        self.buf.clear();
        let path = self.raw.path().to_path_buf();
        self.encoder
            .encode(events, triggers, &mut self.buf)
            .map_err(|e| FormatError::encode(&path, e))?;
        self.fix_time_base()?;
        self.raw.write(&self.buf)?;
        self.account(events, triggers)
    }

    /// Once the encoder has set the stream's time base (at the first time), writes it into the
    /// header's reserved digits; it is durable with the next checkpoint, which syncs the file
    /// before any record says the events after it are.
    fn fix_time_base(&mut self) -> Result<(), FormatError> {
        let Some(base) = self.encoder.time_base_us() else {
            return Ok(());
        };
        if let Some(at) = self.time_base_at.take() {
            if base != 0 {
                let digits = format!("{base:0width$}", width = TIME_BASE_DIGITS);
                self.raw.overwrite_at(at, digits.as_bytes())?;
            }
        }
        Ok(())
    }

    /// Counts what was stored and writes the triggers' CSV rows.
    fn account(
        &mut self,
        events: EventSlice<'_>,
        triggers: &[TriggerEvent],
    ) -> Result<(), FormatError> {
        if !triggers.is_empty() {
            self.csv.clear();
            for t in triggers {
                triggers::push_row(&mut self.csv, t);
            }
            self.triggers_csv.write(&self.csv)?;
        }
        let c = &mut self.counts;
        c.events += events.len() as u64;
        c.on_events += events.on.iter().filter(|&&on| on).count() as u64;
        c.triggers += triggers.len() as u64;
        let first = [events.t.first(), triggers.first().map(|t| &t.t)];
        let last = [events.t.last(), triggers.last().map(|t| &t.t)];
        if let Some(&t) = first.into_iter().flatten().min() {
            c.t_first_us.get_or_insert(t);
        }
        if let Some(&t) = last.into_iter().flatten().max() {
            c.t_last_us = Some(c.t_last_us.map_or(t, |p| p.max(t)));
        }
        c.raw_bytes = self.raw.len();
        if let Some(s) = &mut self.summary {
            s.add_events(events);
            s.add_triggers(triggers);
        }
        Ok(())
    }

    /// Appends an index entry at the current end of the stream and makes that a resume point:
    /// the encoder restates its state before its next word, or — after a camera's bytes — the
    /// decoder's state is restated at once.
    fn place_entry(&mut self, checkpoint: bool) -> Result<(), FormatError> {
        let (t_us, restate) = match self.live_tail {
            Some(p) => match p.words {
                Some(words) => (p.t_us, Some(words)),
                // Inside a word: no resume point here.
                None => return Ok(()),
            },
            None => match self.encoder.time_us() {
                Some(t) => (t, None),
                None => return Ok(()),
            },
        };
        let offset = self.raw.len();
        if offset == self.last_entry_offset {
            return Ok(());
        }
        match restate {
            Some(words) => self.write_words(words.as_slice())?,
            None => self.encoder.force_resync(),
        }
        let entry = IndexEntry {
            t_us,
            offset,
            events_before: self.counts.events,
            triggers_before: self.counts.triggers,
            checkpoint,
        };
        self.idx.write(&entry.encode())?;
        self.last_entry_offset = offset;
        self.counts.index_entries += 1;
        Ok(())
    }

    /// Makes everything written so far durable: syncs `events.raw` and `triggers.csv`, then
    /// writes and syncs a checkpoint entry. What was written before a checkpoint survives a
    /// crash after it.
    pub fn checkpoint(&mut self) -> Result<(), FormatError> {
        self.check_usable()?;
        let result = self.checkpoint_inner();
        self.poison_on_error(result)
    }

    fn checkpoint_inner(&mut self) -> Result<(), FormatError> {
        self.raw.sync()?;
        self.triggers_csv.sync()?;
        self.place_entry(true)?;
        self.idx.sync()
    }

    /// Records a loss in `losses.csv` (synced at once).
    pub fn note_loss(&self, loss: &LossRecord) -> Result<(), FormatError> {
        self.shared.note_loss(loss)
    }

    pub fn counts(&self) -> EventCounts {
        self.counts
    }

    /// Bytes of the Prophesee header at the start of `events.raw`.
    pub fn header_len(&self) -> u64 {
        self.header_len
    }

    pub(super) fn close(mut self) -> Result<(EventCounts, Option<StreamSummary>), FormatError> {
        self.checkpoint()?;
        // The final checkpoint may append words (a restated decoder state): count them.
        self.counts.raw_bytes = self.raw.len();
        Ok((self.counts, self.summary.take()))
    }

    fn check_usable(&self) -> Result<(), FormatError> {
        match &self.failed {
            Some(why) => Err(FormatError::unusable(
                self.raw.path(),
                format!("an earlier write failed ({why}); the writer stopped, the sequence is readable up to its last checkpoint"),
            )),
            None => Ok(()),
        }
    }

    fn poison_on_error(&mut self, result: Result<(), FormatError>) -> Result<(), FormatError> {
        if let Err(e) = &result {
            self.failed = Some(e.to_string());
        }
        result
    }

    fn validate(
        &self,
        events: EventSlice<'_>,
        triggers: &[TriggerEvent],
    ) -> Result<(), FormatError> {
        let path = self.raw.path();
        let offset = self.raw.len();
        let base = self.counts.events;
        let bad = |field: String, value: &dyn ToString, reason: String| {
            Err(FormatError::invalid(
                path,
                offset,
                field,
                value.to_string(),
                reason,
            ))
        };
        let n = events.t.len();
        if events.x.len() != n || events.y.len() != n || events.on.len() != n {
            return bad(
                "event columns".into(),
                &format!(
                    "t {n}, x {}, y {}, on {}",
                    events.x.len(),
                    events.y.len(),
                    events.on.len()
                ),
                "columns must have the same length".into(),
            );
        }
        let last = self.last_time().unwrap_or(0);
        let g = self.geometry;
        // Branch-free passes first (they vectorise); the slow search only names a bad event.
        let max_x = events.x.iter().copied().max().unwrap_or(0);
        let max_y = events.y.iter().copied().max().unwrap_or(0);
        if max_x >= g.width || max_y >= g.height {
            if let Some(i) = (0..n).find(|&i| !g.contains(events.x[i], events.y[i])) {
                let (x, y) = (events.x[i], events.y[i]);
                return bad(
                    format!("event {} (x, y)", base + i as u64),
                    &format!("({x}, {y})"),
                    format!("outside the sensor geometry {g}"),
                );
            }
        }
        let t = events.t;
        let too_late = [t.last().copied(), triggers.last().map(|t| t.t)]
            .into_iter()
            .flatten()
            .find(|&t| t >= MAX_TIME_US);
        if let Some(late) = too_late {
            return bad(
                "event or trigger t".into(),
                &late,
                "times must be below 2^62 µs".into(),
            );
        }
        let sorted = t.first().is_none_or(|&t| t >= last)
            && t.iter()
                .zip(t.iter().skip(1))
                .fold(0u8, |bad, (a, b)| bad | (b < a) as u8)
                == 0;
        if !sorted {
            let i = (0..n)
                .find(|&i| events.t[i] < if i == 0 { last } else { events.t[i - 1] })
                .unwrap_or(0);
            let prev = if i == 0 { last } else { events.t[i - 1] };
            return bad(
                format!("event {} t", base + i as u64),
                &events.t[i],
                format!(
                    "before the previous time {prev} µs (events must be time-sorted; times ≥ 0)"
                ),
            );
        }
        // Gaps the encoder would refuse, refused before anything is written (each list's steps
        // bound the merged stream's).
        let started = self.last_time();
        let gaps = [
            ("event", base, first_long_gap(started, t.iter().copied())),
            (
                "trigger",
                self.counts.triggers,
                first_long_gap(started, triggers.iter().map(|t| t.t)),
            ),
        ];
        for (what, first_index, gap) in gaps {
            if let Some((i, ti, p)) = gap {
                return bad(
                    format!("{what} {} t", first_index + i as u64),
                    &ti,
                    format!(
                        "{} µs after the previous time {p} µs: EVT 3.0 bridges gaps with \
                         TIME_HIGH words, so gaps over 2^40 µs are refused",
                        ti - p
                    ),
                );
            }
        }
        for (k, trig) in triggers.iter().enumerate() {
            let index = self.counts.triggers + k as u64;
            let prev = if k == 0 { last } else { triggers[k - 1].t };
            if trig.t < prev {
                return bad(
                    format!("trigger {index} t"),
                    &trig.t,
                    format!("before the previous time {prev} µs (triggers must be time-sorted; times ≥ 0)"),
                );
            }
            if trig.channel > 15 {
                return bad(
                    format!("trigger {index} channel"),
                    &trig.channel,
                    "EVT 3.0 trigger channels are 0..=15".into(),
                );
            }
        }
        Ok(())
    }
}

/// The first time of `times` (index, time, previous time) more than the encoder's longest gap
/// after the one before it (or after `previous`, the stream's last time, if any).
fn first_long_gap(
    previous: Option<i64>,
    times: impl Iterator<Item = i64>,
) -> Option<(usize, i64, i64)> {
    let mut prev = previous;
    for (i, t) in times.enumerate() {
        if let Some(p) = prev {
            if t - p > MAX_GAP_US {
                return Some((i, t, p));
            }
        }
        prev = Some(t);
    }
    None
}
