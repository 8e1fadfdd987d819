//! Building a [`RigDescription`] from its TOML table, section by section, then the checks that
//! span sections.
use std::collections::BTreeMap;
use std::path::Path;

use evshutter_rig::device::{FrameTrigger, PixelFormat, StrobeSettings, StrobeSource};
use evshutter_rig::pixels::CameraFormat;
use evshutter_rig::sequence::PngCompression;
use toml::Table;

use super::section::{quoted, Section};
use super::{
    EventCameraSpec, FrameBackend, FrameCameraSpec, OutputOptions, Problem, Region, RigDescription,
    Shutter, TriggerWiring, EVENT_DRIVERS, IMX636_BIASES, TRIGGER_ACTIVATIONS,
};

pub(super) fn rig(table: &Table, origin: &Path) -> Result<RigDescription, Vec<Problem>> {
    let mut top = Section::new("", Some(table));
    let mut problems = Vec::new();

    let mut rig = Section::child(&mut top, "rig");
    let name = rig.string("name", "a name for the rig").unwrap_or_default();
    let description = rig
        .string("description", "a line about the rig")
        .unwrap_or_default();
    problems.extend(rig.finish());

    let mut ev = Section::child(&mut top, "event_camera");
    if !ev.is_present() {
        ev.problem(
            "",
            "missing section; expected `device = \"evk4\"` and its settings",
        );
    }
    let event_camera = event_camera(&mut ev);
    problems.extend(ev.finish());

    let mut fr = Section::child(&mut top, "frame_camera");
    let frame_camera = frame_camera(&mut fr);
    problems.extend(fr.finish());

    let mut tr = Section::child(&mut top, "trigger");
    let trigger = if tr.is_present() {
        trigger(&mut tr, frame_camera.as_ref())
    } else {
        None
    };
    problems.extend(tr.finish());

    let mut out = Section::child(&mut top, "output");
    let output = output(&mut out);
    problems.extend(out.finish());
    problems.extend(top.finish());
    // Problems of a missing section read "event_camera.: …": drop the dangling dot.
    for p in &mut problems {
        if let Some(k) = p.key.strip_suffix('.') {
            p.key = k.to_string();
        }
    }

    match (event_camera, frame_camera) {
        (Some(event_camera), Some(frame_camera)) if problems.is_empty() => Ok(RigDescription {
            name,
            description,
            event_camera,
            frame_camera,
            trigger,
            output,
            path: origin.to_path_buf(),
        }),
        _ => Err(problems),
    }
}

fn event_camera(s: &mut Section<'_>) -> Option<EventCameraSpec> {
    let expected = format!(
        "a driver name, optionally with a serial (`evk4:00050423`); drivers: {}",
        quoted(EVENT_DRIVERS)
    );
    let device = s.string("device", &expected);
    let device = s.required("device", &expected, device);
    let mut spec = device.and_then(|d| {
        let (driver, serial) = match d.split_once(':') {
            Some((a, b)) => (a.trim().to_ascii_lowercase(), Some(b.trim().to_string())),
            None => (d.trim().to_ascii_lowercase(), None),
        };
        if !EVENT_DRIVERS.contains(&driver.as_str()) {
            s.problem(
                "device",
                format!("unknown driver {driver:?}; expected {expected}"),
            );
            return None;
        }
        if serial.as_deref() == Some("") {
            s.problem("device", "empty serial after `:`");
            return None;
        }
        Some(EventCameraSpec {
            driver,
            serial,
            biases: BTreeMap::new(),
            event_rate_limit: None,
            bias_range_check_bypass: false,
        })
    });
    let biases = s.integer_table("biases", "an integer offset from the factory value");
    for (name, value) in &biases {
        let key = format!("biases.{name}");
        // Every driver takes IMX636 offsets (the mock replays them into the manifest): a name
        // outside that list is a typo whatever the driver.
        if !IMX636_BIASES.contains(&name.as_str()) {
            s.problem(
                &key,
                format!(
                    "unknown IMX636 bias; expected one of {}",
                    quoted(IMX636_BIASES)
                ),
            );
        } else if i32::try_from(*value).is_err() {
            s.problem(&key, format!("{value} is out of range for a bias offset"));
        }
    }
    let limit = s.integer("event_rate_limit", "events per second (an integer > 0)");
    let limit = match limit {
        Some(l) if l > 0 => Some(l as u64),
        Some(l) => {
            s.problem(
                "event_rate_limit",
                format!("expected events per second (an integer > 0), found {l}"),
            );
            None
        }
        None => None,
    };
    let bypass = s.boolean("bias_range_check_bypass");
    if let Some(e) = &mut spec {
        e.biases = biases
            .into_iter()
            .filter_map(|(k, v)| i32::try_from(v).ok().map(|v| (k, v)))
            .collect();
        e.event_rate_limit = limit;
        e.bias_range_check_bypass = bypass.unwrap_or(false);
    }
    spec
}

fn frame_camera(s: &mut Section<'_>) -> Option<FrameCameraSpec> {
    if !s.is_present() {
        s.problem(
            "",
            "missing section; expected `backend`, `pixel_format`, `exposure_us`, `frame_rate_hz`",
        );
        return None;
    }
    let backend = s.choice("backend", &FrameBackend::NAMES);
    let backend = s
        .required(
            "backend",
            &format!("one of {}", quoted(&FrameBackend::NAMES)),
            backend,
        )
        .map(|i| [FrameBackend::Aravis, FrameBackend::V4l2, FrameBackend::Mock][i]);
    let id = s.string("id", "the device id, address or path");
    let pixel_format: Option<CameraFormat> = s.parsed("pixel_format", CameraFormat::NAMES);
    let pixel_format = s.required("pixel_format", CameraFormat::NAMES, pixel_format);
    let store: Option<PixelFormat> = s.parsed("store", "Mono8, Mono16 or RGB8");
    let exposure = s.positive("exposure_us", "µs");
    let exposure = s.required("exposure_us", "a positive number (µs)", exposure);
    let rate = s.positive("frame_rate_hz", "frames per second");
    let rate = s.required(
        "frame_rate_hz",
        "a positive number (frames per second)",
        rate,
    );
    let gain_db = s.number("gain_db", "a number (dB)");
    let pixels = |s: &mut Section<'_>, key: &'static str, lo: i64| {
        s.ranged(key, lo, i64::from(u32::MAX), "pixels")
            .map(|v| v as u32)
    };
    let region = Region {
        offset_x: pixels(s, "offset_x", 0).unwrap_or(0),
        offset_y: pixels(s, "offset_y", 0).unwrap_or(0),
        width: pixels(s, "width", 1),
        height: pixels(s, "height", 1),
    };
    let shutter = match s.choice("shutter", &["global", "rolling"]) {
        None if s.has("shutter") => None, // already reported
        c => Some(c.unwrap_or(0)),
    };
    let readout = s.ranged(
        "readout_us",
        1,
        10_000_000,
        "µs from the first row's mid-exposure to the last row's",
    );
    let buffers = s.ranged("buffers", 2, 4096, "frames").unwrap_or(16) as usize;

    let shutter = match (shutter, readout) {
        (None, _) => None,
        (Some(0), None) => Some(Shutter::Global),
        (Some(0), Some(_)) => {
            s.problem("readout_us", "only a rolling shutter has a readout time; set `shutter = \"rolling\"` or remove it");
            None
        }
        (_, Some(r)) => Some(Shutter::Rolling { readout_us: r }),
        (_, None) => {
            if !s.has("readout_us") {
                s.problem("readout_us", "missing; a rolling shutter needs its readout time (µs from the first row's mid-exposure to the last row's)");
            }
            None
        }
    };
    if let (Some(e), Some(r)) = (exposure, rate) {
        let period = 1e6 / r;
        if e > period {
            s.problem(
                "exposure_us",
                format!("{e} µs is longer than the frame period ({period:.1} µs at frame_rate_hz = {r})"),
            );
        }
    }
    let store = match (pixel_format, store) {
        (Some(f), Some(st)) if !f.storable().contains(&st) => {
            let names: Vec<&str> = f.storable().iter().map(|p| p.name()).collect();
            s.problem(
                "store",
                format!("{f} frames can be stored as {}, not {st}", quoted(&names)),
            );
            None
        }
        (Some(f), st) => Some(st.unwrap_or(f.default_store())),
        (None, _) => None,
    };
    if let (Some(b), Some(f)) = (backend, pixel_format) {
        let v4l2_only = matches!(f, CameraFormat::Yuyv | CameraFormat::Mjpeg);
        let v4l2_ok = matches!(
            f,
            CameraFormat::Yuyv | CameraFormat::Mjpeg | CameraFormat::Mono8
        );
        match b {
            FrameBackend::Aravis if v4l2_only => s.problem(
                "pixel_format",
                format!(
                    "{f} is a V4L2 format; a GenICam camera sends Mono8, Mono16, RGB8, RGB16 or Bayer*8"
                ),
            ),
            FrameBackend::V4l2 if !v4l2_ok => s.problem(
                "pixel_format",
                format!("a V4L2 camera is read as YUYV, MJPEG or GREY, not {f}"),
            ),
            _ => {}
        }
    }
    if backend == Some(FrameBackend::V4l2) {
        for key in ["offset_x", "offset_y"] {
            if s.has(key) {
                s.problem(
                    key,
                    "a V4L2 camera has no region offset; set only `width` and `height`",
                );
            }
        }
        for key in ["width", "height"] {
            if !s.has(key) {
                s.problem(
                    key,
                    "missing; a V4L2 camera needs the frame size it is asked for",
                );
            }
        }
        if id.is_none() && !s.has("id") {
            s.problem(
                "id",
                "missing; expected the V4L2 device path (`/dev/video0`)",
            );
        }
    }
    if let Some(g) = gain_db.filter(|g| !g.is_finite()) {
        s.problem("gain_db", format!("expected a number (dB), found {g}"));
    }
    Some(FrameCameraSpec {
        backend: backend?,
        id,
        pixel_format: pixel_format?,
        store: store?,
        exposure_us: exposure?,
        frame_rate_hz: rate?,
        gain_db,
        region,
        shutter: shutter?,
        buffers,
    })
}

fn trigger(s: &mut Section<'_>, frame: Option<&FrameCameraSpec>) -> Option<TriggerWiring> {
    let line = s.string("strobe_line", "the frame camera's output line (`Line2`)");
    let line = s.required(
        "strobe_line",
        "the frame camera's output line (`Line2`)",
        line,
    );
    let source = s.choice("strobe_source", &["ExposureActive"]);
    let _ = source;
    let inverted = s.boolean("strobe_inverted").unwrap_or(false);
    let channel = s.ranged(
        "event_channel",
        0,
        15,
        "the event camera's trigger-in channel",
    );
    let channel = s.required("event_channel", "an integer in 0..=15", channel);
    let polarity = s.choice("polarity", &["active_high", "active_low"]);
    let active_low = polarity.map_or(inverted, |p| p == 1);
    let start_delay = s.ranged("start_delay_us", 0, 1_000_000, "µs");
    let end_delay = s.ranged("end_delay_us", 0, 1_000_000, "µs");
    let frame_start = s.string(
        "frame_start",
        "`free_run`, `software` or an input line (`Line3`)",
    );
    let activation = s.choice("frame_start_activation", TRIGGER_ACTIVATIONS);

    if let Some(f) = frame {
        if f.backend == FrameBackend::V4l2 {
            s.problem("", "a V4L2 camera has no strobe output; remove [trigger] and sync by scene activity (`evshutter calibrate`)");
        }
        for (key, d) in [("start_delay_us", start_delay), ("end_delay_us", end_delay)] {
            if let Some(d) = d.filter(|&d| d as f64 >= f.exposure_us) {
                s.problem(
                    key,
                    format!(
                        "{d} µs is not less than the exposure ({} µs)",
                        f.exposure_us
                    ),
                );
            }
        }
    }
    if let Some(l) = &line {
        if !is_line_name(l) {
            s.problem(
                "strobe_line",
                format!("expected a line name like `Line2`, found {l:?}"),
            );
        }
    }
    let frame_start = match frame_start.as_deref().map(str::trim) {
        None => Some(FrameTrigger::FreeRun),
        Some(v) if v.eq_ignore_ascii_case("free_run") => Some(FrameTrigger::FreeRun),
        Some(v) if v.eq_ignore_ascii_case("software") => Some(FrameTrigger::Software),
        Some(v) if is_line_name(v) => {
            if line.as_deref().is_some_and(|l| l.eq_ignore_ascii_case(v)) {
                s.problem("frame_start", format!("{v} is already the strobe output"));
            }
            Some(FrameTrigger::Line {
                line: v.to_string(),
                activation: TRIGGER_ACTIVATIONS[activation.unwrap_or(0)].to_string(),
            })
        }
        Some(v) => {
            s.problem(
                "frame_start",
                format!("expected `free_run`, `software` or an input line (`Line3`), found {v:?}"),
            );
            None
        }
    };
    if activation.is_some() && !matches!(frame_start, Some(FrameTrigger::Line { .. })) {
        s.problem(
            "frame_start_activation",
            "only an input line (`frame_start = \"Line3\"`) has an activation",
        );
    }
    Some(TriggerWiring {
        strobe: StrobeSettings {
            line: line?,
            source: StrobeSource::ExposureActive,
            inverted,
        },
        event_channel: channel? as u8,
        active_low,
        start_delay_us: start_delay.unwrap_or(0),
        end_delay_us: end_delay.unwrap_or(0),
        frame_start: frame_start?,
    })
}

/// `Line0`, `Line3`, … (GenICam line names), or a board-level camera's `GPIO0`.
fn is_line_name(s: &str) -> bool {
    let digits = |t: &str| !t.is_empty() && t.bytes().all(|b| b.is_ascii_digit());
    s.strip_prefix("Line").is_some_and(digits) || s.strip_prefix("GPIO").is_some_and(digits)
}

fn output(s: &mut Section<'_>) -> OutputOptions {
    let d = OutputOptions::default();
    let compression = s.choice("png_compression", &["none", "fast", "balanced", "high"]);
    OutputOptions {
        fsync: s.boolean("fsync").unwrap_or(d.fsync),
        digests: s.boolean("digests").unwrap_or(d.digests),
        png_compression: compression.map_or(d.png_compression, |i| {
            [
                PngCompression::None,
                PngCompression::Fast,
                PngCompression::Balanced,
                PngCompression::High,
            ][i]
        }),
        duration_s: s.positive("duration_s", "seconds"),
    }
}
