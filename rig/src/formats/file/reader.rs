use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use super::detect::detect;
use crate::events::{EventBuffer, Geometry, TriggerEvent};
use crate::formats::common::{DecodeStats, EventFormat, StreamDecoder, TimePolicy};
use crate::formats::csv::{trigger_csv_path_for, CsvReader};
use crate::formats::dat::{trigger_path_for, DatReader};
use crate::formats::error::FormatError;
use crate::formats::raw_header::RawHeader;
use crate::formats::stream_decoder;

/// How to open a file whose header does not say everything.
#[derive(Clone, Copy, Debug, Default)]
pub struct OpenOptions {
    /// Overrides detection (required for headerless streams without an EVT extension).
    pub format: Option<EventFormat>,
    /// Geometry for files that do not carry one.
    pub geometry: Option<Geometry>,
    pub time_policy: TimePolicy,
}

/// Bytes read from an EVT stream per chunk: small enough that the decoded events of a dense
/// chunk stay in cache for the consumer.
const STREAM_CHUNK: usize = 256 << 10;
/// Records read from a `.dat` / CSV file per chunk.
const RECORD_CHUNK: usize = 1 << 19;

/// Streams the events of any supported file, chunk by chunk, in time order.
///
/// Triggers of `.dat` / CSV pairs (stored in a sibling file) are merged in: each chunk carries
/// the triggers up to its last event time, so a consumer sees one time-ordered stream.
pub struct EventReader {
    path: PathBuf,
    format: EventFormat,
    geometry: Option<Geometry>,
    header: Option<RawHeader>,
    source: Source,
    bytes_total: u64,
    bytes_read: u64,
}

enum Source {
    Stream {
        file: File,
        decoder: Box<dyn StreamDecoder>,
        buf: Vec<u8>,
        done: bool,
    },
    /// `.dat` or CSV: fixed records, with the triggers of the sibling file merged in.
    Records {
        reader: Box<dyn RecordReader>,
        pending_triggers: Vec<TriggerEvent>,
        done: bool,
    },
}

/// What `.dat` and CSV readers have in common.
trait RecordReader: Send {
    fn read_chunk(
        &mut self,
        max_records: usize,
        events: &mut EventBuffer,
        triggers: &mut Vec<TriggerEvent>,
    ) -> Result<usize, FormatError>;
    fn bytes_read(&self) -> u64;
    fn stats(&self) -> Option<&DecodeStats>;
}

/// [`RecordReader`] for a reader whose inherent methods of the same names do the work;
/// `stats` is what `stats()` returns of reader `r`.
macro_rules! record_reader_by_inherent_methods {
    ($reader:ty, |$r:ident| $stats:expr) => {
        impl RecordReader for $reader {
            fn read_chunk(
                &mut self,
                max_records: usize,
                events: &mut EventBuffer,
                triggers: &mut Vec<TriggerEvent>,
            ) -> Result<usize, FormatError> {
                <$reader>::read_chunk(self, max_records, events, triggers)
            }
            fn bytes_read(&self) -> u64 {
                <$reader>::bytes_read(self)
            }
            fn stats(&self) -> Option<&DecodeStats> {
                let $r = self;
                $stats
            }
        }
    };
}

record_reader_by_inherent_methods!(DatReader, |r| Some(DatReader::stats(r)));
record_reader_by_inherent_methods!(CsvReader, |_r| None);

#[cfg(feature = "hdf5")]
impl RecordReader for crate::formats::hdf5::Hdf5Reader {
    fn read_chunk(
        &mut self,
        max_records: usize,
        events: &mut EventBuffer,
        _triggers: &mut Vec<TriggerEvent>,
    ) -> Result<usize, FormatError> {
        crate::formats::hdf5::Hdf5Reader::read_chunk(self, max_records, events)
    }
    /// HDF5 reads are not sequential bytes: progress is the share of events read, in bytes.
    fn bytes_read(&self) -> u64 {
        let size = std::fs::metadata(self.path()).map_or(0, |m| m.len());
        if self.is_empty() {
            return size;
        }
        (size as u128 * self.position() as u128 / self.len() as u128) as u64
    }
    fn stats(&self) -> Option<&DecodeStats> {
        None
    }
}

/// Opens an HDF5 event file as a record source, its triggers pending.
#[cfg(feature = "hdf5")]
fn open_hdf5(path: &Path, geometry: &mut Option<Geometry>) -> Result<Source, FormatError> {
    let mut reader = crate::formats::hdf5::Hdf5Reader::open(path)?;
    *geometry = merge_geometry(path, reader.geometry(), *geometry)?;
    reader.set_geometry(*geometry);
    Ok(Source::Records {
        pending_triggers: reader.take_triggers(),
        reader: Box::new(reader),
        done: false,
    })
}

#[cfg(not(feature = "hdf5"))]
fn open_hdf5(path: &Path, _geometry: &mut Option<Geometry>) -> Result<Source, FormatError> {
    Err(FormatError::unusable(path, HDF5_MISSING))
}

/// Why an HDF5 file cannot be read or written by a build without the feature.
#[cfg(not(feature = "hdf5"))]
pub(crate) const HDF5_MISSING: &str =
    "HDF5 event files need evshutter built with the `hdf5` cargo feature (and libhdf5-dev)";

impl EventReader {
    pub fn open(path: &Path, options: &OpenOptions) -> Result<Self, FormatError> {
        let detected = detect(path, options.format, options.geometry)?;
        let bytes_total = std::fs::metadata(path)
            .map_err(|e| FormatError::io(path, e))?
            .len();
        let mut geometry = detected.geometry;
        let source = match detected.format {
            EventFormat::Dat => {
                let reader = DatReader::open(path)?;
                geometry = merge_geometry(path, reader.geometry(), geometry)?;
                Source::Records {
                    reader: Box::new(reader),
                    pending_triggers: read_dat_triggers(path)?,
                    done: false,
                }
            }
            EventFormat::Hdf5 => open_hdf5(path, &mut geometry)?,
            EventFormat::Csv => Source::Records {
                reader: Box::new(CsvReader::open(path)?),
                pending_triggers: read_csv_triggers(path)?,
                done: false,
            },
            format => {
                let mut file = File::open(path).map_err(|e| FormatError::io(path, e))?;
                let skip = detected.header.as_ref().map_or(0, |h| h.len) as u64;
                file.seek(SeekFrom::Start(skip))
                    .map_err(|e| FormatError::io(path, e))?;
                let policy = options.time_policy;
                let base = match &detected.header {
                    Some(h) => h
                        .time_base_us(format)
                        .map_err(|reason| FormatError::unusable(path, reason.to_string()))?,
                    None => 0,
                };
                let decoder = stream_decoder(format, geometry, policy, base).ok_or_else(|| {
                    FormatError::unusable(path, format!("{format} is not a stream format"))
                })?;
                Source::Stream {
                    file,
                    decoder,
                    buf: vec![0; STREAM_CHUNK],
                    done: false,
                }
            }
        };
        Ok(Self {
            path: path.to_path_buf(),
            format: detected.format,
            geometry,
            header: detected.header,
            source,
            bytes_total,
            bytes_read: 0,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn format(&self) -> EventFormat {
        self.format
    }

    pub fn geometry(&self) -> Option<Geometry> {
        self.geometry
    }

    pub fn header(&self) -> Option<&RawHeader> {
        self.header.as_ref()
    }

    /// (bytes consumed, file size) for progress bars.
    pub fn progress(&self) -> (u64, u64) {
        (self.bytes_read.min(self.bytes_total), self.bytes_total)
    }

    /// Counters of the decoder (None for CSV, whose reader fails on bad records).
    pub fn decode_stats(&self) -> Option<&DecodeStats> {
        match &self.source {
            Source::Stream { decoder, .. } => Some(decoder.stats()),
            Source::Records { reader, .. } => reader.stats(),
        }
    }

    /// Appends the next chunk of events and triggers. Returns `false` once the file is exhausted
    /// (nothing was appended then).
    pub fn read_chunk(
        &mut self,
        events: &mut EventBuffer,
        triggers: &mut Vec<TriggerEvent>,
    ) -> Result<bool, FormatError> {
        match &mut self.source {
            Source::Stream {
                file,
                decoder,
                buf,
                done,
            } => {
                if *done {
                    return Ok(false);
                }
                let n = read_full(file, buf).map_err(|e| FormatError::io(&self.path, e))?;
                self.bytes_read += n as u64;
                if n == 0 {
                    decoder.finish();
                    *done = true;
                    return Ok(false);
                }
                decoder.decode(&buf[..n], events, triggers);
                Ok(true)
            }
            Source::Records {
                reader,
                pending_triggers,
                done,
            } => {
                let n = if *done {
                    0
                } else {
                    reader.read_chunk(RECORD_CHUNK, events, triggers)?
                };
                self.bytes_read = reader.bytes_read();
                Ok(release_triggers(
                    n,
                    done,
                    events,
                    pending_triggers,
                    triggers,
                ))
            }
        }
    }

    /// Reads everything that is left.
    pub fn read_all(&mut self) -> Result<(EventBuffer, Vec<TriggerEvent>), FormatError> {
        let mut events = EventBuffer::new();
        let mut triggers = Vec::new();
        // After the first piece, room for the whole file at that piece's events per byte (and
        // a margin, at most [`READ_ALL_RESERVE_MAX`] events): the columns then rarely grow by
        // copying (10 M events grew through ~20 doublings). Only a guess, so a refusal of the
        // memory is not an error.
        if self.read_chunk(&mut events, &mut triggers)? {
            let (read, total) = self.progress();
            if read > 0 && total > read {
                let per_byte = events.len() as f64 / read as f64;
                let expected =
                    ((per_byte * total as f64 * 1.05) as usize).min(READ_ALL_RESERVE_MAX);
                let _ = events.try_reserve(expected.saturating_sub(events.len()));
            }
            while self.read_chunk(&mut events, &mut triggers)? {}
        }
        Ok((events, triggers))
    }
}

/// The most events [`EventReader::read_all`] reserves room for from its estimate (832 MB of
/// columns); larger files grow from there.
const READ_ALL_RESERVE_MAX: usize = 64 << 20;

/// Moves the pending sibling-file triggers that are due (up to the chunk's last event time, or
/// all of them at the end) into `triggers`. Returns whether anything is left to read.
fn release_triggers(
    records: usize,
    done: &mut bool,
    events: &EventBuffer,
    pending: &mut Vec<TriggerEvent>,
    triggers: &mut Vec<TriggerEvent>,
) -> bool {
    if records == 0 {
        *done = true;
        if pending.is_empty() {
            return false;
        }
        triggers.append(pending);
        return true;
    }
    if let Some(&t_last) = events.t.last() {
        let due = pending.partition_point(|trig| trig.t <= t_last);
        triggers.extend(pending.drain(..due));
    }
    true
}

fn merge_geometry(
    path: &Path,
    in_file: Option<Geometry>,
    given: Option<Geometry>,
) -> Result<Option<Geometry>, FormatError> {
    match (in_file, given) {
        (Some(f), Some(g)) if f != g => Err(FormatError::unusable(
            path,
            format!("the file header says geometry {f} but {g} was given"),
        )),
        (f, g) => Ok(f.or(g)),
    }
}

fn read_dat_triggers(cd_path: &Path) -> Result<Vec<TriggerEvent>, FormatError> {
    let path = trigger_path_for(cd_path);
    if !path.exists() || path == cd_path {
        return Ok(Vec::new());
    }
    let mut reader = DatReader::open(&path)?;
    let mut events = EventBuffer::new();
    let mut triggers = Vec::new();
    while reader.read_chunk(RECORD_CHUNK, &mut events, &mut triggers)? > 0 {}
    Ok(triggers)
}

fn read_csv_triggers(path: &Path) -> Result<Vec<TriggerEvent>, FormatError> {
    let path = trigger_csv_path_for(path);
    if !path.exists() {
        return Ok(Vec::new());
    }
    let mut reader = CsvReader::open_triggers(&path)?;
    let mut events = EventBuffer::new();
    let mut triggers = Vec::new();
    while reader.read_chunk(RECORD_CHUNK, &mut events, &mut triggers)? > 0 {}
    Ok(triggers)
}

/// Fills `buf` as far as the file allows (a short read is not the end of a file).
fn read_full(file: &mut File, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut filled = 0;
    while filled < buf.len() {
        match file.read(&mut buf[filled..]) {
            Ok(0) => break,
            Ok(n) => filled += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(filled)
}
