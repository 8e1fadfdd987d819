//! The recorder stores an EVT 3.0 camera's bytes as they came (restating the decoder's state at
//! index points) instead of re-encoding: the result must read back exactly like the re-encoded
//! recording — events, triggers, digests, every window read — across word splits at packet
//! boundaries, 24-bit clock wraps, and lost or cut packets.
use crate::common;

use std::path::{Path, PathBuf};

use evshutter::acquire::devices::DeviceSpec;
use evshutter::acquire::recorder::RecordConfig;
use evshutter::mock::{EventFaults, Pacing};
use evshutter::rig::events::{EventBuffer, TriggerEvent};
use evshutter::rig::sequence::{Durability, SequenceReader, WriterOptions};
use evshutter::rig::Geometry;

fn config(store_camera_bytes: bool) -> RecordConfig {
    RecordConfig {
        writer: WriterOptions {
            durability: Durability::Flush,
            digests: true,
            // Small intervals: many index points, so resumes are exercised often.
            index_interval_us: 2_000,
            index_interval_bytes: 32 << 10,
            ..WriterOptions::default()
        },
        store_camera_bytes,
        ..RecordConfig::default()
    }
}

/// Records `stream` cut at `chunks` into `out`.
fn record_stream(
    stream: &Path,
    chunks: &Path,
    geometry: Geometry,
    faults: EventFaults,
    out: &Path,
    store_camera_bytes: bool,
) {
    let spec = DeviceSpec::MockStream {
        stream: stream.to_path_buf(),
        chunks: chunks.to_path_buf(),
        geometry: Some(geometry),
        pacing: Pacing::AsFastAsPossible,
        faults,
    };
    let rec = common::record_spec(spec, out, &config(store_camera_bytes));
    assert!(rec.report.complete, "{}", rec.report.to_text());
}

fn read_all(dir: &Path) -> (SequenceReader, EventBuffer, Vec<TriggerEvent>) {
    let r = SequenceReader::open(dir).unwrap();
    assert!(r.recovery().issues.is_empty(), "{:?}", r.recovery().issues);
    let (events, triggers) = r.event_reader().unwrap().read_all().unwrap();
    (r, events, triggers)
}

/// Every window read equals the brute-force filter of the whole stream.
fn check_windows(r: &SequenceReader, all: &EventBuffer, triggers: &[TriggerEvent]) {
    let (t0, t1) = (all.t[0], *all.t.last().unwrap());
    let mut seed = 0x2545_F491_4F6C_DD1Du64;
    for k in 0..300 {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        let len = [1, 37, 1_000, 20_000][k % 4];
        let a = t0 - 10 + (seed % ((t1 - t0 + 20) as u64)) as i64;
        let (mut ev, mut tr) = (EventBuffer::default(), Vec::new());
        r.read_window(a, a + len, &mut ev, &mut tr).unwrap();
        let i = all.t.partition_point(|&t| t < a);
        let j = all.t.partition_point(|&t| t < a + len);
        assert_eq!(ev.t, all.t[i..j], "window [{a}, {})", a + len);
        assert_eq!(ev.x, all.x[i..j]);
        assert_eq!(ev.y, all.y[i..j]);
        assert_eq!(ev.on, all.on[i..j]);
        let expected: Vec<_> = triggers
            .iter()
            .filter(|t| t.t >= a && t.t < a + len)
            .copied()
            .collect();
        assert_eq!(tr, expected);
    }
}

/// Names the first difference instead of printing a million events.
fn same_events(a: &EventBuffer, b: &EventBuffer) {
    let n = a.len().min(b.len());
    if let Some(i) =
        (0..n).find(|&i| (a.t[i], a.x[i], a.y[i], a.on[i]) != (b.t[i], b.x[i], b.y[i], b.on[i]))
    {
        panic!(
            "event {i} differs: live {:?} vs re-encoded {:?} (lengths {} / {})",
            (a.t[i], a.x[i], a.y[i], a.on[i]),
            (b.t[i], b.x[i], b.y[i], b.on[i]),
            a.len(),
            b.len()
        );
    }
    assert_eq!(a.len(), b.len(), "event counts");
}

/// Stored live and re-encoded, the recordings hold the same events; the live one is the
/// camera's stream plus a few restated words.
fn compare_modes(
    stream: &Path,
    chunks: &Path,
    geometry: Geometry,
    faults: EventFaults,
) -> (usize, u64, u64) {
    let dir = tempfile::tempdir().unwrap();
    let (live, encoded) = (dir.path().join("live"), dir.path().join("encoded"));
    record_stream(stream, chunks, geometry, faults.clone(), &live, true);
    record_stream(stream, chunks, geometry, faults, &encoded, false);
    let (rl, el, tl) = read_all(&live);
    let (re, ee, te) = read_all(&encoded);
    same_events(&el, &ee);
    assert_eq!(tl, te, "triggers");
    assert_eq!(rl.manifest().status.digests, re.manifest().status.digests);
    assert_eq!(rl.triggers(), &tl[..], "triggers.csv = events.raw edges");
    check_windows(&rl, &el, &tl);
    let bytes = |r: &SequenceReader| r.stream_range().end - r.stream_range().start;
    (el.len(), bytes(&rl), bytes(&re))
}

fn write_chunks(dir: &Path, total: usize, sizes: &[usize]) -> PathBuf {
    let mut text = String::new();
    let (mut at, mut k) = (0usize, 0usize);
    while at < total {
        let n = sizes[k % sizes.len()].min(total - at);
        text.push_str(&format!("{} {n}\n", 1_000_000 + k as i64 * 1_000));
        at += n;
        k += 1;
    }
    let path = dir.join("chunks.txt");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn the_ros_stream_stored_as_it_came_reads_back_like_re_encoded() {
    let Some((stream, chunks)) = common::ros_stream_files() else {
        return;
    };
    let source_len = std::fs::metadata(&stream).unwrap().len();
    let (n, live, encoded) = compare_modes(
        &stream,
        &chunks,
        Geometry::new(640, 480),
        EventFaults::none(),
    );
    assert_eq!(n, 343_474);
    eprintln!("source {source_len} B, stored live {live} B, re-encoded {encoded} B");
    // The camera's bytes, plus 8 bytes per resume point and a re-encoded first packet.
    assert!(
        live.abs_diff(source_len) * 100 < source_len,
        "{live} vs {source_len}"
    );
}

#[test]
fn word_splits_wraps_and_lost_packets_stay_exact() {
    let Some(stream) = common::shared_file(common::EVT3_EVK4) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let header =
        evshutter::rig::formats::raw_header::RawHeader::parse(&std::fs::read(&stream).unwrap()).len;
    let total = std::fs::metadata(&stream).unwrap().len() as usize - header;
    // Odd sizes: words split across most packet boundaries.
    let chunks = write_chunks(dir.path(), total, &[4_097, 16_383, 1, 65_535, 2_048]);
    let (n, live, _) = compare_modes(
        &stream,
        &chunks,
        Geometry::new(1280, 720),
        EventFaults::none(),
    );
    assert_eq!(n, 1_218_618);
    assert!(live.abs_diff(total as u64) * 100 < total as u64);
    let faults = EventFaults {
        seed: 11,
        drop_packet: 0.02,
        short_packet: 0.02,
        ..EventFaults::default()
    };
    // Lost and cut packets of odd sizes: the decoder realigns to the word grid after each
    // loss (the device reports the bytes lost), so no garbage words follow.
    let (n, _, _) = compare_modes(&stream, &chunks, Geometry::new(1280, 720), faults);
    assert!(n < 1_218_618 && n > 1_000_000, "{n}");
    // Garbage would show as off-grid triggers or times beyond the file's.
    let dir3 = tempfile::tempdir().unwrap();
    let out = dir3.path().join("faulty");
    record_stream(
        &stream,
        &chunks,
        Geometry::new(1280, 720),
        EventFaults {
            seed: 11,
            drop_packet: 0.02,
            short_packet: 0.02,
            ..EventFaults::default()
        },
        &out,
        true,
    );
    let (_, ev, tr) = read_all(&out);
    assert!(
        tr.is_empty(),
        "{} trigger edges from misaligned words",
        tr.len()
    );
    assert!(*ev.t.last().unwrap() <= 21_968_221);
}
