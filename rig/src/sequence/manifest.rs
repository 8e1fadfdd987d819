//! `sequence.toml`: what a sequence holds and where it came from.
//!
//! Written first (with `status.complete = false`) and replaced, atomically, when the recording
//! finishes: `status.complete = true` plus the totals is the completion marker. A manifest
//! without it is a recording that was stopped before it finished (crash, kill, full disk), and
//! the reader says so. Unknown keys are ignored, so later minor versions can add keys without
//! breaking this reader; an incompatible change raises `format_version`.
use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::durable::{write_atomic, Durability};
use crate::device::PixelFormat;
use crate::events::{DigestHex, Geometry};
use crate::formats::date::utc_now_string;
use crate::formats::FormatError;

/// The value of the `format` key.
pub const FORMAT_NAME: &str = "evshutter-sequence";
/// The format version this crate writes, and the newest it reads.
pub const FORMAT_VERSION: u32 = 1;

/// The whole manifest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// Always [`FORMAT_NAME`].
    pub format: String,
    /// [`FORMAT_VERSION`] when written by this crate.
    pub format_version: u32,
    #[serde(default)]
    pub status: Status,
    #[serde(default)]
    pub rig: RigInfo,
    pub event_sensor: EventSensor,
    /// Absent for an events-only sequence.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frame_sensor: Option<FrameSensor>,
    /// The clock domains that timestamps refer to, by name.
    #[serde(default)]
    pub clocks: Vec<ClockDomain>,
    #[serde(default)]
    pub provenance: Provenance,
    /// A slot for calibration (intrinsics, the event↔frame homography or remap, time offsets),
    /// filled by calibration tools; free-form. By convention `file` names a file under
    /// `calibration/` and other keys hold values inline.
    #[serde(default, skip_serializing_if = "toml::Table::is_empty")]
    pub calibration: toml::Table,
    /// Set by the simulator (`evshutter simulate`): the scene, the camera and event-sensor
    /// settings and the seed, free-form; `docs/format.md` §9 lists the keys it writes.
    #[serde(default, skip_serializing_if = "toml::Table::is_empty")]
    pub simulation: toml::Table,
}

/// The completion marker and the totals the writer counted.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Status {
    /// The writer finished; the totals below are then filled in.
    #[serde(default)]
    pub complete: bool,
    /// When it finished, UTC `YYYY-MM-DD HH:MM:SS`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub finished: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub events: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub on_events: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub triggers: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frames: Option<u64>,
    /// Rows of `losses.csv`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub losses: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub t_first_us: Option<i64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub t_last_us: Option<i64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub events_raw_bytes: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub index_entries: Option<u64>,
    /// SHA3-224 of the CD event fields (faery's convention), if the writer computed them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub digests: Option<Digests>,
}

/// Per-field event digests, lowercase hex.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Digests {
    pub t: String,
    pub x: String,
    pub y: String,
    pub on: String,
}

impl From<DigestHex> for Digests {
    fn from(d: DigestHex) -> Self {
        Self {
            t: d.t,
            x: d.x,
            y: d.y,
            on: d.on,
        }
    }
}

/// The rig as a whole, and how the GS strobe reaches the event camera.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RigInfo {
    #[serde(default)]
    pub name: String,
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub description: String,
    /// Trigger-in channel the GS camera's exposure strobe is wired to.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub strobe_channel: Option<u8>,
    /// The strobe is active low (exposure starts on a falling edge).
    #[serde(default)]
    pub strobe_active_low: bool,
    /// Propagation delay of the exposure-start edge, µs (e.g. an opto output).
    #[serde(default)]
    pub strobe_start_delay_us: i64,
    /// Propagation delay of the exposure-end edge, µs.
    #[serde(default)]
    pub strobe_end_delay_us: i64,
}

/// The event camera. Its clock is the reference of the sequence: every `*_us` column is on it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EventSensor {
    #[serde(default)]
    pub model: String,
    #[serde(default)]
    pub serial: String,
    pub width: u16,
    pub height: u16,
    /// Name of its clock domain in `clocks`.
    #[serde(default = "event_clock")]
    pub clock: String,
    /// Prophesee `system_ID`, where known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub system_id: Option<u32>,
    /// Bias offsets from the factory values, as configured.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub biases: BTreeMap<String, i32>,
}

impl EventSensor {
    pub fn new(geometry: Geometry) -> Self {
        Self {
            model: String::new(),
            serial: String::new(),
            width: geometry.width,
            height: geometry.height,
            clock: event_clock(),
            system_id: None,
            biases: BTreeMap::new(),
        }
    }

    pub fn geometry(&self) -> Geometry {
        Geometry::new(self.width, self.height)
    }
}

/// The global-shutter frame camera.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrameSensor {
    #[serde(default)]
    pub model: String,
    #[serde(default)]
    pub serial: String,
    /// Size of the stored frames, pixels.
    pub width: u32,
    pub height: u32,
    /// PFNC name (Mono8, Mono16, RGB8, RGB16 → PNG; Mono32f, RGB32f → EXR).
    #[serde(with = "pixel_format_name")]
    pub pixel_format: PixelFormat,
    /// Colour filter of a raw Bayer mosaic stored as Mono (`RGGB`, `BGGR`, …), if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bayer_pattern: Option<String>,
    /// Name of its clock domain in `clocks` (the unit of `device_timestamp_ns`).
    #[serde(default = "gs_clock")]
    pub clock: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exposure_us: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frame_rate_hz: Option<f64>,
    /// `"global"` (default when absent) or `"rolling"`: a rolling-shutter camera exposes row
    /// `y` at `start + y·readout_us/(H−1)`, and its `frames.csv` exposure window is row 0's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shutter: Option<String>,
    /// Rolling shutter: time between the mid-exposures of the first and the last row, µs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub readout_us: Option<i64>,
    /// How stored values relate to irradiance: `"linear"` or `"srgb"`. Event-based photometric
    /// corrections need it (events see log of linear light); absent means unknown.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub transfer: Option<String>,
}

impl FrameSensor {
    pub fn new(width: u32, height: u32, pixel_format: PixelFormat) -> Self {
        Self {
            model: String::new(),
            serial: String::new(),
            width,
            height,
            pixel_format,
            bayer_pattern: None,
            clock: gs_clock(),
            exposure_us: None,
            frame_rate_hz: None,
            shutter: None,
            readout_us: None,
            transfer: None,
        }
    }
}

/// A clock that timestamps refer to.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ClockDomain {
    pub name: String,
    /// `us` or `ns`.
    pub unit: String,
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub description: String,
}

/// Where the data came from.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// When the sequence was created, UTC `YYYY-MM-DD HH:MM:SS`.
    #[serde(default)]
    pub created: String,
    /// The program that wrote it.
    #[serde(default)]
    pub software: String,
    /// What was recorded from (device serials, a replayed sequence, a synthetic generator).
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub source: String,
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub host: String,
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub operator: String,
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub notes: String,
    /// Host time (ns, realtime clock) when recording started.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub host_start_ns: Option<i64>,
    /// Anything else worth keeping.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub extra: BTreeMap<String, String>,
}

fn event_clock() -> String {
    "event".to_string()
}

fn gs_clock() -> String {
    "gs".to_string()
}

mod pixel_format_name {
    use super::PixelFormat;
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(f: &PixelFormat, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(f.name())
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<PixelFormat, D::Error> {
        let name = String::deserialize(d)?;
        name.parse().map_err(serde::de::Error::custom)
    }
}

impl Manifest {
    /// A manifest for a new recording: the standard clocks (`event` µs, `gs` ns, `host` ns),
    /// the creation date and this crate as the software.
    pub fn new(event_sensor: EventSensor, frame_sensor: Option<FrameSensor>) -> Self {
        Self {
            format: FORMAT_NAME.to_string(),
            format_version: FORMAT_VERSION,
            status: Status::default(),
            rig: RigInfo::default(),
            event_sensor,
            frame_sensor,
            clocks: vec![
                ClockDomain {
                    name: "event".into(),
                    unit: "us".into(),
                    description: "event camera time base (1 µs tick); the reference clock: \
                                  every *_us value of the sequence is on it"
                        .into(),
                },
                ClockDomain {
                    name: "gs".into(),
                    unit: "ns".into(),
                    description: "GS camera device clock (ChunkTimestamp / stream leader)".into(),
                },
                ClockDomain {
                    name: "host".into(),
                    unit: "ns".into(),
                    description: "host realtime clock (CLOCK_REALTIME), ms-accurate".into(),
                },
            ],
            provenance: Provenance {
                created: utc_now_string(),
                software: concat!("evshutter-rig ", env!("CARGO_PKG_VERSION")).to_string(),
                ..Provenance::default()
            },
            calibration: toml::Table::new(),
            simulation: toml::Table::new(),
        }
    }

    /// Parses and checks a manifest. `path` is only used in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Self, FormatError> {
        let manifest: Manifest = toml::from_str(text).map_err(|e| toml_error(path, text, &e))?;
        manifest.validate(path)?;
        Ok(manifest)
    }

    pub fn load(path: &Path) -> Result<Self, FormatError> {
        let text = std::fs::read_to_string(path).map_err(|e| FormatError::io(path, e))?;
        Self::parse(&text, path)
    }

    pub fn to_toml(&self) -> String {
        // Serialising plain structs, maps and tables cannot fail.
        toml::to_string(self).unwrap_or_default()
    }

    /// Replaces `path` atomically with this manifest.
    pub(crate) fn store(&self, path: &Path, durability: Durability) -> Result<(), FormatError> {
        write_atomic(path, self.to_toml().as_bytes(), durability)
    }

    /// The checks a parsed manifest must pass; each error names the key and its value.
    pub fn validate(&self, path: &Path) -> Result<(), FormatError> {
        let bad = |field: &str, value: &dyn ToString, reason: &str| {
            Err(FormatError::invalid(
                path,
                0,
                field,
                value.to_string(),
                reason,
            ))
        };
        if self.format != FORMAT_NAME {
            return bad(
                "format",
                &self.format,
                &format!("expected {FORMAT_NAME:?}: this is not an evshutter sequence"),
            );
        }
        if self.format_version == 0 || self.format_version > FORMAT_VERSION {
            return bad(
                "format_version",
                &self.format_version,
                &format!("this reader knows versions 1..={FORMAT_VERSION}: written by a newer evshutter?"),
            );
        }
        let e = &self.event_sensor;
        for (field, v) in [
            ("event_sensor.width", e.width),
            ("event_sensor.height", e.height),
        ] {
            if !(1..=2048).contains(&v) {
                return bad(field, &v, "must be in 1..=2048 (EVT 3.0 addresses 11 bits)");
            }
        }
        if let Some(f) = &self.frame_sensor {
            for (field, v) in [
                ("frame_sensor.width", f.width),
                ("frame_sensor.height", f.height),
            ] {
                if v == 0 || v > 1 << 16 {
                    return bad(field, &v, "must be in 1..=65536");
                }
            }
            for (field, v) in [
                ("frame_sensor.exposure_us", f.exposure_us),
                ("frame_sensor.frame_rate_hz", f.frame_rate_hz),
            ] {
                if let Some(v) = v.filter(|v| !(v.is_finite() && *v > 0.0)) {
                    return bad(field, &v, "must be a positive number");
                }
            }
            if let Some(s) = f
                .shutter
                .as_ref()
                .filter(|s| *s != "global" && *s != "rolling")
            {
                return bad(
                    "frame_sensor.shutter",
                    s,
                    "expected \"global\" or \"rolling\"",
                );
            }
            if let Some(r) = f.readout_us.filter(|&r| r < 0) {
                return bad("frame_sensor.readout_us", &r, "must be ≥ 0");
            }
            if let Some(t) = f
                .transfer
                .as_ref()
                .filter(|t| *t != "linear" && *t != "srgb")
            {
                return bad(
                    "frame_sensor.transfer",
                    t,
                    "expected \"linear\" or \"srgb\"",
                );
            }
        }
        if let Some(c) = self.rig.strobe_channel.filter(|&c| c > 15) {
            return bad(
                "rig.strobe_channel",
                &c,
                "EVT 3.0 trigger channels are 0..=15",
            );
        }
        for (i, c) in self.clocks.iter().enumerate() {
            if c.unit != "us" && c.unit != "ns" {
                return bad(
                    &format!("clocks[{i}].unit"),
                    &c.unit,
                    "expected \"us\" or \"ns\"",
                );
            }
            if self.clocks[..i].iter().any(|o| o.name == c.name) {
                return bad(
                    &format!("clocks[{i}].name"),
                    &c.name,
                    "two clocks have this name",
                );
            }
        }
        let mut clock_refs = vec![("event_sensor.clock", &self.event_sensor.clock)];
        if let Some(f) = &self.frame_sensor {
            clock_refs.push(("frame_sensor.clock", &f.clock));
        }
        if !self.clocks.is_empty() {
            for (field, name) in clock_refs {
                if !self.clocks.iter().any(|c| &c.name == name) {
                    return bad(field, name, "no clock of this name in [[clocks]]");
                }
            }
        }
        Ok(())
    }
}

/// A TOML error as a [`FormatError`] naming the byte offset, the key of that line and its text.
fn toml_error(path: &Path, text: &str, e: &toml::de::Error) -> FormatError {
    let span = e.span().unwrap_or(0..0);
    let mut start = span.start.min(text.len());
    while !text.is_char_boundary(start) {
        start -= 1;
    }
    let line_start = text[..start].rfind('\n').map_or(0, |i| i + 1);
    let line_end = text[start..].find('\n').map_or(text.len(), |i| start + i);
    let line = text[line_start..line_end].trim();
    let field = match line.split_once('=') {
        Some((key, _)) if !line.starts_with('[') => key.trim().to_string(),
        _ => line.to_string(),
    };
    let value = text
        .get(span.clone())
        .filter(|v| !v.is_empty() && v.len() < 200)
        .unwrap_or(line);
    let reason = e.message().trim().to_string();
    FormatError::invalid(path, start as u64, field, value, reason)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Manifest {
        let mut m = Manifest::new(
            EventSensor::new(Geometry::new(1280, 720)),
            Some(FrameSensor::new(1440, 1080, PixelFormat::Mono16)),
        );
        m.rig.strobe_channel = Some(0);
        m.event_sensor.biases.insert("diff_on".into(), 10);
        m.calibration
            .insert("file".into(), "calibration/rig.toml".into());
        m.provenance.extra.insert("lens".into(), "8 mm".into());
        m
    }

    #[test]
    fn round_trips_through_toml() {
        let m = sample();
        let text = m.to_toml();
        assert!(text.contains("format_version = 1"), "{text}");
        assert!(text.contains("pixel_format = \"Mono16\""), "{text}");
        let back = Manifest::parse(&text, Path::new("sequence.toml")).unwrap();
        assert_eq!(back, m);
    }

    #[test]
    fn errors_name_key_and_value() {
        let p = Path::new("seq/sequence.toml");
        let text = sample()
            .to_toml()
            .replace("pixel_format = \"Mono16\"", "pixel_format = \"Bayer\"");
        let err = Manifest::parse(&text, p).unwrap_err().to_string();
        assert!(
            err.contains("seq/sequence.toml") && err.contains("pixel_format"),
            "{err}"
        );
        assert!(err.contains("Bayer"), "{err}");

        let text = sample()
            .to_toml()
            .replace("format_version = 1", "format_version = 9");
        let err = Manifest::parse(&text, p).unwrap_err().to_string();
        assert!(err.contains("format_version = \"9\""), "{err}");

        let text = sample().to_toml().replace("width = 1280", "width = 4000");
        let err = Manifest::parse(&text, p).unwrap_err().to_string();
        assert!(err.contains("event_sensor.width = \"4000\""), "{err}");

        let err = Manifest::parse("format = 3", p).unwrap_err().to_string();
        assert!(err.contains("format"), "{err}");
    }
}
