//! The sequence format end to end: write → read reproduces events (all four digests), frames
//! (pixel-exact) and timestamps; window reads through the index equal a brute-force filter; a
//! recording stopped or cut anywhere reads back up to its last complete frame with an honest
//! report; bad input gives errors that name the file, field and value.
use std::path::{Path, PathBuf};

use evshutter_rig::device::{Image, ImageLayout, PixelFormat};
use evshutter_rig::events::{EventBuffer, Geometry, StreamSummary, TriggerEvent};
use evshutter_rig::formats::evt3::{Evt3Decoder, Evt3Encoder};
use evshutter_rig::formats::file::{EventReader, OpenOptions};
use evshutter_rig::formats::{StreamDecoder, StreamEncoder, TimePolicy};
use evshutter_rig::rng::SplitMix64;
use evshutter_rig::sequence::{
    Durability, EventSensor, FrameMeta, FrameSensor, LossRecord, Manifest, RecoveryIssue,
    SequenceReader, SequenceWriter, WriterOptions, EVENTS_FILE, FRAMES_FILE, INDEX_FILE,
    MANIFEST_FILE, TRIGGERS_FILE,
};
use evshutter_rig::sync::{ExposureWindow, WindowOrigin};
use proptest::prelude::*;

use crate::common::pulse;

const GEOMETRY: Geometry = Geometry::new(640, 480);
const STROBE: u8 = 0;

/// A synthetic recording: CD events with runs (vectors), bursts and gaps, starting past two
/// wraps of the 24-bit EVT 3.0 clock; a strobe of `frames` exposures (5 ms every 20 ms) on
/// channel 0 and a 1 kHz loopback on channel 6; one frame per exposure.
struct Recording {
    events: EventBuffer,
    triggers: Vec<TriggerEvent>,
    frames: Vec<(FrameMeta, Image)>,
    /// Per frame: the event time up to which events are written before it (its exposure end).
    commit_at: Vec<i64>,
}

fn recording(seed: u64, frames: usize, format: PixelFormat) -> Recording {
    recording_from(2 * (1 << 24) + 1_234_567, seed, frames, format)
}

fn recording_from(t0: i64, seed: u64, frames: usize, format: PixelFormat) -> Recording {
    let mut rng = SplitMix64::new(seed);
    let span = frames as i64 * 20_000 + 10_000;
    let mut events = EventBuffer::new();
    let mut t = t0;
    while t < t0 + span {
        t += match rng.below(100) {
            0 => 3_000 + rng.below(9_000) as i64, // a quiet gap (crosses index intervals)
            1..=30 => 0,
            _ => rng.below(40) as i64,
        };
        if t >= t0 + span {
            break;
        }
        let y = rng.below(GEOMETRY.height as u64) as u16;
        let on = rng.below(2) == 0;
        if rng.below(4) == 0 {
            let x0 = rng.below(600) as u16;
            for k in 0..(2 + rng.below(30) as u16) {
                events.push(x0 + k, y, t, on);
            }
        } else {
            events.push(rng.below(GEOMETRY.width as u64) as u16, y, t, on);
        }
    }
    let mut triggers = Vec::new();
    let mut frame_list = Vec::new();
    for k in 0..frames {
        let start = t0 + 1_000 + k as i64 * 20_000;
        let end = start + 5_000;
        triggers.extend(pulse(STROBE, start, end));
        let meta = FrameMeta {
            frame_id: 100 + k as u64,
            device_ns: 7_000_000_000 + k as i64 * 20_000_123,
            host_ns: Some(1_700_000_000_000_000_000 + k as i64 * 20_000_000),
            exposure: Some(ExposureWindow {
                start,
                end,
                origin: if k % 3 == 1 {
                    WindowOrigin::EndFilled
                } else {
                    WindowOrigin::Measured
                },
            }),
        };
        frame_list.push((meta, image(&mut rng, format)));
    }
    let mut lt = t0;
    while lt < t0 + span {
        triggers.extend(pulse(6, lt, lt + 500));
        lt += 1_000;
    }
    triggers.sort_by_key(|t| t.t);
    let commit_at = frame_list
        .iter()
        .map(|(m, _)| m.exposure.map_or(0, |w| w.end + 1))
        .collect();
    Recording {
        events,
        triggers,
        frames: frame_list,
        commit_at,
    }
}

fn image(rng: &mut SplitMix64, format: PixelFormat) -> Image {
    let layout = ImageLayout::new(24, 16, format);
    let n = layout.byte_len().unwrap();
    let data: Vec<u8> = if format.is_float() {
        (0..n / 4)
            .flat_map(|i| {
                let v = match i % 7 {
                    0 => f32::from_bits(rng.next_u64() as u32),
                    1 => -0.0,
                    _ => (rng.below(1 << 20) as f32) / 4096.0 - 100.0,
                };
                v.to_le_bytes()
            })
            .collect()
    } else {
        (0..n).map(|_| rng.next_u64() as u8).collect()
    };
    Image::new(layout, data).unwrap()
}

fn manifest(format: PixelFormat) -> Manifest {
    let mut m = Manifest::new(
        EventSensor::new(GEOMETRY),
        Some(FrameSensor::new(24, 16, format)),
    );
    m.rig.name = "test rig".into();
    m.rig.strobe_channel = Some(STROBE);
    m.provenance.source = "rig/tests/sequence.rs".into();
    m
}

fn options() -> WriterOptions {
    WriterOptions {
        index_interval_us: 2_000,
        index_interval_bytes: 16 << 10,
        checkpoint_interval_us: 30_000,
        durability: Durability::Flush,
        digests: true,
        ..WriterOptions::default()
    }
}

/// Writes `rec` interleaved as a recorder would: events up to each frame's exposure end, then
/// the frame. Returns the writer unfinished.
fn write_interleaved(
    dir: &Path,
    rec: &Recording,
    format: PixelFormat,
    opts: WriterOptions,
) -> SequenceWriter {
    let mut w = SequenceWriter::create(dir, &manifest(format), opts).unwrap();
    let (mut i, mut k) = (0, 0);
    for ((meta, img), &until) in rec.frames.iter().zip(&rec.commit_at) {
        let j = rec.events.t.partition_point(|&t| t < until);
        let kk = rec.triggers.partition_point(|t| t.t < until);
        // Uneven chunks, as packets come.
        let mid = i + (j - i) / 3;
        let t_mid = rec.events.t.get(mid).copied().unwrap_or(until).min(until);
        let km = k + rec.triggers[k..kk].partition_point(|t| t.t < t_mid);
        w.write_events(rec.events.as_slice().range(i, mid), &rec.triggers[k..km])
            .unwrap();
        w.write_events(rec.events.as_slice().range(mid, j), &rec.triggers[km..kk])
            .unwrap();
        w.write_frame(meta, img.view()).unwrap();
        (i, k) = (j, kk);
    }
    w.write_events(
        rec.events.as_slice().range(i, rec.events.len()),
        &rec.triggers[k..],
    )
    .unwrap();
    w
}

fn summary(events: &EventBuffer, triggers: &[TriggerEvent]) -> StreamSummary {
    let mut s = StreamSummary::new();
    s.add_events(events.as_slice());
    s.add_triggers(triggers);
    s
}

fn read_all(r: &SequenceReader) -> (EventBuffer, Vec<TriggerEvent>) {
    r.event_reader().unwrap().read_all().unwrap()
}

fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}

#[test]
fn write_then_read_reproduces_everything() {
    for (seed, format) in [
        (1, PixelFormat::Mono16),
        (2, PixelFormat::Mono8),
        (3, PixelFormat::Rgb16),
        (4, PixelFormat::Mono32f),
        (5, PixelFormat::Rgb32f),
    ] {
        let rec = recording(seed, 12, format);
        let dir = tmp();
        let seq = dir.path().join("seq");
        let w = write_interleaved(&seq, &rec, format, options());
        let written = w.finish().unwrap();
        assert!(written.status.complete);

        let r = SequenceReader::open(&seq).unwrap();
        assert!(
            r.recovery().is_clean(),
            "{format}: {:?}",
            r.recovery().lines()
        );
        let (events, triggers) = read_all(&r);
        let want = summary(&rec.events, &rec.triggers);
        let got = summary(&events, &triggers);
        assert_eq!(got.digests(), want.digests(), "{format}: all four digests");
        assert_eq!(events, rec.events);
        assert_eq!(triggers, rec.triggers, "triggers from events.raw");
        assert_eq!(r.triggers(), &rec.triggers[..], "triggers.csv");
        assert_eq!(got.triggers, want.triggers);
        let status = &r.manifest().status;
        assert_eq!(status.digests.as_ref().unwrap().t, want.digests().t);
        assert_eq!(status.events, Some(rec.events.len() as u64));
        assert_eq!(status.on_events, Some(want.on));
        assert_eq!(r.event_count(), Some(rec.events.len() as u64));
        assert_eq!(
            r.time_range(),
            Some((
                rec.events.t[0].min(rec.triggers[0].t),
                rec.events
                    .t
                    .last()
                    .copied()
                    .unwrap()
                    .max(rec.triggers.last().unwrap().t)
            ))
        );

        assert_eq!(r.frames().len(), rec.frames.len());
        for (i, (meta, img)) in rec.frames.iter().enumerate() {
            assert_eq!(&r.frames()[i].meta(), meta, "timestamps exactly");
            assert_eq!(
                &r.read_frame(i).unwrap(),
                img,
                "{format}: frame {i} pixel-exact"
            );
        }
        let ext = if format.is_float() { "exr" } else { "png" };
        assert!(r.frames()[0].file.ends_with(ext));
        assert!(r.index().len() > 50, "{} entries", r.index().len());
    }
}

#[test]
fn events_raw_is_a_prophesee_file_other_tools_open() {
    let rec = recording(9, 3, PixelFormat::Mono8);
    let dir = tmp();
    let seq = dir.path().join("seq");
    write_interleaved(&seq, &rec, PixelFormat::Mono8, options())
        .finish()
        .unwrap();
    let path = seq.join(EVENTS_FILE);
    let bytes = std::fs::read(&path).unwrap();
    let text = String::from_utf8_lossy(&bytes[..400]);
    assert!(text.starts_with("% "), "{text}");
    assert!(
        text.contains("% format EVT3;height=480;width=640\n"),
        "{text}"
    );
    assert!(
        text.contains("% evt 3.0\n") && text.contains("% end\n"),
        "{text}"
    );
    // Opened by header detection alone, as `evshutter inspect` does.
    let mut reader = EventReader::open(&path, &OpenOptions::default()).unwrap();
    assert_eq!(reader.geometry(), Some(GEOMETRY));
    let (events, triggers) = reader.read_all().unwrap();
    assert_eq!((events, triggers), (rec.events, rec.triggers));
    assert!(!reader.decode_stats().unwrap().lost_data());
}

#[test]
fn window_reads_equal_a_brute_force_filter() {
    let rec = recording(11, 20, PixelFormat::Mono8);
    let dir = tmp();
    let seq = dir.path().join("seq");
    write_interleaved(&seq, &rec, PixelFormat::Mono8, options())
        .finish()
        .unwrap();
    let r = SequenceReader::open(&seq).unwrap();
    let (t_first, t_last) = r.time_range().unwrap();
    let file_bytes = std::fs::metadata(seq.join(EVENTS_FILE)).unwrap().len();
    let mut rng = SplitMix64::new(5);
    let mut windows = vec![
        (i64::MIN, i64::MAX),
        (0, t_first),
        (t_first, t_first + 1),
        (t_last, t_last + 1),
        (t_last + 1, t_last + 100),
        (t_first + 500, t_first + 500),
    ];
    // Windows starting exactly on index entry times.
    for e in r.index().iter().step_by(17) {
        windows.push((e.t_us, e.t_us + 1));
        windows.push((e.t_us - 1, e.t_us + 3_000));
    }
    for _ in 0..300 {
        let a = t_first - 100 + rng.below((t_last - t_first + 200) as u64) as i64;
        windows.push((a, a + rng.below(8_000) as i64));
    }
    for (t0, t1) in windows {
        let mut events = EventBuffer::new();
        let mut triggers = Vec::new();
        let read = r.read_window(t0, t1, &mut events, &mut triggers).unwrap();
        let want = rec.events.time_range(t0, t1).to_buffer();
        let want_triggers: Vec<_> = rec
            .triggers
            .iter()
            .filter(|t| t.t >= t0 && t.t < t1)
            .copied()
            .collect();
        assert_eq!(events, want, "window {t0}..{t1}");
        assert_eq!(triggers, want_triggers, "window {t0}..{t1}");
        assert!(
            !read.decode.lost_data(),
            "resume points are exact: {:?}",
            read.decode
        );
        if t1.saturating_sub(t0) <= 8_000 && t0 > t_first {
            // Cost ∝ window: at most the window plus two index intervals of data.
            let span_bytes = bytes_between(&r, t0 - 2 * 2_000, t1 + 2 * 2_000) + 3 * (16 << 10);
            assert!(
                read.bytes_read <= span_bytes,
                "window {t0}..{t1} read {} of {file_bytes} bytes",
                read.bytes_read
            );
        }
    }
}

/// Bytes of `events.raw` between two times, from the index.
fn bytes_between(r: &SequenceReader, t0: i64, t1: i64) -> u64 {
    let idx = r.index();
    let a = idx
        .iter()
        .rev()
        .find(|e| e.t_us < t0)
        .map_or(r.stream_range().start, |e| e.offset);
    let b = idx
        .iter()
        .find(|e| e.t_us >= t1)
        .map_or(r.stream_range().end, |e| e.offset);
    b - a
}

/// A recording killed mid-write (nothing flushed since the last commit) — the state `kill -9`
/// leaves — and then cut further at random points of every file.
#[test]
fn a_stopped_recording_reads_back_to_its_last_complete_frame() {
    let format = PixelFormat::Mono16;
    let rec = recording(21, 15, format);
    let dir = tmp();
    let seq = dir.path().join("seq");
    let w = write_interleaved(&seq, &rec, format, options());
    w.note_loss(&LossRecord {
        source: "events".into(),
        kind: "overflow".into(),
        count: 2,
        bytes: Some(4096),
        ..LossRecord::default()
    })
    .unwrap();
    // The process dies: buffered bytes never reach the files, nothing is finished.
    std::mem::forget(w);

    let r = SequenceReader::open(&seq).unwrap();
    let report = r.recovery();
    assert!(!report.complete);
    assert!(
        report.issues.contains(&RecoveryIssue::Incomplete),
        "{:?}",
        report.lines()
    );
    assert_eq!(
        r.frames().len(),
        rec.frames.len(),
        "every committed frame survives"
    );
    assert_eq!(r.losses().len(), 1);
    assert_eq!(r.losses()[0].bytes, Some(4096));
    let (events, triggers) = read_all(&r);
    check_prefix(&rec, &events, &triggers);
    let durable = report.durable_until_us.unwrap();
    // write_frame checkpointed the events first: everything before the last frame is there.
    let until = rec.frames.last().unwrap().0.exposure.unwrap().end + 1;
    assert!(events.len() >= rec.events.t.partition_point(|&t| t < until));
    assert!(triggers.len() >= rec.triggers.partition_point(|t| t.t < until));
    let last = events
        .t
        .last()
        .copied()
        .unwrap()
        .max(triggers.last().unwrap().t);
    assert!(
        last >= durable,
        "everything up to the last checkpoint ({durable}) is there: {last}"
    );
    assert_eq!(r.event_count(), Some(events.len() as u64));

    // Now cut every file at random points, many times.
    let pristine = copy_dir(&seq, &dir.path().join("pristine"));
    let mut rng = SplitMix64::new(77);
    for round in 0..40 {
        let work = dir.path().join(format!("cut{round}"));
        copy_dir(&pristine, &work);
        let mut cut_frames = Vec::new();
        for file in [EVENTS_FILE, INDEX_FILE, TRIGGERS_FILE, FRAMES_FILE] {
            if rng.below(3) != 0 {
                cut_random(&work.join(file), &mut rng);
            }
        }
        if rng.below(2) == 0 {
            // Cut the last frame's file in the middle (a torn PNG).
            let last = work.join(format!("frames/{:06}.png", rec.frames.len() - 1));
            cut_random(&last, &mut rng);
            cut_frames.push(rec.frames.len() - 1);
        }
        let r = SequenceReader::open(&work).unwrap_or_else(|e| panic!("round {round}: {e}"));
        let report = r.recovery();
        // Frames: a prefix of what was written, each pixel-exact; a cut one is reported.
        for (i, f) in r.frames().iter().enumerate() {
            assert_eq!(f.meta(), rec.frames[i].0, "round {round}");
            assert_eq!(
                r.read_frame(i).unwrap(),
                rec.frames[i].1,
                "round {round} frame {i}"
            );
        }
        let rows = frame_rows(&work);
        assert_eq!(
            r.frames().len() + report.frames_dropped(),
            rows,
            "round {round}: {:?}",
            report.lines()
        );
        for &i in &cut_frames {
            if i < rows {
                assert!(
                    report.frames_dropped() >= 1,
                    "round {round}: {:?}",
                    report.lines()
                );
            } else {
                assert!(
                    report
                        .issues
                        .iter()
                        .any(|x| matches!(x, RecoveryIssue::OrphanFrameFile { .. })),
                    "round {round}: {:?}",
                    report.lines()
                );
            }
        }
        // Events: a prefix of what was written.
        let (events, triggers) = read_all(&r);
        check_prefix(&rec, &events, &triggers);
        assert_eq!(r.event_count(), Some(events.len() as u64), "round {round}");
        assert!(
            rec.triggers.starts_with(r.triggers()),
            "round {round}: triggers.csv is a prefix"
        );
        // Window reads on what survived equal the brute-force filter of it.
        let (t_first, t_last) = r.time_range().unwrap_or((0, 0));
        for _ in 0..20 {
            let a = t_first + rng.below((t_last - t_first + 1) as u64) as i64;
            let b = a + rng.below(10_000) as i64;
            let (mut we, mut wt) = (EventBuffer::new(), Vec::new());
            r.read_window(a, b, &mut we, &mut wt).unwrap();
            assert_eq!(
                we,
                events.time_range(a, b).to_buffer(),
                "round {round} window {a}..{b}"
            );
            let want: Vec<_> = triggers
                .iter()
                .filter(|t| t.t >= a && t.t < b)
                .copied()
                .collect();
            assert_eq!(wt, want, "round {round} window {a}..{b}");
        }
        // Every cut is reported somewhere.
        assert!(!report.issues.is_empty());
    }
}

fn check_prefix(rec: &Recording, events: &EventBuffer, triggers: &[TriggerEvent]) {
    assert!(events.len() <= rec.events.len());
    assert_eq!(
        events,
        &rec.events.as_slice().range(0, events.len()).to_buffer(),
        "events are a prefix"
    );
    assert!(rec.triggers.starts_with(triggers), "triggers are a prefix");
}

fn frame_rows(seq: &Path) -> usize {
    let text = std::fs::read_to_string(seq.join(FRAMES_FILE)).unwrap_or_default();
    text.matches('\n').count().saturating_sub(1)
}

fn cut_random(path: &Path, rng: &mut SplitMix64) {
    let len = std::fs::metadata(path).unwrap().len();
    let at = rng.below(len + 1);
    let f = std::fs::OpenOptions::new().write(true).open(path).unwrap();
    f.set_len(at).unwrap();
}

fn copy_dir(from: &Path, to: &Path) -> PathBuf {
    std::fs::create_dir_all(to.join("frames")).unwrap();
    for entry in walk(from) {
        let rel = entry.strip_prefix(from).unwrap();
        std::fs::copy(&entry, to.join(rel)).unwrap();
    }
    to.to_path_buf()
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(walk(&p));
        } else {
            out.push(p);
        }
    }
    out
}

#[test]
fn missing_marker_manifest_and_torn_frames_are_reported() {
    let format = PixelFormat::Mono8;
    let rec = recording(31, 6, format);
    let dir = tmp();
    let seq = dir.path().join("seq");
    write_interleaved(&seq, &rec, format, options())
        .finish()
        .unwrap();

    // The completion marker deleted: everything is still there and read exactly.
    let text = std::fs::read_to_string(seq.join(MANIFEST_FILE)).unwrap();
    assert!(text.contains("complete = true"));
    std::fs::write(
        seq.join(MANIFEST_FILE),
        text.replace("complete = true", "complete = false"),
    )
    .unwrap();
    let r = SequenceReader::open(&seq).unwrap();
    assert_eq!(r.recovery().issues, vec![RecoveryIssue::Incomplete]);
    assert_eq!(read_all(&r).0, rec.events);
    assert_eq!(r.frames().len(), 6);
    std::fs::write(seq.join(MANIFEST_FILE), &text).unwrap();

    // A frame in the middle cut short: dropped and named; the others are fine.
    let third = seq.join("frames/000002.png");
    let len = std::fs::metadata(&third).unwrap().len();
    std::fs::OpenOptions::new()
        .write(true)
        .open(&third)
        .unwrap()
        .set_len(len / 2)
        .unwrap();
    let r = SequenceReader::open(&seq).unwrap();
    assert!(r.recovery().complete);
    let dropped: Vec<_> = r
        .recovery()
        .issues
        .iter()
        .filter_map(|i| match i {
            RecoveryIssue::FrameDropped { frame_id, file, .. } => Some((*frame_id, file.clone())),
            _ => None,
        })
        .collect();
    assert_eq!(dropped, vec![(102, "frames/000002.png".to_string())]);
    assert_eq!(
        r.frames().iter().map(|f| f.frame_id).collect::<Vec<_>>(),
        vec![100, 101, 103, 104, 105]
    );

    // An orphan file (the frame being written when the recording stopped).
    std::fs::write(seq.join("frames/000006.png"), b"\x89PNG partial").unwrap();
    let r = SequenceReader::open(&seq).unwrap();
    assert!(r
        .recovery()
        .issues
        .contains(&RecoveryIssue::OrphanFrameFile {
            file: "frames/000006.png".into(),
            bytes: 12
        }));

    // No manifest at all: the events still read, from the events.raw header's facts.
    std::fs::remove_file(seq.join(MANIFEST_FILE)).unwrap();
    let r = SequenceReader::open(&seq).unwrap();
    assert!(r
        .recovery()
        .issues
        .contains(&RecoveryIssue::ManifestMissing));
    assert_eq!(r.geometry(), GEOMETRY);
    assert_eq!(read_all(&r).0, rec.events);
    assert!(r.recovery().lines().iter().all(|l| !l.is_empty()));

    // A complete sequence cut afterwards says how much is missing.
    let seq2 = dir.path().join("seq2");
    write_interleaved(&seq2, &rec, format, options())
        .finish()
        .unwrap();
    let ev = seq2.join(EVENTS_FILE);
    let len = std::fs::metadata(&ev).unwrap().len();
    std::fs::OpenOptions::new()
        .write(true)
        .open(&ev)
        .unwrap()
        .set_len(len - 1001)
        .unwrap();
    let r = SequenceReader::open(&seq2).unwrap();
    assert!(
        r.recovery().issues.contains(&RecoveryIssue::EventsShorter {
            recorded: len,
            found: len - 1001
        }),
        "{:?}",
        r.recovery().lines()
    );
    assert!(r
        .recovery()
        .issues
        .contains(&RecoveryIssue::EventsTornWord { bytes: 1 }));
    let (events, _) = read_all(&r);
    assert_eq!(r.event_count(), Some(events.len() as u64));
}

#[test]
fn bad_input_names_file_field_and_value() {
    let dir = tmp();
    let seq = dir.path().join("seq");
    let mut w = SequenceWriter::create(&seq, &manifest(PixelFormat::Mono8), options()).unwrap();
    let mut ev = EventBuffer::new();
    ev.push(700, 5, 100, true);
    let err = w.write_events(ev.as_slice(), &[]).unwrap_err().to_string();
    assert!(
        err.contains("events.raw") && err.contains("(x, y)") && err.contains("(700, 5)"),
        "{err}"
    );
    let mut ev = EventBuffer::new();
    ev.push(1, 5, 100, true);
    ev.push(1, 5, 90, true);
    let err = w.write_events(ev.as_slice(), &[]).unwrap_err().to_string();
    assert!(err.contains("event 1 t") && err.contains("\"90\""), "{err}");
    let err = w
        .write_events(
            EventBuffer::new().as_slice(),
            &[TriggerEvent {
                t: 5,
                channel: 16,
                rising: true,
            }],
        )
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("trigger 0 channel") && err.contains("\"16\""),
        "{err}"
    );
    let img = Image::new(ImageLayout::new(8, 8, PixelFormat::Mono8), vec![0; 64]).unwrap();
    let meta = FrameMeta {
        frame_id: 1,
        device_ns: 0,
        host_ns: None,
        exposure: None,
    };
    let err = w.write_frame(&meta, img.view()).unwrap_err().to_string();
    assert!(
        err.contains("frames.csv") && err.contains("8x8 Mono8") && err.contains("24x16 Mono8"),
        "{err}"
    );
    // A refused call wrote nothing: the writer goes on.
    let mut ev = EventBuffer::new();
    ev.push(1, 5, 100, true);
    w.write_events(ev.as_slice(), &[]).unwrap();
    w.finish().unwrap();
    assert!(
        SequenceWriter::create(&seq, &manifest(PixelFormat::Mono8), options()).is_err(),
        "never writes over a sequence"
    );

    // Corrupt records inside a table are errors naming the line and column.
    let text = std::fs::read_to_string(seq.join(TRIGGERS_FILE)).unwrap();
    std::fs::write(seq.join(TRIGGERS_FILE), format!("{text}12,x,1\n13,0,1\n")).unwrap();
    let err = SequenceReader::open(&seq).err().unwrap().to_string();
    assert!(
        err.contains("triggers.csv") && err.contains("column `channel`") && err.contains("\"x\""),
        "{err}"
    );
    std::fs::write(seq.join(TRIGGERS_FILE), text).unwrap();

    let m = std::fs::read_to_string(seq.join(MANIFEST_FILE)).unwrap();
    std::fs::write(
        seq.join(MANIFEST_FILE),
        m.replace("format_version = 1", "format_version = 99"),
    )
    .unwrap();
    let err = SequenceReader::open(&seq).err().unwrap().to_string();
    assert!(
        err.contains("sequence.toml") && err.contains("format_version") && err.contains("99"),
        "{err}"
    );
    std::fs::write(
        seq.join(MANIFEST_FILE),
        m.replace("width = 640", "width = 320"),
    )
    .unwrap();
    let err = SequenceReader::open(&seq).err().unwrap().to_string();
    assert!(
        err.contains("event_sensor") && err.contains("640x480"),
        "{err}"
    );
}

#[test]
fn halves_write_from_two_threads() {
    let format = PixelFormat::Mono8;
    let rec = recording(41, 8, format);
    let dir = tmp();
    let seq = dir.path().join("seq");
    let w = SequenceWriter::create(&seq, &manifest(format), options()).unwrap();
    let (mut events, mut frames) = w.into_parts();
    std::thread::scope(|s| {
        s.spawn(|| {
            for (meta, img) in &rec.frames {
                frames.write_frame(meta, img.view()).unwrap();
            }
        });
        for chunk in 0..4 {
            let n = rec.events.len();
            let (a, b) = (n * chunk / 4, n * (chunk + 1) / 4);
            let ta = if chunk == 0 {
                i64::MIN
            } else {
                rec.events.t[a]
            };
            let tb = if chunk == 3 {
                i64::MAX
            } else {
                rec.events.t[b]
            };
            let trig: Vec<_> = rec
                .triggers
                .iter()
                .filter(|t| t.t >= ta && t.t < tb)
                .copied()
                .collect();
            events
                .write(rec.events.as_slice().range(a, b), &trig)
                .unwrap();
        }
    });
    let m = SequenceWriter::from_parts(events, frames)
        .unwrap()
        .finish()
        .unwrap();
    assert_eq!(m.status.frames, Some(8));
    let r = SequenceReader::open(&seq).unwrap();
    assert!(r.recovery().is_clean(), "{:?}", r.recovery().lines());
    assert_eq!(read_all(&r), (rec.events, rec.triggers));
}

/// One synthetic stream piece for the resync property.
fn stream() -> impl Strategy<Value = Vec<(i64, u16, u16, bool, bool)>> {
    // (time step, x, y, on, resync after this event)
    prop::collection::vec(
        (
            prop_oneof![4 => 0i64..3, 2 => 0i64..5000, 1 => (1i64 << 23)..(1i64 << 25)],
            0u16..640,
            0u16..480,
            any::<bool>(),
            prop::bool::weighted(0.1),
        ),
        1..400,
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(crate::common::proptest_cases(64)))]

    /// After `force_resync`, decoding from that byte offset with `resume_at(time_us)` gives
    /// exactly the rest of the stream, whatever came before (wraps of the 24-bit clock too).
    #[test]
    fn resync_points_are_exact_resume_points(
        pieces in stream(),
        start in prop_oneof![Just(0i64), 0i64..(1 << 26)],
    ) {
        let mut events = EventBuffer::new();
        let mut t = start;
        let mut resync_after = Vec::new();
        for (i, &(dt, x, y, on, r)) in pieces.iter().enumerate() {
            t += dt;
            events.push(x, y, t, on);
            if r { resync_after.push(i + 1); }
        }
        let mut enc = Evt3Encoder::new();
        let mut out = Vec::new();
        let mut points = Vec::new(); // (byte offset, decoder time, events before)
        let mut done = 0;
        for &cut in &resync_after {
            enc.encode(events.as_slice().range(done, cut), &[], &mut out).unwrap();
            enc.force_resync();
            points.push((out.len(), enc.time_us().unwrap(), cut));
            done = cut;
        }
        enc.encode(events.as_slice().range(done, events.len()), &[], &mut out).unwrap();
        // From the start of the stream, times count from the encoder's time base.
        let mut full = Evt3Decoder::new(None, TimePolicy::Monotonic)
            .with_time_base(enc.time_base_us().unwrap_or(0));
        let (mut all, mut none) = (EventBuffer::new(), Vec::new());
        full.decode(&out, &mut all, &mut none);
        prop_assert_eq!(&all, &events);
        for (offset, t_us, before) in points {
            let mut d = Evt3Decoder::resume_at(None, TimePolicy::Monotonic, t_us);
            let (mut rest, mut tr) = (EventBuffer::new(), Vec::new());
            d.decode(&out[offset..], &mut rest, &mut tr);
            prop_assert_eq!(rest, events.as_slice().range(before, events.len()).to_buffer());
            prop_assert_eq!(d.stats().time_regressions, 0);
            prop_assert!(!d.stats().lost_data());
        }
    }
}

/// Bytes overwritten anywhere in any file: opening and reading give results or errors, never a
/// panic.
#[test]
fn corrupt_bytes_never_panic() {
    let format = PixelFormat::Rgb32f;
    let rec = recording(51, 4, format);
    let dir = tmp();
    let seq = dir.path().join("seq");
    write_interleaved(&seq, &rec, format, options())
        .finish()
        .unwrap();
    let files: Vec<PathBuf> = walk(&seq);
    let mut rng = SplitMix64::new(99);
    for round in 0..60 {
        let work = copy_dir(&seq, &dir.path().join(format!("c{round}")));
        for _ in 0..1 + rng.below(3) {
            let rel = files[rng.below(files.len() as u64) as usize]
                .strip_prefix(&seq)
                .unwrap()
                .to_path_buf();
            let path = work.join(rel);
            let mut bytes = std::fs::read(&path).unwrap();
            if bytes.is_empty() {
                continue;
            }
            for _ in 0..1 + rng.below(8) {
                let i = rng.below(bytes.len() as u64) as usize;
                bytes[i] = rng.next_u64() as u8;
            }
            std::fs::write(&path, bytes).unwrap();
        }
        let Ok(r) = SequenceReader::open(&work) else {
            continue;
        };
        let _ = r.recovery().lines();
        if let Some((a, b)) = r.time_range() {
            let (mut e, mut t) = (EventBuffer::new(), Vec::new());
            let _ = r.read_window(
                a,
                a.saturating_add(5_000).min(b.saturating_add(1)),
                &mut e,
                &mut t,
            );
        }
        for i in 0..r.frames().len() {
            let _ = r.read_frame(i);
        }
        if let Ok(mut reader) = r.event_reader() {
            let _ = reader.read_all();
        }
    }
}

const FAERY_DIGESTS: &str = r#"
import sys, hashlib, numpy as np, faery
stream = faery.events_stream_from_file(sys.argv[1])
a = np.concatenate([chunk for chunk in stream])
w, h = stream.dimensions()
print(w, h, len(a))
print(hashlib.sha3_224(a["t"].astype("<u8").tobytes()).hexdigest())
print(hashlib.sha3_224(a["x"].astype("<u2").tobytes()).hexdigest())
print(hashlib.sha3_224(a["y"].astype("<u2").tobytes()).hexdigest())
print(hashlib.sha3_224(a["on"].astype("u1").tobytes()).hexdigest())
"#;

/// faery (another project's decoder) reads `events.raw`, resynchronisation points and a 24-bit
/// clock wrap included, to the same four digests. Needs `EVSHUTTER_FAERY_PYTHON` (set by
/// `.ci/run`). The stream starts before the first wrap: faery 0.7.1 misreads the TIME_HIGH steps
/// our EVT 3.0 encoder writes ahead of a stream that starts later (a codec matter, reported).
#[test]
fn faery_reads_events_raw() {
    let Ok(python) = std::env::var("EVSHUTTER_FAERY_PYTHON") else {
        eprintln!(
            "skipping: set EVSHUTTER_FAERY_PYTHON to a python with faery==0.7.1 (.ci/run does)"
        );
        return;
    };
    let rec = recording_from(16_700_000, 61, 10, PixelFormat::Mono8);
    assert!(rec.events.t[0] < 1 << 24 && *rec.events.t.last().unwrap() > 1 << 24);
    let dir = tmp();
    let seq = dir.path().join("seq");
    let opts = WriterOptions {
        index_interval_us: 300,
        index_interval_bytes: 2_000,
        ..options()
    };
    write_interleaved(&seq, &rec, PixelFormat::Mono8, opts)
        .finish()
        .unwrap();
    let out = std::process::Command::new(&python)
        .args(["-c", FAERY_DIGESTS])
        .arg(seq.join(EVENTS_FILE))
        .output()
        .expect("python runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let d = summary(&rec.events, &rec.triggers).digests();
    assert_eq!(lines[0], format!("640 480 {}", rec.events.len()));
    assert_eq!(
        &lines[1..5],
        &[d.t.as_str(), d.x.as_str(), d.y.as_str(), d.on.as_str()]
    );
}

/// Record without exposure windows, sync afterwards, store the windows and the calibration.
#[test]
fn windows_and_calibration_are_stored_after_recording() {
    use evshutter_rig::sequence::{update_exposures, update_manifest};
    use evshutter_rig::sync::{sync_frames, SyncConfig};
    let format = PixelFormat::Mono8;
    let mut rec = recording_from(1_000_000, 71, 12, format);
    rec.triggers.retain(|t| t.channel == STROBE);
    let want: Vec<_> = rec.frames.iter().map(|(m, _)| m.exposure).collect();
    for (k, (meta, _)) in rec.frames.iter_mut().enumerate() {
        meta.exposure = None;
        // Exposure start on the GS camera's own clock, ns.
        meta.device_ns = 3_000_000_000 + k as i64 * 20_000_000;
    }
    let dir = tmp();
    let seq = dir.path().join("seq");
    write_interleaved(&seq, &rec, format, options())
        .finish()
        .unwrap();

    let r = SequenceReader::open(&seq).unwrap();
    assert!(r.frames().iter().all(|f| f.exposure.is_none()));
    let stamps: Vec<_> = r.frames().iter().map(|f| f.stamp()).collect();
    let sync = sync_frames(r.triggers(), STROBE, &stamps, &SyncConfig::default()).unwrap();
    let updates: Vec<_> = r
        .frames()
        .iter()
        .zip(&sync.frames)
        .map(|(f, s)| (f.file.clone(), Some(s.window)))
        .collect();
    assert_eq!(update_exposures(&seq, &updates).unwrap(), 12);
    update_manifest(&seq, |m| {
        m.calibration
            .insert("file".into(), "calibration/rig.toml".into());
        m.status.complete = false; // ignored: the marker is kept
    })
    .unwrap();

    let r = SequenceReader::open(&seq).unwrap();
    assert!(r.recovery().is_clean(), "{:?}", r.recovery().lines());
    let got: Vec<_> = r.frames().iter().map(|f| f.exposure).collect();
    assert_eq!(
        got,
        want.iter()
            .map(|w| w.map(|w| ExposureWindow {
                origin: WindowOrigin::Measured,
                ..w
            }))
            .collect::<Vec<_>>()
    );
    assert_eq!(
        r.manifest()
            .calibration
            .get("file")
            .and_then(|v| v.as_str()),
        Some("calibration/rig.toml")
    );
    let err = update_exposures(&seq, &[("frames/999999.png".into(), None)])
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("frames.csv") && err.contains("999999"),
        "{err}"
    );
}

/// Frame `k` of an endless deterministic recording: its events and strobe edges (10 ms of event
/// time), its metadata and its image.
fn endless_chunk(k: u64) -> (EventBuffer, Vec<TriggerEvent>, FrameMeta, Image) {
    let mut rng = SplitMix64::new(1000 + k);
    let t0 = 100_000 + k as i64 * 10_000;
    let mut events = EventBuffer::new();
    let mut t = t0;
    while t < t0 + 10_000 {
        events.push(
            rng.below(640) as u16,
            rng.below(480) as u16,
            t,
            rng.below(2) == 1,
        );
        t += rng.below(4) as i64;
    }
    let (start, end) = (t0 + 2_000, t0 + 5_000);
    let triggers = vec![
        TriggerEvent {
            t: start,
            channel: STROBE,
            rising: true,
        },
        TriggerEvent {
            t: end,
            channel: STROBE,
            rising: false,
        },
    ];
    let meta = FrameMeta {
        frame_id: k,
        device_ns: k as i64 * 10_000_000,
        host_ns: None,
        exposure: Some(ExposureWindow {
            start,
            end,
            origin: WindowOrigin::Measured,
        }),
    };
    (events, triggers, meta, image(&mut rng, PixelFormat::Mono16))
}

/// `name`, a test of this module, as the test harness names it: its path without the crate's
/// name (`sequence::name`, since the tests of this crate are one binary, tests/main.rs).
fn harness_name(name: &str) -> String {
    match module_path!().split_once("::") {
        Some((_, module)) => format!("{module}::{name}"),
        None => name.to_string(),
    }
}

/// The child half of `sigkill_mid_write_loses_nothing_acknowledged`: records until killed,
/// printing `ack K` once frame K (and every event before it) is committed.
#[test]
fn sigkill_child_records_until_killed() {
    let Ok(dir) = std::env::var("EVSHUTTER_SEQUENCE_CHILD") else {
        return;
    };
    use std::io::Write;
    let opts = WriterOptions {
        durability: Durability::Fsync,
        ..options()
    };
    let mut w =
        SequenceWriter::create(Path::new(&dir), &manifest(PixelFormat::Mono16), opts).unwrap();
    let mut out = std::io::stdout();
    for k in 0..100_000 {
        let (events, triggers, meta, img) = endless_chunk(k);
        // Events in two writes, the frame at its exposure end: as a recorder does.
        let cut = events
            .t
            .partition_point(|&t| t < meta.exposure.unwrap().end + 1);
        w.write_events(events.as_slice().range(0, cut), &triggers)
            .unwrap();
        w.write_frame(&meta, img.view()).unwrap();
        writeln!(out, "ack {k}").unwrap();
        out.flush().unwrap();
        w.write_events(events.as_slice().range(cut, events.len()), &[])
            .unwrap();
    }
}

/// A recording process killed with SIGKILL mid-write: every frame it acknowledged, and every
/// event written before it, reads back exactly.
#[test]
fn sigkill_mid_write_loses_nothing_acknowledged() {
    use std::io::BufRead;
    let dir = tmp();
    let seq = dir.path().join("seq");
    let mut child = std::process::Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            harness_name("sigkill_child_records_until_killed").as_str(),
            "--nocapture",
            "--test-threads=1",
        ])
        .env("EVSHUTTER_SEQUENCE_CHILD", &seq)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let stdout = child.stdout.take().unwrap();
    let mut acked = None;
    for line in std::io::BufReader::new(stdout).lines() {
        let line = line.unwrap();
        if let Some(k) = line.strip_prefix("ack ") {
            let k: u64 = k.trim().parse().unwrap();
            acked = Some(k);
            if k >= 25 {
                break;
            }
        }
    }
    child.kill().unwrap(); // SIGKILL on Unix: no destructor, no flush
    child.wait().unwrap();
    let acked = acked.expect("the child acknowledged frames");

    let r = SequenceReader::open(&seq).unwrap();
    assert!(!r.recovery().complete);
    assert!(
        r.frames().len() as u64 > acked,
        "acknowledged {acked}, read {}",
        r.frames().len()
    );
    let (events, triggers) = read_all(&r);
    let mut want_events = EventBuffer::new();
    let mut want_triggers = Vec::new();
    for k in 0..r.frames().len() as u64 {
        let (e, t, meta, img) = endless_chunk(k);
        assert_eq!(r.frames()[k as usize].meta(), meta);
        assert_eq!(r.read_frame(k as usize).unwrap(), img);
        want_events.extend_from_slice(e.as_slice());
        want_triggers.extend(t);
    }
    let committed = want_events
        .t
        .partition_point(|&t| t <= r.frames().last().unwrap().exposure.unwrap().end);
    assert!(
        events.len() >= committed,
        "events before the last committed frame are all there"
    );
    let n = events.len().min(want_events.len());
    assert_eq!(
        events.as_slice().range(0, n).to_buffer(),
        want_events.as_slice().range(0, n).to_buffer()
    );
    assert!(want_triggers.starts_with(&triggers[..triggers.len().min(want_triggers.len())]));
    assert!(triggers.len() >= 2 * r.frames().len());
}
