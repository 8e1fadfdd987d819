//! Recorder benchmarks: mock replay → recorder → disk throughput against what the disk takes
//! with synchronous writes (`dd oflag=dsync`, measured in the same run), and the latency of
//! reading a 20 ms window from a long recording through the seek index.
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use evshutter_mock::ReplayOptions;
use evshutter_rig::events::EventBuffer;
use evshutter_rig::formats::FormatError;
use evshutter_rig::sequence::{
    Durability, EventSensor, Manifest, SequenceReader, SequenceWriter, WriterOptions,
};
use evshutter_rig::Geometry;
use serde::Serialize;

use crate::acquire::recorder::context::RecordConfig;
use crate::acquire::recorder::pipeline::record;
use crate::synthetic::SplitMix64;

const EVK4: Geometry = Geometry::new(1280, 720);

/// Why the recorder benchmark stopped; each variant names the file or folder.
#[derive(Debug, thiserror::Error)]
pub enum BenchRecordError {
    /// An operation on a named file or folder (`creating`, `reading`, `writing`, `removing`, …).
    #[error(transparent)]
    Io(#[from] crate::file_io::FileIoError),
    /// Writing a generated sequence or reading a window back (the error names the file).
    #[error(transparent)]
    Sequence(#[from] FormatError),
    #[error(transparent)]
    Replay(#[from] crate::acquire::devices::ReplayOpenError),
    /// The recorder itself failed (its own error, whatever type the acquire layer gives it).
    #[error("recording {} into {}", from.display(), into.display())]
    Record {
        from: PathBuf,
        into: PathBuf,
        #[source]
        source: Box<dyn std::error::Error + Send + Sync + 'static>,
    },
}

fn io_error(action: &'static str, path: &Path) -> impl FnOnce(std::io::Error) -> BenchRecordError {
    let at = crate::file_io::FileIoError::at(action, path);
    move |source| BenchRecordError::Io(at(source))
}

/// What to measure.
#[derive(Clone, Debug)]
pub struct BenchRecordOptions {
    /// Scratch folder on the disk to measure; emptied of what the benchmark wrote afterwards.
    pub dir: PathBuf,
    /// MiB written by the `dd`-equivalent (1 MiB blocks, each followed by fdatasync).
    pub dd_mib: usize,
    /// The replayed source: this many seconds of uniformly random EVK4 events at this rate
    /// (random pixels cost EVT 3.0 its most bytes per event, ~6, as in a busy textured scene).
    pub source_s: u64,
    pub source_rate: u64,
    /// Length of the long recording for window reads, s, and its event rate, events/s.
    pub long_s: u64,
    pub long_rate: u64,
    /// Random 20 ms windows read.
    pub windows: usize,
    pub keep: bool,
}

#[derive(Clone, Debug, Serialize)]
pub struct BenchRecordReport {
    pub dd_mb_per_s: f64,
    pub source_raw_bytes: u64,
    pub source_events: u64,
    /// The camera's bytes stored as they came (the default).
    pub record_mb_per_s: f64,
    pub record_mev_per_s: f64,
    pub fraction_of_dd: f64,
    /// The same replay with every event re-encoded (`store_camera_bytes = false`).
    pub reencode_mb_per_s: f64,
    pub reencode_fraction_of_dd: f64,
    pub drops: u64,
    pub losses: usize,
    pub long_events: u64,
    pub long_raw_bytes: u64,
    pub long_write_s: f64,
    pub window_ms_median: f64,
    pub window_ms_p90: f64,
    pub window_ms_max: f64,
    pub window_events_median: f64,
}

/// `dd if=/dev/zero of=FILE bs=1M count=N oflag=dsync` in std code: MB/s.
pub fn dd_dsync(path: &Path, mib: usize) -> Result<f64, BenchRecordError> {
    let block = vec![0u8; 1 << 20];
    let mut f = std::fs::File::create(path).map_err(io_error("creating", path))?;
    let start = Instant::now();
    for _ in 0..mib {
        f.write_all(&block).map_err(io_error("writing", path))?;
        f.sync_data().map_err(io_error("syncing", path))?;
    }
    let secs = start.elapsed().as_secs_f64();
    drop(f);
    std::fs::remove_file(path).map_err(io_error("removing", path))?;
    Ok((mib << 20) as f64 / secs / 1e6)
}

fn flush() -> WriterOptions {
    WriterOptions {
        durability: Durability::Flush,
        ..WriterOptions::default()
    }
}

/// `seconds` of uniformly random events at `rate` events/s (a busy scene at a realistic rate).
fn write_uniform(dir: &Path, seconds: u64, rate: u64) -> Result<(u64, u64), FormatError> {
    let mut w = SequenceWriter::create(dir, &Manifest::new(EventSensor::new(EVK4), None), flush())?;
    let mut rng = SplitMix64::new(42);
    let per_ms = (rate / 1000).max(1);
    let mut b = EventBuffer::with_capacity(rate as usize);
    for s in 0..seconds {
        b.clear();
        for ms in 0..1000u64 {
            let base = (s * 1_000_000 + ms * 1000) as i64;
            for i in 0..per_ms {
                let t = base + (i * 1000 / per_ms) as i64;
                let x = rng.below(EVK4.width as u64) as u16;
                let y = rng.below(EVK4.height as u64) as u16;
                b.push(x, y, t, rng.next_u64() & 1 == 1);
            }
        }
        w.write_events(b.as_slice(), &[])?;
    }
    let m = w.finish()?;
    Ok((
        m.status.events.unwrap_or(0),
        m.status.events_raw_bytes.unwrap_or(0),
    ))
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

/// Measures `dd`, two recordings of a replayed source (camera bytes kept, and re-encoded) and
/// window reads on a long recording, all in `o.dir`.
pub fn bench_record(o: &BenchRecordOptions) -> Result<BenchRecordReport, BenchRecordError> {
    std::fs::create_dir_all(&o.dir).map_err(io_error("creating", &o.dir))?;
    tracing::info!(
        "dd-equivalent: {} MiB, 1 MiB blocks, fdatasync each",
        o.dd_mib
    );
    let dd = dd_dsync(&o.dir.join("ddtest"), o.dd_mib)?;

    let src = o.dir.join("bench-source");
    let out = o.dir.join("bench-recording");
    tracing::info!(
        "writing the source: {} s at {} ev/s",
        o.source_s,
        o.source_rate
    );
    let (_, source_raw_bytes) = write_uniform(&src, o.source_s, o.source_rate)?;
    let options = ReplayOptions {
        packet_bytes: 128 << 10,
        ..ReplayOptions::default()
    };
    let replay = || crate::acquire::devices::mock_rig(&src, &options);
    let failed = |into: &Path| {
        let (from, into) = (src.clone(), into.to_path_buf());
        move |e| BenchRecordError::Record {
            from,
            into,
            source: Box::<dyn std::error::Error + Send + Sync>::from(e),
        }
    };
    let rig = replay()?;
    let m = rig.reader.manifest().clone();
    tracing::info!(
        "recording ({} MB of EVT 3.0) with fdatasync",
        source_raw_bytes / 1_000_000
    );
    let rec =
        record(rig.events, rig.frames, &m, &out, &RecordConfig::default()).map_err(failed(&out))?;
    let r = &rec.report;
    tracing::info!("recording it again, re-encoding every event");
    let out2 = o.dir.join("bench-recording-reencoded");
    let _ = std::fs::remove_dir_all(&out2);
    let rig2 = replay()?;
    let reencode = RecordConfig {
        store_camera_bytes: false,
        ..RecordConfig::default()
    };
    let rec2 = record(rig2.events, rig2.frames, &m, &out2, &reencode).map_err(failed(&out2))?;
    let r2 = &rec2.report;

    let long = o.dir.join("bench-long");
    tracing::info!("writing {} s at {} ev/s", o.long_s, o.long_rate);
    let t = Instant::now();
    let (long_events, long_raw_bytes) = write_uniform(&long, o.long_s, o.long_rate)?;
    let long_write_s = t.elapsed().as_secs_f64();
    let reader = SequenceReader::open(&long)?;
    let (t0, t1) = reader.time_range().unwrap_or((0, 0));
    let mut rng = SplitMix64::new(7);
    let (mut times, mut counts) = (Vec::new(), Vec::new());
    let (mut ev, mut tr) = (EventBuffer::new(), Vec::new());
    for _ in 0..o.windows {
        let a = t0 + rng.below((t1 - t0 - 20_000).max(1) as u64) as i64;
        ev.clear();
        tr.clear();
        let start = Instant::now();
        let w = reader.read_window(a, a + 20_000, &mut ev, &mut tr)?;
        times.push(start.elapsed().as_secs_f64() * 1e3);
        counts.push(w.events as f64);
    }
    times.sort_by(f64::total_cmp);
    counts.sort_by(f64::total_cmp);
    if !o.keep {
        for d in [&src, &out, &out2, &long] {
            let _ = std::fs::remove_dir_all(d);
        }
    }
    Ok(BenchRecordReport {
        dd_mb_per_s: dd,
        source_raw_bytes,
        source_events: r.written.events,
        record_mb_per_s: r.raw_mb_per_s,
        record_mev_per_s: r.written.events as f64 / r.elapsed_s / 1e6,
        fraction_of_dd: r.raw_mb_per_s / dd,
        reencode_mb_per_s: r2.raw_mb_per_s,
        reencode_fraction_of_dd: r2.raw_mb_per_s / dd,
        drops: r.event_device.packets_lost
            + r.counters.frames_lost
            + r2.event_device.packets_lost
            + r2.counters.frames_lost,
        losses: r.losses.len(),
        long_events,
        long_raw_bytes,
        long_write_s,
        window_ms_median: percentile(&times, 0.5),
        window_ms_p90: percentile(&times, 0.9),
        window_ms_max: percentile(&times, 1.0),
        window_events_median: percentile(&counts, 0.5),
    })
}
