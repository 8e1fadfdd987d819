use std::path::Path;

use evshutter_rig::device::{FrameTrigger, PixelFormat, StrobeSource};
use evshutter_rig::pixels::{BayerPattern, CameraFormat};

use super::*;

const BFS_EVK4: &str = r#"
[rig]
name = "rs-ergb"
description = "Blackfly S BFS-U3-16S2C + EVK4 behind a 50/50 beamsplitter"

[event_camera]
device = "evk4:00050423"
biases = { diff_on = 10, diff_off = -5 }
event_rate_limit = 20_000_000

[frame_camera]
backend = "aravis"
id = "FLIR-1E1001234567"
pixel_format = "BayerRG8"
exposure_us = 2000
frame_rate_hz = 160.0
gain_db = 0.0
width = 1440
height = 1080

[trigger]
strobe_line = "Line2"
strobe_source = "ExposureActive"
event_channel = 0
start_delay_us = 1
end_delay_us = 1

[output]
fsync = true
duration_s = 10
"#;

fn parse(text: &str) -> Result<RigDescription, RigFileError> {
    RigDescription::parse(text, Path::new("rig.toml"))
}

/// The problems as `key: message` lines.
fn problems(text: &str) -> Vec<String> {
    match parse(text) {
        Ok(r) => panic!("expected problems, parsed {r:?}"),
        Err(e) => e.problems().iter().map(|p| p.to_string()).collect(),
    }
}

#[test]
fn a_blackfly_evk4_rig_parses() {
    let r = parse(BFS_EVK4).unwrap();
    assert_eq!(r.name, "rs-ergb");
    assert_eq!(r.event_camera.driver, "evk4");
    assert_eq!(r.event_camera.serial.as_deref(), Some("00050423"));
    assert_eq!(r.event_camera.biases.get("diff_off"), Some(&-5));
    assert_eq!(r.event_camera.event_rate_limit, Some(20_000_000));
    let f = &r.frame_camera;
    assert_eq!(f.backend, FrameBackend::Aravis);
    assert_eq!(f.pixel_format, CameraFormat::Bayer8(BayerPattern::Rggb));
    assert_eq!(
        f.store,
        PixelFormat::Rgb8,
        "a mosaic is demosaiced by default"
    );
    assert_eq!((f.exposure_us, f.frame_rate_hz), (2000.0, 160.0));
    assert_eq!((f.region.width, f.region.height), (Some(1440), Some(1080)));
    assert_eq!(f.shutter, Shutter::Global);
    assert_eq!(f.buffers, 16);
    let t = r.trigger.unwrap();
    assert_eq!(t.strobe.line, "Line2");
    assert_eq!(t.strobe.source, StrobeSource::ExposureActive);
    assert_eq!((t.event_channel, t.active_low), (0, false));
    assert_eq!((t.start_delay_us, t.end_delay_us), (1, 1));
    assert_eq!(t.frame_start, FrameTrigger::FreeRun);
    assert_eq!(r.output.duration_s, Some(10.0));
    assert!(r.output.fsync && !r.output.digests);
}

#[test]
fn every_mistake_names_its_key_and_what_was_expected() {
    let text = r#"
[event_camera]
device = "dvs128"
biases = { diff_on = "high", fo_p = 3 }

[frame_camera]
backend = "aravis"
pixel_format = "YUYV"
exposure_us = 8000
frame_rate_hz = 160
exposre = 3
readout_us = 100
buffers = 1

[trigger]
strobe_line = "Line2"
event_channel = 16
polarity = "high"
"#;
    assert_eq!(
        problems(text),
        [
            "event_camera.device: unknown driver \"dvs128\"; expected a driver name, optionally with a serial (`evk4:00050423`); drivers: `evk4`, `mock`",
            "event_camera.biases.diff_on: expected an integer offset from the factory value, found the string \"high\"",
            // Checked whatever the driver (issue 17: `device = "mock"` let any name through).
            "event_camera.biases.fo_p: unknown IMX636 bias; expected one of `diff_on`, `diff_off`, `fo`, `hpf`, `refr`, `diff`",
            "frame_camera.buffers: expected an integer in 2..=4096 (frames), found 1",
            "frame_camera.readout_us: only a rolling shutter has a readout time; set `shutter = \"rolling\"` or remove it",
            "frame_camera.exposure_us: 8000 µs is longer than the frame period (6250.0 µs at frame_rate_hz = 160)",
            "frame_camera.pixel_format: YUYV is a V4L2 format; a GenICam camera sends Mono8, Mono16, RGB8, RGB16 or Bayer*8",
            "frame_camera.exposre: unknown key; did you mean `exposure_us`?",
            "trigger.event_channel: expected an integer in 0..=15 (the event camera's trigger-in channel), found 16",
            "trigger.polarity: expected one of `active_high`, `active_low`, found \"high\"",
        ]
    );
}

#[test]
fn a_bias_the_sensor_lacks_is_named() {
    let text = BFS_EVK4.replace("diff_off = -5", "diff_offf = -5");
    assert_eq!(
        problems(&text),
        ["event_camera.biases.diff_offf: unknown IMX636 bias; expected one of `diff_on`, `diff_off`, `fo`, `hpf`, `refr`, `diff`"]
    );
}

#[test]
fn missing_sections_and_keys_are_listed() {
    assert_eq!(
        problems("[rig]\nname = \"x\"\ncolour = 1\n"),
        [
            "rig.colour: unknown key; expected one of `description`, `name`",
            "event_camera: missing section; expected `device = \"evk4\"` and its settings",
            "event_camera.device: missing; expected a driver name, optionally with a serial (`evk4:00050423`); drivers: `evk4`, `mock`",
            "frame_camera: missing section; expected `backend`, `pixel_format`, `exposure_us`, `frame_rate_hz`",
        ]
    );
    let text = "[event_camera]\ndevice = \"mock\"\n[frame_camera]\nbackend = \"mock\"\n";
    assert_eq!(
        problems(text),
        [
            "frame_camera.pixel_format: missing; expected Mono8 (or GREY), Mono16, RGB8, RGB16, BayerRG8, BayerBG8, BayerGR8, BayerGB8, YUYV, MJPEG",
            "frame_camera.exposure_us: missing; expected a positive number (µs)",
            "frame_camera.frame_rate_hz: missing; expected a positive number (frames per second)",
        ]
    );
    assert_eq!(
        problems("frame_camera = 3\n[event_camera]\ndevice = \"mock\"\n"),
        [
            "frame_camera: missing section; expected `backend`, `pixel_format`, `exposure_us`, `frame_rate_hz`",
            "frame_camera: expected a table, found the integer 3",
        ]
    );
}

#[test]
fn a_rolling_shutter_v4l2_camera_needs_readout_size_and_path() {
    let base = r#"
[event_camera]
device = "evk4"
[frame_camera]
backend = "v4l2"
pixel_format = "MJPEG"
shutter = "rolling"
exposure_us = 10000
frame_rate_hz = 30
"#;
    assert_eq!(
        problems(base),
        [
            "frame_camera.readout_us: missing; a rolling shutter needs its readout time (µs from the first row's mid-exposure to the last row's)",
            "frame_camera.width: missing; a V4L2 camera needs the frame size it is asked for",
            "frame_camera.height: missing; a V4L2 camera needs the frame size it is asked for",
            "frame_camera.id: missing; expected the V4L2 device path (`/dev/video0`)",
        ]
    );
    let ok = format!("{base}readout_us = 28000\nwidth = 1280\nheight = 720\nid = \"/dev/video0\"\nstore = \"Mono8\"\n");
    let r = parse(&ok).unwrap();
    assert_eq!(
        r.frame_camera.shutter,
        Shutter::Rolling { readout_us: 28_000 }
    );
    assert_eq!(r.frame_camera.store, PixelFormat::Mono8);
    assert!(r.trigger.is_none());
    let strobe = format!("{ok}[trigger]\nstrobe_line = \"Line1\"\nevent_channel = 0\n");
    assert_eq!(
        problems(&strobe),
        ["trigger: a V4L2 camera has no strobe output; remove [trigger] and sync by scene activity (`evshutter calibrate`)"]
    );
}

#[test]
fn trigger_lines_and_delays_are_checked() {
    let text = BFS_EVK4
        .replace(
            "start_delay_us = 1",
            "start_delay_us = 2000\nframe_start = \"Line2\"\nframe_start_activation = \"Rising\"",
        )
        .replace(
            "strobe_line = \"Line2\"",
            "strobe_line = \"Line2\"\nstrobe_inverted = true",
        );
    assert_eq!(
        problems(&text),
        [
            "trigger.frame_start_activation: expected one of `RisingEdge`, `FallingEdge`, `AnyEdge`, `LevelHigh`, `LevelLow`, found \"Rising\"",
            "trigger.start_delay_us: 2000 µs is not less than the exposure (2000 µs)",
            "trigger.frame_start: Line2 is already the strobe output",
        ]
    );
    let text = BFS_EVK4.replace(
        "strobe_line = \"Line2\"",
        "strobe_line = \"Line2\"\nstrobe_inverted = true\nframe_start = \"Line3\"",
    );
    let t = parse(&text).unwrap().trigger.unwrap();
    assert!(
        t.active_low,
        "an inverted line is active low unless `polarity` says otherwise"
    );
    assert_eq!(
        t.frame_start,
        FrameTrigger::Line {
            line: "Line3".into(),
            activation: "RisingEdge".into()
        }
    );
    assert_eq!(
        problems(&BFS_EVK4.replace("\"Line2\"", "\"strobe\"")),
        ["trigger.strobe_line: expected a line name like `Line2`, found \"strobe\""]
    );
}

#[test]
fn stores_must_suit_the_camera_format() {
    let text = BFS_EVK4.replace(
        "pixel_format = \"BayerRG8\"",
        "pixel_format = \"Mono8\"\nstore = \"RGB8\"",
    );
    assert_eq!(
        problems(&text),
        ["frame_camera.store: Mono8 frames can be stored as `Mono8`, not RGB8"]
    );
    let text = BFS_EVK4.replace(
        "pixel_format = \"BayerRG8\"",
        "pixel_format = \"BayerRG8\"\nstore = \"Mono8\"",
    );
    assert_eq!(parse(&text).unwrap().frame_camera.store, PixelFormat::Mono8);
    assert_eq!(
        problems(&BFS_EVK4.replace("\"BayerRG8\"", "\"Bayer\"")),
        ["frame_camera.pixel_format: unknown camera pixel format \"Bayer\" (known: Mono8 (or GREY), Mono16, RGB8, RGB16, BayerRG8, BayerBG8, BayerGR8, BayerGB8, YUYV, MJPEG)"]
    );
}

#[test]
fn syntax_errors_say_where() {
    let e = parse("[frame_camera\nbackend = 1").unwrap_err();
    let msg = e.to_string();
    assert!(msg.starts_with("rig.toml: not valid TOML:"), "{msg}");
    assert!(msg.contains("line 1"), "{msg}");
    let e = RigDescription::load(Path::new("/nonexistent/rig.toml")).unwrap_err();
    assert!(e.to_string().starts_with("/nonexistent/rig.toml: "), "{e}");
}

#[test]
fn several_problems_print_one_per_line() {
    let e = parse("[event_camera]\ndevice = 3\n[frame_camera]\nbackend = \"mock\"\npixel_format = \"Mono8\"\nexposure_us = -1\nframe_rate_hz = 30\n").unwrap_err();
    assert_eq!(
        e.to_string(),
        "rig.toml: 2 problems:\n  event_camera.device: expected a driver name, optionally with a serial (`evk4:00050423`); drivers: `evk4`, `mock`, found the integer 3\n  frame_camera.exposure_us: expected a positive number (µs), found -1"
    );
}

/// The examples in docs/rig.md are real descriptions.
#[test]
fn the_documented_examples_parse() {
    let doc = include_str!("../../../docs/rig.md");
    let mut blocks = 0;
    let mut rest = doc;
    while let Some(start) = rest.find("```toml\n") {
        let body = &rest[start + 8..];
        let end = body.find("```").expect("a closed code block");
        parse(&body[..end]).unwrap_or_else(|e| panic!("docs/rig.md example {}: {e}", blocks + 1));
        blocks += 1;
        rest = &body[end..];
    }
    assert!(blocks >= 2, "docs/rig.md shows the GS rig and a V4L2 rig");
}

#[test]
fn an_unknown_bias_is_refused_whatever_the_driver() {
    // Issue 17: with `device = "mock"` the name was not checked, so a typo passed parsing.
    let text = BFS_EVK4
        .replace("device = \"evk4:00050423\"", "device = \"mock\"")
        .replace(
            "biases = { diff_on = 10, diff_off = -5 }",
            "biases = { turbo = 5 }",
        );
    let p = problems(&text);
    assert!(
        p.iter()
            .any(|l| l.starts_with("event_camera.biases.turbo: unknown IMX636 bias")),
        "{p:?}"
    );
}
