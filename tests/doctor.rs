//! `evshutter doctor` against the emulated EVK4 (a synthetic recording whose strobe edges come
//! every 20 ms on trigger-in channel 0) and Aravis's Fake camera (50 frames/s, with the
//! Blackfly-S-like line nodes): every check passes; with the wire on another channel than the
//! rig file says, or no edges at all, the strobe check fails saying what to do.

use std::path::Path;

use evshutter::acquire::doctor::{self, Environment, LiveOptions, Status};
use evshutter::acquire::rigfile::{FrameCameraSpec, RigDescription};
use evshutter::mock::prophesee::{AtEnd, EmulatedCamera, EmulatedConfig, EmulatedPacing};
use evshutter::mock::ChunkedStream;
use evshutter::rig::aravis::{fake, interfaces};
use evshutter::rig::events::{EventBuffer, TriggerEvent};
use evshutter::rig::formats::evt3::Evt3Encoder;
use evshutter::rig::formats::StreamEncoder;

const SECONDS: i64 = 4;

/// A recording of `SECONDS` s: a few CD events per 100 µs and, with `strobe`, a 2 ms exposure
/// pulse every 20 ms on channel 0.
fn emulated_evk4(strobe: bool) -> EmulatedCamera {
    let mut events = EventBuffer::new();
    let mut triggers = Vec::new();
    for t in (0..SECONDS * 1_000_000).step_by(100) {
        events.push(
            (t / 100 % 1280) as u16,
            (t / 7 % 720) as u16,
            t,
            t % 200 == 0,
        );
        if strobe && t % 20_000 == 0 {
            triggers.push(TriggerEvent {
                t,
                channel: 0,
                rising: true,
            });
            triggers.push(TriggerEvent {
                t: t + 2_000,
                channel: 0,
                rising: false,
            });
        }
    }
    triggers.sort_by_key(|t| t.t);
    let mut bytes = Vec::new();
    Evt3Encoder::new()
        .encode(events.as_slice(), &triggers, &mut bytes)
        .unwrap();
    let rate = bytes.len() as f64 / SECONDS as f64;
    let stream = ChunkedStream::fixed_size(Path::new("strobe.evt3"), bytes, 4096, 0);
    EmulatedCamera::new(
        stream,
        EmulatedConfig {
            pacing: EmulatedPacing::BytesPerSecond(rate),
            at_end: AtEnd::Idle,
            ..EmulatedConfig::default()
        },
    )
}

fn rig(event_channel: u8) -> RigDescription {
    let text = format!(
        r#"
[rig]
name = "doctor-test"
[event_camera]
device = "evk4"
[frame_camera]
backend = "aravis"
id = "Fake_1"
pixel_format = "Mono8"
exposure_us = 2000
frame_rate_hz = 50
width = 64
height = 32
[trigger]
strobe_line = "Line2"
strobe_source = "ExposureActive"
event_channel = {event_channel}
"#
    );
    RigDescription::parse(&text, Path::new("doctor-test.toml")).unwrap()
}

fn run(cam: &EmulatedCamera, rig: &RigDescription) -> doctor::Report {
    let udev = tempfile::tempdir().unwrap();
    std::fs::copy(
        concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/scripts/udev/99-evshutter-prophesee.rules"
        ),
        udev.path().join("99-evshutter-prophesee.rules"),
    )
    .unwrap();
    let open_frames = |spec: &FrameCameraSpec| {
        evshutter::acquire::devices::open_frame_camera(spec)
            .map_err(|e| evshutter::acquire::errors::chain(&e))
    };
    let v = evshutter::rig::aravis::runtime_version();
    let env = Environment {
        udev_dirs: vec![udev.path().to_path_buf()],
        usb: cam,
        aravis: Some((v.major, v.minor, v.micro)),
        open_frames: &open_frames,
    };
    doctor::run(
        &env,
        Some(rig),
        &LiveOptions {
            frames: 80,
            ..LiveOptions::default()
        },
    )
}

fn fake_camera_only() {
    static INIT: std::sync::Once = std::sync::Once::new();
    INIT.call_once(|| {
        interfaces::fake_only();
        let dir = std::env::temp_dir().join(format!("evshutter-doctor-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        fake::install_blackfly_like_xml(&dir.join("fake-bfs.xml")).unwrap();
    });
}

#[test]
fn doctor_passes_on_a_wired_rig_and_explains_a_miswired_one() {
    fake_camera_only();
    let report = run(&emulated_evk4(true), &rig(0));
    let text = report.to_text();
    eprintln!("{text}");
    for name in [
        "udev rule",
        "event camera",
        "frame camera",
        "strobe",
        "clock drift",
    ] {
        let c = report
            .get(name)
            .unwrap_or_else(|| panic!("no {name} check:\n{text}"));
        assert_eq!(c.status, Status::Pass, "{name}: {}", c.detail);
    }
    assert_ne!(report.get("aravis").unwrap().status, Status::Fail, "{text}");
    assert!(report.passed(), "{text}");
    assert!(text.contains("serial 00004A2F"), "{text}");
    assert!(text.contains("firmware 3.9.1"), "{text}");

    // The rig file names channel 1, the wire ends at channel 0.
    let report = run(&emulated_evk4(true), &rig(1));
    let strobe = report.get("strobe").unwrap();
    assert_eq!(strobe.status, Status::Fail, "{}", report.to_text());
    assert!(
        strobe
            .detail
            .contains("the wire ends at channel 0; set trigger.event_channel = 0"),
        "{}",
        strobe.detail
    );
    assert!(!report.passed());

    // No edges at all (the open-drain output without its pull-up).
    let report = run(&emulated_evk4(false), &rig(0));
    let strobe = report.get("strobe").unwrap();
    assert_eq!(strobe.status, Status::Fail);
    assert!(
        strobe.detail.contains("pull-up to 3.3 V"),
        "{}",
        strobe.detail
    );
}
