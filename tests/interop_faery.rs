//! Files we write must open in other tools. faery 0.7.1 (PyPI) reads every `events.raw` and
//! converted file we produce — through every path that writes one — and must report the counts,
//! triggers and four SHA3-224 digests `evshutter inspect` reports for the same file.
//!
//! Needs a Python with faery: `.ci/run` installs it and sets `EVSHUTTER_FAERY_PYTHON`; without
//! it every test here skips with a message. `tests/faery_read.py` does faery's reading (adding
//! the `% evshutter_time_base_us` header value, which faery does not know, to its times).
//! (faery 0.7.1 refuses the OpenEB format name `EVT21`, so EVT 2.1 is not checked here.)
use crate::common;

use std::path::Path;
use std::process::Command;

use evshutter::rig::device::{Image, ImageLayout, PixelFormat};
use evshutter::rig::events::{EventBuffer, StreamSummary, TriggerEvent};
use evshutter::rig::formats::csv::CsvWriter;
use evshutter::rig::formats::file::EventWriter;
use evshutter::rig::formats::EventFormat;
use evshutter::rig::sequence::{
    Durability, EventSensor, FrameMeta, FrameSensor, Manifest, WriterOptions,
};
use evshutter::rig::sync::{ExposureWindow, WindowOrigin};
use evshutter::rig::Geometry;
use evshutter::synthetic::{dense_stream, moving_bar};
use serde_json::Value;

/// Three wraps of the 24-bit EVT 3.0 clock and 5 µs: the first time of a shifted stream, where
/// faery 0.7.1 misread the TIME_HIGH steps our encoder used to write up from 0.
const SHIFTED_START_US: i64 = 3 * (1 << 24) + 5;
/// 2⁵⁰ µs (35.7 years): bridged from 0 this took hundreds of MB; now it costs nothing.
const FAR_START_US: i64 = 1 << 50;

/// The python with faery, or `None` (with a message saying why the test skips).
fn faery_python() -> Option<String> {
    match std::env::var("EVSHUTTER_FAERY_PYTHON") {
        Ok(python) => Some(python),
        Err(_) => {
            eprintln!(
                "skipping: set EVSHUTTER_FAERY_PYTHON to a python with faery==0.7.1 (.ci/run does)"
            );
            None
        }
    }
}

/// What faery reads from `path` (and, for `.dat`, the trigger file beside it).
fn faery_reads(python: &str, path: &Path, trigger_dat: Option<&Path>) -> Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/faery_read.py");
    let mut cmd = Command::new(python);
    cmd.arg(script).arg(path);
    if let Some(t) = trigger_dat {
        cmd.arg(t);
    }
    let out = cmd.output().expect("python runs");
    assert!(
        out.status.success(),
        "faery failed on {}: {}",
        path.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("faery_read.py prints JSON")
}

/// What `evshutter inspect --json` reads from `path`.
fn we_read(path: &Path) -> Value {
    let text = common::run_evshutter(&["inspect", "--json", path.to_str().unwrap()]);
    serde_json::from_str(&text).expect("inspect --json prints JSON")
}

/// A JSON number or a decimal string (large sums) as an integer.
fn int(v: &Value) -> i128 {
    match v {
        Value::String(s) => s.parse().unwrap(),
        other => other.as_i64().map(i128::from).unwrap_or(-1),
    }
}

/// faery's reading of `path` equals ours: geometry, counts, first and last time, the four
/// digests, and the triggers (count, edges, Σt, edges per channel). Returns our reading.
fn assert_faery_agrees(python: &str, path: &Path, trigger_dat: Option<&Path>) -> Value {
    let ours = we_read(path);
    let theirs = faery_reads(python, path, trigger_dat);
    let name = path.display();
    for key in ["width", "height", "events", "on", "t_first_us", "t_last_us"] {
        assert_eq!(theirs[key], ours[key], "{name}: {key}");
    }
    assert_eq!(theirs["digests"], ours["digests"], "{name}: digests");
    let (a, b) = (&theirs["triggers"], &ours["triggers"]);
    for key in ["count", "rising", "falling"] {
        assert_eq!(a[key], b[key], "{name}: triggers {key}");
    }
    assert_eq!(
        int(&a["sum_t_us"]),
        int(&b["sum_t_us"]),
        "{name}: Σ trigger t"
    );
    assert_eq!(a["channels"], b["channels"], "{name}: triggers per channel");
    assert!(ours["events"].as_u64().unwrap() > 0, "{name}: no events");
    ours
}

fn path_str(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The `% evshutter_time_base_us` value of a file's header (0 when absent).
fn time_base(path: &Path) -> i64 {
    let bytes = std::fs::read(path).unwrap();
    let header = evshutter::rig::formats::raw_header::RawHeader::parse(&bytes);
    header
        .get("evshutter_time_base_us")
        .map_or(0, |v| v.parse().unwrap())
}

/// The library's writers (EVT 3.0, EVT 2.0, `.dat`) on a sparse stream with triggers and a
/// dense one written with vectors, shifted past three wraps of the 24-bit clock, with a 50 s gap.
#[test]
fn faery_reads_what_our_writers_write() {
    let Some(python) = faery_python() else {
        return;
    };
    let g = Geometry::new(1280, 720);
    let (mut events, mut triggers) = moving_bar(g, 400_000, 3000.0, 5);
    events.t.iter_mut().for_each(|t| *t += SHIFTED_START_US);
    triggers.iter_mut().for_each(|t| t.t += SHIFTED_START_US);
    let dense = dense_stream(g, 200_000, 0.9, 9);
    let offset = events.t.last().copied().unwrap_or(0) + 50_000_000;
    for i in 0..dense.len() {
        events.push(dense.x[i], dense.y[i], dense.t[i] + offset, dense.on[i]);
    }
    let mut ours = StreamSummary::new();
    ours.add_events(events.as_slice());
    let d = ours.digests();
    let dir = tempfile::tempdir().unwrap();
    for (name, format) in [
        ("a.raw", EventFormat::Evt3),
        ("b.raw", EventFormat::Evt2),
        ("c_td.dat", EventFormat::Dat),
    ] {
        let path = dir.path().join(name);
        let mut w = EventWriter::create(&path, format, Some(g), None).unwrap();
        w.write(events.as_slice(), &triggers).unwrap();
        w.finish().unwrap();
        let trigger_dat = (format == EventFormat::Dat).then(|| dir.path().join("c_trigger.dat"));
        let read = assert_faery_agrees(&python, &path, trigger_dat.as_deref());
        assert_eq!(read["digests"]["t"], d.t, "{name}");
        assert_eq!(read["events"], events.len() as u64, "{name}");
        assert_eq!(read["triggers"]["count"], triggers.len() as u64, "{name}");
    }
}

/// `record --mock-stream` of the shared ROS camera stream (EVT 3.0 without vectors, cut at its
/// USB packet boundaries): faery read none of these before the recorder stopped restating a
/// missing vector base as VECT_BASE_X 2047.
#[test]
fn faery_reads_a_recorded_camera_stream() {
    let Some(python) = faery_python() else {
        return;
    };
    let Some((stream, chunks)) = common::ros_stream_files() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ros");
    common::run_evshutter(&[
        "record",
        "--mock-stream",
        path_str(&stream),
        "--chunks",
        path_str(&chunks),
        "--geometry",
        "640x480",
        "--fast",
        "-o",
        path_str(&out),
    ]);
    let raw = out.join("events.raw");
    let read = assert_faery_agrees(&python, &raw, None);
    // The published reference values of the stream (shared/data/README.md).
    assert_eq!(read["events"], 343_474);
    assert_eq!(read["on"], 125_183);
    assert_eq!(read["triggers"]["channels"]["6"]["rising"], 2_079);
    assert_eq!(read["triggers"]["channels"]["6"]["falling"], 2_078);
    assert_eq!(
        int(&read["sum_t_us"]) + int(&read["triggers"]["sum_t_us"]),
        2_885_601_049_874
    );
}

/// `record --event-camera emulated:FILE` (the EVK4 driver on an emulated camera streaming the
/// shared EVK4 file, with vectors, in 128 KiB transfers).
#[test]
fn faery_reads_a_recording_of_the_emulated_evk4() {
    let Some(python) = faery_python() else {
        return;
    };
    let Some(file) = common::shared_file(common::EVT3_EVK4) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("evk4");
    let camera = format!("emulated:{}", file.display());
    common::run_evshutter(&[
        "record",
        "--event-camera",
        &camera,
        "--fast",
        "-o",
        path_str(&out),
    ]);
    let read = assert_faery_agrees(&python, &out.join("events.raw"), None);
    assert_eq!(read["events"], 1_218_618);
    assert_eq!(
        read["digests"]["t"],
        "5844f7335f33b60910c5956fac9a6b169414a54f2da8ca2c6d17012d"
    );
}

/// `simulate` (at the default start and at 2⁵⁰ µs), then `record --mock` of the far one, then
/// `convert --to evt3/evt2/dat` of a CSV whose first event lies beyond three clock wraps and of
/// one at 2⁵⁰ µs.
#[test]
fn faery_reads_simulate_record_mock_and_convert_outputs() {
    let Some(python) = faery_python() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let near = dir.path().join("near");
    let far = dir.path().join("far");
    let sim = |out: &Path, start: Option<i64>| {
        let start = start.map(|s| s.to_string());
        let mut args = common::calib_board_args("2", "160", path_str(out));
        if let Some(s) = &start {
            args.extend(["--start-us", s]);
        }
        common::run_evshutter(&args);
    };
    sim(&near, None);
    sim(&far, Some(FAR_START_US));
    let near_read = assert_faery_agrees(&python, &near.join("events.raw"), None);
    let far_raw = far.join("events.raw");
    let far_read = assert_faery_agrees(&python, &far_raw, None);
    let far_first = far_read["t_first_us"].as_i64().unwrap();
    assert!((FAR_START_US - 100_000..FAR_START_US).contains(&far_first));
    // The time base is the loop of the 24-bit clock the first event lies in.
    assert_eq!(time_base(&far_raw), far_first - far_first % (1 << 24));
    // The same scene shifted by 2^50 µs costs what its events cost.
    let size = |p: &Path| std::fs::metadata(p).unwrap().len() as f64;
    let ratio = size(&far_raw) / size(&near.join("events.raw"));
    assert!((0.9..1.1).contains(&ratio), "sizes differ by {ratio}");

    let replayed = dir.path().join("replayed");
    common::run_evshutter(&[
        "record",
        "--mock",
        path_str(&far),
        "--fast",
        "-o",
        path_str(&replayed),
    ]);
    let replay_read = assert_faery_agrees(&python, &replayed.join("events.raw"), None);
    assert_eq!(replay_read["events"], far_read["events"]);
    assert_eq!(replay_read["digests"], far_read["digests"]);
    assert_eq!(near_read["width"], 160);

    for start in [SHIFTED_START_US, FAR_START_US] {
        let csv = dir.path().join(format!("in_{start}.csv"));
        let (events, triggers) = shifted_stream(start);
        let mut w = CsvWriter::create(&csv).unwrap();
        w.write_events(events.as_slice()).unwrap();
        w.write_triggers(&triggers).unwrap();
        w.finish().unwrap();
        let source = we_read(&csv);
        for (to, name) in [("evt3", "a.raw"), ("evt2", "b.raw"), ("dat", "c_td.dat")] {
            let path = dir.path().join(format!("{start}_{name}"));
            common::run_evshutter(&[
                "convert",
                path_str(&csv),
                path_str(&path),
                "--to",
                to,
                "--geometry",
                "320x240",
            ]);
            let trigger_dat =
                (to == "dat").then(|| dir.path().join(format!("{start}_c_trigger.dat")));
            let read = assert_faery_agrees(&python, &path, trigger_dat.as_deref());
            assert_eq!(read["digests"], source["digests"], "{to} from {start}");
            assert_eq!(read["triggers"], source["triggers"], "{to} from {start}");
            let size = std::fs::metadata(&path).unwrap().len();
            let records = events.len() + triggers.len();
            assert!(
                size < 4096 + 16 * records as u64,
                "{to} from {start}: {size} bytes for {records} events and triggers"
            );
        }
    }
}

/// `capture --mock SRC` on a source sequence (Mono8 frames at the strobe edges) shifted beyond
/// three clock wraps.
#[test]
fn faery_reads_a_capture() {
    let Some(python) = faery_python() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path().join("src");
    write_capture_source(&src);
    let rig = dir.path().join("rig.toml");
    std::fs::write(&rig, common::MOCK_RIG).unwrap();
    let out = dir.path().join("out");
    common::run_evshutter(&[
        "capture",
        "--fast",
        "--rig",
        path_str(&rig),
        "--mock",
        path_str(&src),
        "-o",
        path_str(&out),
    ]);
    let source = we_read(&src.join("events.raw"));
    let read = assert_faery_agrees(&python, &out.join("events.raw"), None);
    assert_eq!(read["events"], source["events"]);
    assert_eq!(read["triggers"]["count"], source["triggers"]["count"]);
}

/// A moving bar with strobe edges on channel 0, from `start` µs.
fn shifted_stream(start: i64) -> (EventBuffer, Vec<TriggerEvent>) {
    let (mut events, mut triggers) = moving_bar(Geometry::new(320, 240), 300_000, 1_000.0, 3);
    events.t.iter_mut().for_each(|t| *t += start);
    triggers.iter_mut().for_each(|t| t.t += start);
    (events, triggers)
}

/// A source sequence for `capture --mock`: the shifted bar, one 20×15 Mono8 frame per rising
/// strobe edge with its 5 ms window.
fn write_capture_source(dir: &Path) {
    let (events, triggers) = shifted_stream(SHIFTED_START_US);
    let layout = ImageLayout::new(20, 15, PixelFormat::Mono8);
    let mut m = Manifest::new(
        EventSensor::new(Geometry::new(320, 240)),
        Some(FrameSensor::new(20, 15, PixelFormat::Mono8)),
    );
    m.rig.strobe_channel = Some(0);
    m.provenance.host_start_ns = Some(1_700_000_000_000_000_000);
    let options = WriterOptions {
        durability: Durability::Flush,
        ..WriterOptions::default()
    };
    let mut frames = Vec::new();
    for (n, t) in triggers.iter().filter(|t| t.rising).enumerate() {
        let window = ExposureWindow {
            start: t.t,
            end: t.t + 5_000,
            origin: WindowOrigin::Measured,
        };
        let meta = FrameMeta {
            frame_id: n as u64,
            device_ns: 1_000_000 + t.t * 1_000,
            host_ns: Some(1_700_000_000_000_000_000 + (t.t - SHIFTED_START_US + 5_000) * 1_000),
            exposure: Some(window),
        };
        let pixels: Vec<u8> = (0..300).map(|p| (p * 7 + n * 13) as u8).collect();
        frames.push((meta, Image::new(layout, pixels).unwrap()));
    }
    common::write_interleaved(dir, &m, options, &events, &triggers, &frames);
}
