//! `evshutter capture` on mock devices: a rig description and a recorded sequence in, a
//! synchronised sequence out, with every frame matched to its own strobe window; injected
//! dropped frames and lost strobe edges are found and reported; descriptions that do not fit
//! the devices fail naming the key.

use crate::common;

use std::collections::BTreeMap;
use std::path::Path;

use evshutter::acquire::capture::{capture, capture_with, CaptureOptions, SyncCheck};
use evshutter::acquire::devices::DeviceSpec;
use evshutter::acquire::rigfile::RigDescription;
use evshutter::mock::{EventFaults, FrameFaults, MockRig, ReplayOptions};
use evshutter::rig::device::{Image, ImageLayout, PixelFormat};
use evshutter::rig::events::{EventBuffer, TriggerEvent};
use evshutter::rig::sequence::{
    Durability, EventSensor, FrameMeta, FrameSensor, Manifest, SequenceReader, WriterOptions,
};
use evshutter::rig::sync::{ExposureWindow, WindowOrigin};
use evshutter::rig::Geometry;
use evshutter::synthetic::moving_bar;

const GEOMETRY: Geometry = Geometry::new(160, 120);
const EXPOSURE_US: i64 = 5_000;
const HOST0: i64 = 1_700_000_000_000_000_000;
/// Device clock = event clock + this, ns (the GS camera counts from its own power-up).
const DEVICE_OFFSET_NS: i64 = 50_000_000_000;

/// A recorded rig: a moving bar, the strobe on channel 0 (30 Hz, 5 ms high) and one Mono8
/// frame per exposure. Returns the exposure window of every frame id.
fn write_source(dir: &Path, duration_us: i64) -> BTreeMap<u64, ExposureWindow> {
    let (events, triggers): (EventBuffer, Vec<TriggerEvent>) =
        moving_bar(GEOMETRY, duration_us, 1_000.0, 11);
    let layout = ImageLayout::new(20, 15, PixelFormat::Mono8);
    let mut m = Manifest::new(
        EventSensor::new(GEOMETRY),
        Some(FrameSensor::new(20, 15, PixelFormat::Mono8)),
    );
    m.rig.strobe_channel = Some(0);
    m.provenance.host_start_ns = Some(HOST0);
    let options = WriterOptions {
        durability: Durability::Flush,
        ..WriterOptions::default()
    };
    let mut truth = BTreeMap::new();
    let mut frames = Vec::new();
    for (n, t) in triggers.iter().filter(|t| t.rising).enumerate() {
        let window = ExposureWindow {
            start: t.t,
            end: t.t + EXPOSURE_US,
            origin: WindowOrigin::Measured,
        };
        let meta = FrameMeta {
            frame_id: 7 + n as u64,
            device_ns: DEVICE_OFFSET_NS + t.t * 1_000,
            host_ns: Some(HOST0 + (t.t + EXPOSURE_US) * 1_000),
            exposure: Some(window),
        };
        truth.insert(meta.frame_id, window);
        let pixels: Vec<u8> = (0..300).map(|p| (p * 7 + n * 13) as u8).collect();
        frames.push((meta, Image::new(layout, pixels).unwrap()));
    }
    common::write_interleaved(dir, &m, options, &events, &triggers, &frames);
    truth
}

fn rig(text: &str) -> RigDescription {
    RigDescription::parse(text, Path::new("rig.toml")).unwrap()
}

/// Every stored window equals the recorded truth for its frame id.
fn assert_windows_are_the_truth(out: &Path, truth: &BTreeMap<u64, ExposureWindow>) {
    let r = SequenceReader::open(out).unwrap();
    assert!(r.recovery().complete);
    for f in r.frames() {
        let w = f.exposure.expect("every frame has a window");
        let t = truth[&f.frame_id];
        assert_eq!(
            (w.start, w.end),
            (t.start, t.end),
            "frame {}: window {w:?}",
            f.frame_id
        );
    }
}

#[test]
fn capture_on_mock_devices_matches_every_frame_to_its_window() {
    let dir = tempfile::tempdir().unwrap();
    let (src, out) = (dir.path().join("src"), dir.path().join("out"));
    let truth = write_source(&src, 1_000_000);
    let source = DeviceSpec::MockSequence {
        dir: src.clone(),
        replay: ReplayOptions::default(),
    };
    let report = capture(
        &rig(common::MOCK_RIG),
        &source,
        &out,
        &CaptureOptions::default(),
    )
    .unwrap();
    let c = &report.check;
    assert!(report.record.complete, "{}", report.to_text());
    assert_eq!(c.frames, truth.len());
    assert_eq!(c.frames, 30);
    assert_eq!(
        (c.matched, c.measured, c.mismatches),
        (30, 30, 0),
        "{}",
        report.to_text()
    );
    assert_eq!((c.dropped_frames, c.lost_edges, c.predicted), (0, 0, 0));
    assert!(c.is_clean(), "{}", report.to_text());
    assert!(report.notes.is_empty(), "{:?}", report.notes);
    assert_windows_are_the_truth(&out, &truth);
    let text = report.to_text();
    assert!(
        text.contains("30 frames: 30 matched to strobe windows (30 measured, 0 with a filled edge), 0 mismatches, 0 predicted; 0 dropped frames (camera reported 0), 0 lost edges"),
        "{text}"
    );
    // The manifest carries the wiring and the rig.
    let m = SequenceReader::open(&out).unwrap().manifest().clone();
    assert_eq!(m.rig.name, "bench");
    assert_eq!(m.rig.strobe_channel, Some(0));
    assert!(!m.rig.strobe_active_low);
    let fs = m.frame_sensor.unwrap();
    assert_eq!(fs.exposure_us, Some(5000.0));
    // The recording's rate: a 33 333 µs period.
    assert!((fs.frame_rate_hz.unwrap() - 30.0003).abs() < 1e-3, "{fs:?}");
    assert!(
        m.provenance.source.contains("mock devices"),
        "{}",
        m.provenance.source
    );
}

#[test]
fn injected_dropped_frames_and_lost_edges_are_detected_and_reported() {
    let dir = tempfile::tempdir().unwrap();
    let (src, out) = (dir.path().join("src"), dir.path().join("out"));
    let truth = write_source(&src, 2_000_000);
    let options = ReplayOptions {
        event_faults: EventFaults {
            seed: 2,
            missing_edge: 0.08,
            ..EventFaults::default()
        },
        frame_faults: FrameFaults {
            seed: 4,
            drop_frame: 0.08,
            ..FrameFaults::default()
        },
        ..ReplayOptions::default()
    };
    let mock = MockRig::from_sequence(&src, &options).unwrap();
    let recorded = mock.reader.manifest().clone();
    let (report, rec) = capture_with(
        &rig(common::MOCK_RIG),
        mock.events,
        mock.frames,
        Some(&recorded),
        "test",
        &out,
        &CaptureOptions::default(),
    )
    .unwrap();
    let events_log = rec.events.fault_log();
    let frames_log = rec.frames.as_ref().unwrap().fault_log();
    assert!(events_log.edges_removed >= 3, "{events_log:?}");
    assert!(frames_log.frames_dropped >= 3, "{frames_log:?}");
    let c: &SyncCheck = &report.check;
    assert_eq!(
        c.frames as u64,
        truth.len() as u64 - frames_log.frames_dropped
    );
    assert_eq!(
        c.dropped_frames as u64,
        frames_log.frames_dropped,
        "{}",
        report.to_text()
    );
    assert_eq!(c.dropped_by_camera, frames_log.frames_dropped);
    assert_eq!(
        c.lost_edges as u64,
        events_log.edges_removed,
        "{}",
        report.to_text()
    );
    assert_eq!(c.mismatches, 0, "{}", report.to_text());
    // A removed edge of a delivered frame is filled from the exposure; a removed edge of a
    // dropped frame only shows as a lost edge.
    assert!(c.filled > 0 && c.filled as u64 <= events_log.edges_removed);
    assert_eq!(c.matched, c.frames);
    assert!(!c.is_clean());
    assert_windows_are_the_truth(&out, &truth);
    let text = report.to_text();
    assert!(
        text.contains(&format!(
            "{} dropped frames (camera reported {}), {} lost edges",
            frames_log.frames_dropped, frames_log.frames_dropped, events_log.edges_removed
        )),
        "{text}"
    );
    // The losses are in losses.csv too.
    let r = SequenceReader::open(&out).unwrap();
    let kinds: Vec<&str> = r.losses().iter().map(|l| l.kind.as_str()).collect();
    assert!(
        kinds.contains(&"frame_dropped") || kinds.iter().any(|k| k.contains("drop")),
        "{kinds:?}"
    );
    assert!(kinds.iter().any(|k| k.contains("edge")), "{kinds:?}");
}

#[test]
fn a_reversed_polarity_shows_as_mismatches() {
    // The description says the line is active low, but the exposure is its high phase: every
    // window then spans the gap between two exposures.
    let dir = tempfile::tempdir().unwrap();
    let (src, out) = (dir.path().join("src"), dir.path().join("out"));
    write_source(&src, 1_000_000);
    let text = common::MOCK_RIG.replace(
        "event_channel = 0",
        "event_channel = 0\npolarity = \"active_low\"",
    );
    let source = DeviceSpec::MockSequence {
        dir: src,
        replay: ReplayOptions::default(),
    };
    let report = capture(&rig(&text), &source, &out, &CaptureOptions::default()).unwrap();
    let c = &report.check;
    assert!(!c.is_clean(), "{}", report.to_text());
    assert!(
        c.error.is_some() || c.mismatches > c.frames / 2,
        "{}",
        report.to_text()
    );
}

#[test]
fn a_description_that_does_not_fit_the_devices_names_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path().join("src");
    write_source(&src, 300_000);
    let source = DeviceSpec::MockSequence {
        dir: src,
        replay: ReplayOptions::default(),
    };
    let err = |text: &str, out: &str| {
        let e = capture(
            &rig(text),
            &source,
            &dir.path().join(out),
            &CaptureOptions::default(),
        )
        .unwrap_err();
        evshutter::acquire::errors::chain(&e)
    };
    let e = err(
        &common::MOCK_RIG.replace("event_channel = 0", "event_channel = 5"),
        "a",
    );
    assert!(e.contains("trigger.event_channel = 5"), "{e}");
    let e = err(&common::MOCK_RIG.replace("\"Mono8\"", "\"RGB8\""), "b");
    assert!(
        e.contains("[frame_camera]") && e.contains("pixel_format"),
        "{e}"
    );
    let e = err(&common::MOCK_RIG.replace("\"Line2\"", "\"Line7\""), "c");
    assert!(e.contains("trigger.strobe_line = \"Line7\""), "{e}");
    // A different exposure cannot change a replay: it is noted, and the recording's kept.
    let out = dir.path().join("d");
    let report = capture(
        &rig(&common::MOCK_RIG.replace("exposure_us = 5000", "exposure_us = 2000")),
        &source,
        &out,
        &CaptureOptions::default(),
    )
    .unwrap();
    assert_eq!(report.notes.len(), 1, "{:?}", report.notes);
    assert!(
        report.notes[0].starts_with("frame_camera.exposure_us = 2000"),
        "{:?}",
        report.notes
    );
    assert_eq!(report.check.mismatches, 0, "{}", report.to_text());
}

#[test]
fn the_cli_captures_and_names_the_keys_of_a_bad_description() {
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path().join("src");
    write_source(&src, 500_000);
    let good = dir.path().join("rig.toml");
    std::fs::write(&good, common::MOCK_RIG).unwrap();
    let (good_s, src_s) = (good.to_str().unwrap(), src.to_str().unwrap());
    let out = dir.path().join("out");
    let stdout = common::run_evshutter(&[
        "capture",
        "--fast",
        "--rig",
        good_s,
        "--mock",
        src_s,
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(
        stdout.contains("15 frames: 15 matched to strobe windows"),
        "{stdout}"
    );
    assert!(stdout.contains("0 mismatches"), "{stdout}");

    let bad = dir.path().join("bad.toml");
    std::fs::write(
        &bad,
        common::MOCK_RIG.replace(
            "exposure_us = 5000",
            "exposure_us = \"5ms\"\nframe_rte_hz = 3",
        ),
    )
    .unwrap();
    let out2 = dir.path().join("out2");
    let stderr = common::run_evshutter_failing(&[
        "capture",
        "--fast",
        "--rig",
        bad.to_str().unwrap(),
        "--mock",
        src_s,
        "-o",
        out2.to_str().unwrap(),
    ]);
    assert!(
        stderr.contains(
            "frame_camera.exposure_us: expected a positive number (µs), found the string \"5ms\""
        ),
        "{stderr}"
    );
    assert!(
        stderr.contains("frame_camera.frame_rte_hz: unknown key; did you mean `frame_rate_hz`?"),
        "{stderr}"
    );
    assert!(!out2.exists(), "nothing is created for a bad description");

    // Without --mock, the devices the description names are opened (here: none is built in),
    // and a live capture must say how long it runs.
    let out3 = dir.path().join("out3");
    let out3_s = out3.to_str().unwrap();
    let stderr = common::run_evshutter_failing(&["capture", "--rig", good_s, "-o", out3_s]);
    assert!(stderr.contains("needs --duration S"), "{stderr}");
    let stderr = common::run_evshutter_failing(&[
        "capture",
        "--duration",
        "1",
        "--rig",
        good_s,
        "-o",
        out3_s,
    ]);
    assert!(
        stderr.contains("frame_camera.backend = \"mock\""),
        "{stderr}"
    );
}
