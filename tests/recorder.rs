//! The recorder end to end: a mock replay recorded and read back is reproduced exactly; the
//! ROS stream at its USB packet boundaries gives the reference values; every injected fault
//! ends in a clear error or a counted loss with the output readable; a recording killed with
//! SIGKILL reads back honestly.
use crate::common;

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use evshutter::acquire::devices::DeviceSpec;
use evshutter::acquire::recorder::{loss_kinds, record, sequence_info, RecordConfig, Recording};
use evshutter::mock::{EventFaults, FrameFaults, MockRig, Pacing, ReplayOptions};
use evshutter::rig::device::{Image, ImageLayout, PixelFormat};
use evshutter::rig::events::{EventBuffer, StreamSummary, TriggerEvent};
use evshutter::rig::sequence::{
    EventSensor, FrameMeta, FrameSensor, Manifest, RecoveryIssue, SequenceReader,
};
use evshutter::rig::sync::{fit_periodic, ExposureWindow, Polarity, WindowOrigin};
use evshutter::rig::Geometry;
use evshutter::synthetic::moving_bar;
use evshutter_mock::{MockEventCamera, MockFrameCamera};

const GEOMETRY: Geometry = Geometry::new(320, 240);
const EXPOSURE_US: i64 = 5_000;
const HOST0: i64 = 1_700_000_000_000_000_000;

/// A source sequence: a moving bar, its strobe (channel 0, 30 Hz, 5 ms high) and one Mono16
/// frame per strobe pulse, with GS device times offset from the event clock.
struct Source {
    events: EventBuffer,
    triggers: Vec<TriggerEvent>,
    frames: Vec<(FrameMeta, Image)>,
}

fn source(duration_us: i64) -> Source {
    let (events, triggers) = moving_bar(GEOMETRY, duration_us, 1_500.0, 7);
    let frames = triggers
        .iter()
        .filter(|t| t.rising)
        .enumerate()
        .map(|(k, t)| {
            let layout = ImageLayout::new(16, 12, PixelFormat::Mono16);
            let samples: Vec<u16> = (0..16 * 12).map(|i| (i * 331 + k * 7919) as u16).collect();
            let meta = FrameMeta {
                frame_id: 100 + k as u64,
                device_ns: 50_000_000_000 + t.t * 1_000,
                host_ns: Some(HOST0 + (t.t + EXPOSURE_US) * 1_000),
                exposure: Some(ExposureWindow {
                    start: t.t,
                    end: t.t + EXPOSURE_US,
                    origin: WindowOrigin::Measured,
                }),
            };
            (meta, Image::from_u16(layout, &samples).unwrap())
        })
        .collect();
    Source {
        events,
        triggers,
        frames,
    }
}

fn manifest() -> Manifest {
    let mut m = Manifest::new(
        EventSensor::new(GEOMETRY),
        Some(FrameSensor::new(16, 12, PixelFormat::Mono16)),
    );
    m.rig.strobe_channel = Some(0);
    m.provenance.host_start_ns = Some(HOST0);
    m
}

fn write_source(dir: &Path, s: &Source) {
    common::write_interleaved(
        dir,
        &manifest(),
        common::flush_options(),
        &s.events,
        &s.triggers,
        &s.frames,
    );
}

fn config() -> RecordConfig {
    RecordConfig {
        writer: common::flush_options(),
        ..RecordConfig::default()
    }
}

type MockRecording = Recording<MockEventCamera, MockFrameCamera>;

/// Records a replay of `src` with `options` into `out`.
fn record_replay(src: &Path, out: &Path, options: &ReplayOptions) -> MockRecording {
    let rig = MockRig::from_sequence(src, options).unwrap();
    let m = rig.reader.manifest().clone();
    record(rig.events, rig.frames, &m, out, &config()).unwrap()
}

fn is_prefix(part: &EventBuffer, whole: &EventBuffer) -> bool {
    let n = part.len();
    n <= whole.len()
        && part.t[..] == whole.t[..n]
        && part.x[..] == whole.x[..n]
        && part.y[..] == whole.y[..n]
        && part.on[..] == whole.on[..n]
}

fn summary(events: &EventBuffer, triggers: &[TriggerEvent]) -> StreamSummary {
    let mut s = StreamSummary::new();
    s.add_events(events.as_slice());
    s.add_triggers(triggers);
    s
}

#[test]
fn a_recorded_mock_replay_reads_back_exactly() {
    let s = source(1_000_000);
    let dir = tempfile::tempdir().unwrap();
    let (src, out) = (dir.path().join("src"), dir.path().join("out"));
    write_source(&src, &s);
    let rec = record_replay(&src, &out, &ReplayOptions::default());
    let report = &rec.report;
    assert!(
        report.complete && report.error.is_none(),
        "{}",
        report.to_text()
    );
    assert!(report.losses.is_empty(), "{}", report.to_text());

    let (events, triggers) = common::check_acknowledged(&out, report);
    assert_eq!(events, s.events);
    assert_eq!(triggers, s.triggers);
    let (a, b) = (summary(&events, &triggers), summary(&s.events, &s.triggers));
    assert_eq!(a.digests(), b.digests(), "all four digests");
    assert_eq!(a.sum_t_us, b.sum_t_us);
    let r = SequenceReader::open(&out).unwrap();
    assert!(r.recovery().is_clean(), "{:?}", r.recovery().lines());
    let d = r.manifest().status.digests.clone().unwrap();
    let h = b.digests();
    assert_eq!((d.t, d.x, d.y, d.on), (h.t, h.x, h.y, h.on));
    assert_eq!(r.frames().len(), s.frames.len());
    for (i, (meta, img)) in s.frames.iter().enumerate() {
        assert_eq!(
            &r.frames()[i].meta(),
            meta,
            "frame {i}: ids and timestamps exactly"
        );
        assert_eq!(&r.read_frame(i).unwrap(), img, "frame {i}: pixel-exact");
    }
    let sync = report.sync.frames.as_ref().unwrap();
    assert_eq!((sync.measured, sync.predicted), (s.frames.len(), 0));
    assert!(sync.clock.max_abs_residual_us <= 1.0, "{sync:?}");

    // Other tools open the result.
    let bin = env!("CARGO_BIN_EXE_evshutter");
    let inspect = Command::new(bin)
        .args(["inspect", "--json"])
        .arg(out.join("events.raw"))
        .output()
        .unwrap();
    assert!(
        inspect.status.success(),
        "{}",
        String::from_utf8_lossy(&inspect.stderr)
    );
    let text = String::from_utf8_lossy(&inspect.stdout);
    assert!(text.contains(&s.events.len().to_string()), "{text}");
    let info = Command::new(bin)
        .args(["info", "--json"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        info.status.success(),
        "{}",
        String::from_utf8_lossy(&info.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&info.stdout).unwrap();
    assert_eq!(v["events"], s.events.len() as u64);
    assert_eq!(v["frames"]["count"], s.frames.len() as u64);
    assert_eq!(v["complete"], true);
}

#[test]
fn the_ros_stream_at_its_packet_boundaries_records_the_reference_values() {
    let Some((stream, chunks)) = common::ros_stream_files() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ros");
    let spec = DeviceSpec::MockStream {
        stream,
        chunks,
        geometry: Some(Geometry::new(640, 480)),
        pacing: Pacing::AsFastAsPossible,
        faults: EventFaults::none(),
    };
    let rec = common::record_spec(spec, &out, &config());
    let report = &rec.report;
    assert!(
        report.complete && report.losses.is_empty(),
        "{}",
        report.to_text()
    );
    assert_eq!(report.event_device.packets, 517);
    let (events, triggers) = common::check_acknowledged(&out, report);
    let s = summary(&events, &triggers);
    assert_eq!((s.events, s.off, s.on), (343_474, 218_291, 125_183));
    assert_eq!(s.triggers.channels.get(&6), Some(&(2_079, 2_078)));
    assert_eq!(s.triggers.channels.len(), 1);
    assert_eq!(s.sum_t_us + s.triggers.sum_t_us, 2_885_601_049_874);
    let fit = fit_periodic(&triggers, 6, Polarity::Rising).unwrap();
    assert_eq!(fit.period_us, 1_000.0);
    assert_eq!((fit.rms_residual_us, fit.max_abs_residual_us), (0.0, 0.0));
    assert_eq!((fit.missing, fit.duplicates, fit.off_grid), (0, 0, 0));
    let p = &report.sync.periodic;
    assert_eq!(p.len(), 1);
    assert_eq!(
        (p[0].channel, p[0].edges, p[0].period_us),
        (6, 2_079, 1_000.0)
    );
    assert_eq!(p[0].max_abs_residual_us, 0.0);
}

/// One source shared by the fault tests (1 s, 30 frames).
fn fault_source() -> (tempfile::TempDir, Source) {
    let s = source(1_000_000);
    let dir = tempfile::tempdir().unwrap();
    write_source(&dir.path().join("src"), &s);
    (dir, s)
}

#[test]
fn dropped_and_short_packets_are_counted_overflows() {
    let (dir, s) = fault_source();
    let options = ReplayOptions {
        packet_bytes: 4_096,
        event_faults: EventFaults {
            seed: 3,
            drop_packet: 0.03,
            short_packet: 0.03,
            ..EventFaults::default()
        },
        ..ReplayOptions::default()
    };
    let out = dir.path().join("out");
    let rec = record_replay(&dir.path().join("src"), &out, &options);
    let log = rec.events.fault_log();
    assert!(log.packets_dropped > 0 && log.short_packets > 0, "{log:?}");
    let report = &rec.report;
    assert!(
        report.complete && report.error.is_none(),
        "{}",
        report.to_text()
    );
    let overflows: Vec<_> = report
        .losses
        .iter()
        .filter(|l| l.kind == loss_kinds::OVERFLOW)
        .collect();
    assert_eq!(
        overflows.len() as u64,
        log.packets_dropped + log.short_packets,
        "one overflow per dropped or cut packet"
    );
    assert_eq!(report.event_device.overflows, overflows.len() as u64);
    assert_eq!(
        common::loss_total(report, loss_kinds::OVERFLOW),
        report.event_device.packets_lost
    );
    let (events, _) = common::check_acknowledged(&out, report);
    assert!(events.len() < s.events.len());
    assert_eq!(
        report.written.frames as usize,
        s.frames.len(),
        "frames unaffected"
    );
}

#[test]
fn stalls_are_timeouts_and_lose_nothing() {
    let (dir, s) = fault_source();
    let options = ReplayOptions {
        packet_bytes: 4_096,
        event_faults: EventFaults {
            seed: 5,
            stall_packet: 0.05,
            ..EventFaults::default()
        },
        ..ReplayOptions::default()
    };
    let out = dir.path().join("out");
    let rec = record_replay(&dir.path().join("src"), &out, &options);
    assert!(rec.events.fault_log().stalls > 0);
    assert!(rec.report.event_device.timeouts >= rec.events.fault_log().stalls);
    assert!(rec.report.losses.is_empty(), "{}", rec.report.to_text());
    let (events, triggers) = common::check_acknowledged(&out, &rec.report);
    assert_eq!((events, triggers), (s.events, s.triggers));
}

#[test]
fn a_disconnect_mid_stream_stops_with_a_clear_error_and_a_readable_prefix() {
    let (dir, s) = fault_source();
    let options = ReplayOptions {
        packet_bytes: 4_096,
        event_faults: EventFaults {
            disconnect_at_packet: Some(20),
            ..EventFaults::default()
        },
        ..ReplayOptions::default()
    };
    let out = dir.path().join("out");
    let rec = record_replay(&dir.path().join("src"), &out, &options);
    let report = &rec.report;
    let error = report.error.as_deref().unwrap_or("");
    assert!(error.contains("disconnected"), "{}", report.to_text());
    assert_eq!(common::loss_total(report, loss_kinds::DISCONNECT), 1);
    let (events, triggers) = common::check_acknowledged(&out, report);
    assert!(!events.is_empty() && events.len() < s.events.len());
    assert!(is_prefix(&events, &s.events), "events are a prefix");
    assert_eq!(triggers[..], s.triggers[..triggers.len()]);
    // The CLI says so too, and fails.
    let bin = env!("CARGO_BIN_EXE_evshutter");
    let info = Command::new(bin).arg("info").arg(&out).output().unwrap();
    assert!(info.status.success());
    assert!(String::from_utf8_lossy(&info.stdout).contains("disconnect"));
}

#[test]
fn dropped_frames_are_counted_losses() {
    let (dir, s) = fault_source();
    let options = ReplayOptions {
        frame_faults: FrameFaults {
            seed: 11,
            drop_frame: 0.15,
            ..FrameFaults::default()
        },
        ..ReplayOptions::default()
    };
    let out = dir.path().join("out");
    let rec = record_replay(&dir.path().join("src"), &out, &options);
    let dropped = rec.frames.as_ref().unwrap().fault_log().frames_dropped;
    assert!(dropped > 0);
    let report = &rec.report;
    assert!(
        report.complete && report.error.is_none(),
        "{}",
        report.to_text()
    );
    assert_eq!(
        common::loss_total(report, loss_kinds::FRAME_DROPPED),
        dropped
    );
    assert_eq!(report.written.frames, s.frames.len() as u64 - dropped);
    let (events, _) = common::check_acknowledged(&out, report);
    assert_eq!(events, s.events, "events unaffected");
    assert!(report.sync.error.is_none(), "{}", report.to_text());
    let r = SequenceReader::open(&out).unwrap();
    for f in r.frames() {
        let original = s
            .frames
            .iter()
            .find(|(m, _)| m.frame_id == f.frame_id)
            .unwrap();
        assert_eq!(f.exposure, original.0.exposure, "frame {}", f.frame_id);
    }
}

#[test]
fn missing_and_duplicated_edges_are_repaired_and_counted() {
    let (dir, s) = fault_source();
    let options = ReplayOptions {
        event_faults: EventFaults {
            seed: 2,
            missing_edge: 0.08,
            duplicate_edge: 0.08,
            ..EventFaults::default()
        },
        ..ReplayOptions::default()
    };
    let out = dir.path().join("out");
    let rec = record_replay(&dir.path().join("src"), &out, &options);
    let log = rec.events.fault_log();
    assert!(log.edges_removed > 0 && log.edges_duplicated > 0, "{log:?}");
    let report = &rec.report;
    let sync = report.sync.frames.as_ref().expect("sync ran");
    assert_eq!(
        sync.duplicate_edges as u64, log.edges_duplicated,
        "{sync:?}"
    );
    assert_eq!(
        (sync.filled_edges + sync.unpaired_edges) as u64,
        log.edges_removed,
        "{sync:?}"
    );
    assert_eq!(
        common::loss_total(report, loss_kinds::EDGE_MISSING),
        log.edges_removed
    );
    common::check_acknowledged(&out, report);
    let r = SequenceReader::open(&out).unwrap();
    assert_eq!(r.frames().len(), s.frames.len());
    for (f, (meta, _)) in r.frames().iter().zip(&s.frames) {
        let (got, want) = (f.exposure.unwrap(), meta.exposure.unwrap());
        assert_eq!(
            (got.start, got.end),
            (want.start, want.end),
            "frame {}",
            f.frame_id
        );
    }
}

#[test]
fn clock_drift_is_fitted_and_exposures_stay_exact() {
    let (dir, s) = fault_source();
    let options = ReplayOptions {
        frame_faults: FrameFaults {
            drift_ppm: 300.0,
            offset_ns: 7_000_000,
            ..FrameFaults::default()
        },
        ..ReplayOptions::default()
    };
    let out = dir.path().join("out");
    let rec = record_replay(&dir.path().join("src"), &out, &options);
    let sync = rec.report.sync.frames.as_ref().unwrap();
    assert!((sync.clock.drift_ppm - 300.0).abs() < 5.0, "{sync:?}");
    assert_eq!(sync.measured, s.frames.len());
    common::check_acknowledged(&out, &rec.report);
    let r = SequenceReader::open(&out).unwrap();
    for (f, (meta, _)) in r.frames().iter().zip(&s.frames) {
        assert_eq!(f.exposure, meta.exposure);
    }
}

/// Starts `evshutter record --mock SRC -o OUT --speed 1` (real time) and returns once at least
/// five frames are committed (or after 20 s).
fn start_realtime_record(
    src: &Path,
    out: &Path,
    output: std::process::Stdio,
    errors: std::process::Stdio,
) -> std::process::Child {
    let child = Command::new(env!("CARGO_BIN_EXE_evshutter"))
        .args(["record", "--mock"])
        .arg(src)
        .arg("-o")
        .arg(out)
        .args(["--speed", "1"])
        .stdout(output)
        .stderr(errors)
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(20);
    let rows = |p: &Path| {
        std::fs::read_to_string(p.join("frames.csv"))
            .map(|t| t.lines().count().saturating_sub(1))
            .unwrap_or(0)
    };
    while rows(out) < 5 && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(20));
    }
    child
}

#[test]
fn a_recording_killed_mid_write_reads_back_honestly() {
    // 4 s of real-time replay: killed after a few frames, long before the end.
    let s = source(4_000_000);
    let dir = tempfile::tempdir().unwrap();
    let (src, out) = (dir.path().join("src"), dir.path().join("out"));
    write_source(&src, &s);
    let mut child = start_realtime_record(
        &src,
        &out,
        std::process::Stdio::null(),
        std::process::Stdio::null(),
    );
    // Child::kill is SIGKILL on Unix, sent to this child's own pid only.
    child.kill().unwrap();
    child.wait().unwrap();

    let r = SequenceReader::open(&out).unwrap();
    let rec = r.recovery();
    assert!(!rec.complete);
    assert!(
        rec.issues.contains(&RecoveryIssue::Incomplete),
        "{:?}",
        rec.lines()
    );
    let (events, triggers) = r.event_reader().unwrap().read_all().unwrap();
    assert!(events.len() < s.events.len(), "killed before the end");
    assert!(is_prefix(&events, &s.events), "events are a prefix");
    assert_eq!(triggers[..], s.triggers[..triggers.len()]);
    assert!(r.frames().len() >= 5, "{} frames", r.frames().len());
    for (i, f) in r.frames().iter().enumerate() {
        let (meta, img) = s
            .frames
            .iter()
            .find(|(m, _)| m.frame_id == f.frame_id)
            .unwrap();
        assert_eq!(
            &r.read_frame(i).unwrap(),
            img,
            "frame {i} whole and pixel-exact"
        );
        assert_eq!(f.device_ns, meta.device_ns);
    }
    // Every event that arrived before the last committed frame is there.
    let last = s
        .frames
        .iter()
        .find(|(m, _)| m.frame_id == r.frames().last().unwrap().frame_id)
        .unwrap();
    let before = s
        .events
        .t
        .partition_point(|&t| t < last.0.exposure.unwrap().start - 20_000);
    assert!(events.len() >= before, "{} < {before}", events.len());
    let info = sequence_info(&out).unwrap();
    assert!(!info.complete && !info.recovery.is_empty());
}

#[test]
fn ctrl_c_finishes_the_sequence_cleanly() {
    let s = source(4_000_000);
    let dir = tempfile::tempdir().unwrap();
    let (src, out) = (dir.path().join("src"), dir.path().join("out"));
    write_source(&src, &s);
    let child = start_realtime_record(
        &src,
        &out,
        std::process::Stdio::piped(),
        std::process::Stdio::piped(),
    );
    // SIGINT to this child's own pid only (what Ctrl-C delivers).
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let output = child.wait_with_output().unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let r = SequenceReader::open(&out).unwrap();
    assert!(r.recovery().complete, "{:?}", r.recovery().lines());
    assert!(r.recovery().issues.is_empty(), "{:?}", r.recovery().lines());
    let (events, _) = r.event_reader().unwrap().read_all().unwrap();
    assert!(events.len() < s.events.len(), "stopped before the end");
    assert!(is_prefix(&events, &s.events), "events are a prefix");
    assert!(r.frames().len() >= 5);
}
