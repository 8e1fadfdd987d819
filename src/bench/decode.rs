//! `evshutter bench-decode`: decode throughput on one core, on real files and on a dense synthetic
//! EVT 3.0 stream. Decoding runs on bytes already in memory (disk speed is not the decoder's)
//! into a reused buffer, repeated; best and median are reported.
use std::path::Path;
use std::time::Instant;

use anyhow::{bail, Result};
use evshutter_rig::formats::evt2::Evt2Encoder;
use evshutter_rig::formats::evt3::Evt3Encoder;
use evshutter_rig::formats::file::{detect, EventReader, OpenOptions};
use evshutter_rig::formats::{stream_decoder, EventFormat, StreamDecoder, TimePolicy};
use evshutter_rig::{EventBuffer, Geometry};
use serde::Serialize;

use crate::synthetic::dense_stream;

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

fn decoder_for(format: EventFormat, geometry: Option<Geometry>) -> Result<Box<dyn StreamDecoder>> {
    let policy = TimePolicy::Monotonic;
    match stream_decoder(format, geometry, policy, 0) {
        Some(d) => Ok(d),
        None => bail!("decode benchmarks cover EVT streams, not {format}"),
    }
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
) -> Result<DecodeBench> {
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
pub fn bench_read_file(path: &Path, options: &OpenOptions, repeats: usize) -> Result<DecodeBench> {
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
    let bytes = std::fs::metadata(path)?.len() as usize;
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
) -> Result<DecodeBench> {
    let detected = detect(path, options.format, options.geometry)?;
    let bytes = std::fs::read(path)?;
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

/// A dense synthetic stream encoded as EVT 3.0 (with vectors), or EVT 2.0.
pub fn dense_stream_bytes(format: EventFormat, events: usize) -> Result<(Geometry, Vec<u8>)> {
    let geometry = Geometry::new(1280, 720);
    let ev = dense_stream(geometry, events, 0.85, 42);
    let mut bytes = Vec::new();
    match format {
        EventFormat::Evt3 => Evt3Encoder::new().encode(ev.as_slice(), &[], &mut bytes)?,
        EventFormat::Evt2 => Evt2Encoder::new().encode(ev.as_slice(), &[], &mut bytes)?,
        other => bail!("no dense benchmark stream for {other}"),
    }
    Ok((geometry, bytes))
}
