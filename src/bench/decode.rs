//! `evshutter bench-decode`: decode throughput on one core, on real files and on a dense synthetic
//! EVT 3.0 stream. Decoding runs on bytes already in memory (disk speed is not the decoder's)
//! into a reused buffer, repeated; best and median are reported.
use std::path::{Path, PathBuf};
use std::time::Instant;

use evshutter_rig::formats::file::{detect, EventReader, OpenOptions};
use evshutter_rig::formats::raw_header::RawHeader;
use evshutter_rig::formats::{
    stream_decoder, stream_encoder, EncodeError, EventFormat, FormatError, StreamDecoder,
    TimePolicy,
};
use evshutter_rig::{EventBuffer, Geometry};
use serde::Serialize;

use crate::synthetic::dense_stream;

/// Why a decode benchmark could not run; each variant names the format or the file.
#[derive(Debug, thiserror::Error)]
pub enum BenchDecodeError {
    #[error("decode benchmarks cover EVT streams, not {format}")]
    NotAStream { format: EventFormat },
    #[error("no dense benchmark stream for {format}")]
    NoDenseStream { format: EventFormat },
    #[error("encoding the dense {format} stream")]
    Encode {
        format: EventFormat,
        #[source]
        source: EncodeError,
    },
    /// Detecting or reading an event file (the error names it).
    #[error(transparent)]
    File(#[from] FormatError),
    /// An operation on a named file or folder (`creating`, `reading`, `writing`, `removing`, …).
    #[error(transparent)]
    Io(#[from] crate::file_io::FileIoError),
}

#[derive(Clone, Debug, Serialize)]
pub struct DecodeBench {
    pub name: String,
    pub format: String,
    /// Input piece size (None: the whole stream at once into one buffer).
    pub chunk_bytes: Option<usize>,
    pub bytes: usize,
    pub events: usize,
    pub repeats: usize,
    pub best_ms: f64,
    pub median_ms: f64,
    /// CD events per second (millions) at the best time.
    pub mev_per_s: f64,
    pub mev_per_s_median: f64,
    pub mb_per_s: f64,
}

fn decoder_for(
    format: EventFormat,
    geometry: Option<Geometry>,
) -> Result<Box<dyn StreamDecoder>, BenchDecodeError> {
    stream_decoder(format, geometry, TimePolicy::Monotonic, 0)
        .ok_or(BenchDecodeError::NotAStream { format })
}

/// Decodes `stream` `repeats` times and times each run.
///
/// `chunk`: `None` decodes the whole stream into one buffer (the output of a dense stream then
/// far exceeds the caches and the run measures memory bandwidth as much as the decoder);
/// `Some(n)` feeds `n`-byte pieces and hands each piece's events to a consumer that counts them
/// and clears the buffer — how `EventReader` and a live camera use the decoder.
pub fn bench_decode(
    name: &str,
    format: EventFormat,
    geometry: Option<Geometry>,
    stream: &[u8],
    repeats: usize,
    chunk: Option<usize>,
) -> Result<DecodeBench, BenchDecodeError> {
    let mut events = EventBuffer::new();
    let mut triggers = Vec::new();
    let mut times = Vec::with_capacity(repeats.max(1));
    let mut n = 0;
    for _ in 0..repeats.max(1) {
        events.clear();
        triggers.clear();
        let mut decoder = decoder_for(format, geometry)?;
        n = 0;
        let start = Instant::now();
        match chunk {
            None => {
                decoder.decode(stream, &mut events, &mut triggers);
                decoder.finish();
                n = events.len();
            }
            Some(size) => {
                for piece in stream.chunks(size.max(1)) {
                    decoder.decode(piece, &mut events, &mut triggers);
                    n += std::hint::black_box(&events).len();
                    events.clear();
                    triggers.clear();
                }
                decoder.finish();
            }
        }
        times.push(start.elapsed().as_secs_f64());
        std::hint::black_box(&events);
    }
    Ok(DecodeBench::of(
        name.to_string(),
        format.name().to_string(),
        chunk,
        stream.len(),
        n,
        times,
    ))
}

impl DecodeBench {
    /// The row of `times` (seconds per run) decoding `bytes` into `events` events.
    fn of(
        name: String,
        format: String,
        chunk_bytes: Option<usize>,
        bytes: usize,
        events: usize,
        mut times: Vec<f64>,
    ) -> Self {
        times.sort_by(f64::total_cmp);
        let (best, median) = (times[0], times[times.len() / 2]);
        DecodeBench {
            name,
            chunk_bytes,
            format,
            bytes,
            events,
            repeats: times.len(),
            best_ms: best * 1e3,
            median_ms: median * 1e3,
            mev_per_s: events as f64 / best / 1e6,
            mev_per_s_median: events as f64 / median / 1e6,
            mb_per_s: bytes as f64 / best / 1e6,
        }
    }
}

/// Times reading the event file `path` the way a program that opens it does: each run opens
/// it and reads every event into fresh buffers ([`EventReader::read_all`]: file I/O, decoding
/// in 128 KiB pieces, the buffers growing from empty), so unlike [`bench_decode`] it pays for
/// new memory on every run. This is the Rust baseline of the Python binding's `read`.
pub fn bench_read_file(
    path: &Path,
    options: &OpenOptions,
    repeats: usize,
) -> Result<DecodeBench, BenchDecodeError> {
    let mut times = Vec::with_capacity(repeats.max(1));
    let mut n = 0;
    let mut format = String::new();
    for _ in 0..repeats.max(1) {
        let start = Instant::now();
        let mut reader = EventReader::open(path, options)?;
        let (events, triggers) = reader.read_all()?;
        times.push(start.elapsed().as_secs_f64());
        n = events.len();
        format = reader.format().name().to_string();
        std::hint::black_box((events, triggers));
    }
    let bytes = std::fs::metadata(path)
        .map_err(crate::file_io::FileIoError::at("reading", path))?
        .len() as usize;
    Ok(DecodeBench::of(
        format!("{} (read_all, fresh buffers)", path.display()),
        format,
        None,
        bytes,
        n,
        times,
    ))
}

/// Benchmarks the EVT stream in `path` (its header skipped).
pub fn bench_file(
    path: &Path,
    options: &OpenOptions,
    repeats: usize,
    chunk: Option<usize>,
) -> Result<DecodeBench, BenchDecodeError> {
    let detected = detect(path, options.format, options.geometry)?;
    let bytes = std::fs::read(path).map_err(crate::file_io::FileIoError::at("reading", path))?;
    let skip = detected.header.as_ref().map_or(0, |h| h.len);
    // The stream in its own buffer, as a reader holds it after skipping the header.
    let stream = bytes[skip..].to_vec();
    bench_decode(
        &path.display().to_string(),
        detected.format,
        detected.geometry,
        &stream,
        repeats,
        chunk,
    )
}

/// A dense synthetic stream encoded in a stream format: EVT 3.0 (with vectors), 2.0 or 2.1.
pub fn dense_stream_bytes(
    format: EventFormat,
    events: usize,
) -> Result<(Geometry, Vec<u8>), BenchDecodeError> {
    let geometry = Geometry::new(1280, 720);
    let ev = dense_stream(geometry, events, 0.85, 42);
    let mut bytes = Vec::new();
    stream_encoder(format)
        .ok_or(BenchDecodeError::NoDenseStream { format })?
        .encode(ev.as_slice(), &[], &mut bytes)
        .map_err(|source| BenchDecodeError::Encode { format, source })?;
    Ok((geometry, bytes))
}

/// What `evshutter bench-decode` measures.
#[derive(Clone, Debug)]
pub struct DecodeConfig {
    /// Event files, each decoded from memory (or read as a program reads it, `read_file`).
    pub files: Vec<PathBuf>,
    pub open: OpenOptions,
    /// Time [`bench_read_file`] on the files instead of [`bench_file`].
    pub read_file: bool,
    /// CD events of the dense synthetic EVT 3.0 and EVT 2.0 streams (0: none).
    pub dense_events: usize,
    /// Input piece size, bytes (`None`: each input whole into one buffer).
    pub chunk: Option<usize>,
    pub repeats: usize,
    /// Also write the dense EVT 3.0 stream here as a `.raw` file (header included), to time
    /// other tools on the same bytes.
    pub save_dense: Option<PathBuf>,
}

/// The formats of the dense synthetic streams, in the order they are timed.
pub const DENSE_FORMATS: [EventFormat; 2] = [EventFormat::Evt3, EventFormat::Evt2];

/// Every benchmark of `config`: the files first, then the dense synthetic streams.
pub fn run(config: &DecodeConfig) -> Result<Vec<DecodeBench>, BenchDecodeError> {
    let mut results = Vec::new();
    for file in &config.files {
        results.push(if config.read_file {
            bench_read_file(file, &config.open, config.repeats)?
        } else {
            bench_file(file, &config.open, config.repeats, config.chunk)?
        });
    }
    let dense: &[EventFormat] = if config.dense_events > 0 {
        &DENSE_FORMATS
    } else {
        &[]
    };
    for &format in dense {
        let (geometry, bytes) = dense_stream_bytes(format, config.dense_events)?;
        if let (EventFormat::Evt3, Some(path)) = (format, &config.save_dense) {
            save_raw(path, format, geometry, &bytes)?;
        }
        let name = format!("dense synthetic {format}");
        results.push(bench_decode(
            &name,
            format,
            Some(geometry),
            &bytes,
            config.repeats,
            config.chunk,
        )?);
    }
    Ok(results)
}

/// `stream` as a `.raw` file: the header that names its format and geometry, then the bytes.
fn save_raw(
    path: &Path,
    format: EventFormat,
    geometry: Geometry,
    stream: &[u8],
) -> Result<(), BenchDecodeError> {
    let mut file = RawHeader::for_stream(format, geometry, None).to_bytes();
    file.extend_from_slice(stream);
    std::fs::write(path, file).map_err(crate::file_io::FileIoError::at("writing", path))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The dense streams are timed after the files, and the saved `.raw` file reads back as
    /// the same events.
    #[test]
    fn run_times_the_dense_streams_and_saves_the_evt3_one() {
        let dir = tempfile::tempdir().unwrap();
        let saved = dir.path().join("dense.raw");
        let config = DecodeConfig {
            files: Vec::new(),
            open: OpenOptions::default(),
            read_file: false,
            dense_events: 20_000,
            chunk: Some(4096),
            repeats: 1,
            save_dense: Some(saved.clone()),
        };
        let results = run(&config).unwrap();
        let formats: Vec<&str> = results.iter().map(|r| r.format.as_str()).collect();
        assert_eq!(formats, ["evt3", "evt2"]);
        assert!(results.iter().all(|r| r.events > 19_000), "{results:?}");
        let again = run(&DecodeConfig {
            files: vec![saved],
            dense_events: 0,
            save_dense: None,
            ..config
        })
        .unwrap();
        assert_eq!(again.len(), 1);
        assert_eq!(again[0].format, "evt3");
        assert_eq!(again[0].events, results[0].events);
        assert!(matches!(
            dense_stream_bytes(EventFormat::Csv, 10),
            Err(BenchDecodeError::NoDenseStream { .. })
        ));
    }
}
