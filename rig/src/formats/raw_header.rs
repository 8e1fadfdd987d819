//! The Prophesee `.raw` text header: `% key value` lines before the binary EVT stream
//! (`../shared/reference/event-formats.md` §4).
use crate::events::Geometry;
use crate::formats::common::EventFormat;
use crate::formats::date::utc_now_string;

/// A parsed `.raw` header, keys in file order.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct RawHeader {
    pub entries: Vec<(String, String)>,
    /// Bytes the header occupies at the start of the file (0 for a headerless stream).
    pub len: usize,
    /// Whether it ended with `% end` (old files, e.g. 2020 Prophesee samples, do not).
    pub has_end: bool,
}

/// Lines longer than this cannot be header lines: the "header" is binary data that happens to
/// start with `% `.
const MAX_LINE: usize = 4096;

/// What the header says about the stream.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StreamDescription {
    pub format: EventFormat,
    pub geometry: Option<Geometry>,
}

/// Header key (this crate's extension, also in `.dat` files) holding the absolute time of the
/// stream's time 0, µs: a non-negative multiple of the format's clock period
/// ([`time_period_us`]). Writers set it to the period's multiple at or below the first event, so
/// a stream starts at its first event whatever its absolute time; a reader that ignores the key
/// sees every time less the base, as after OpenEB's time shifting.
pub const TIME_BASE_KEY: &str = "evshutter_time_base_us";

/// The period of a stream format's sensor clock, µs: EVT 3.0 2²⁴, EVT 2.0 / 2.1 2³⁴, `.dat` 2³²
/// (`None` for CSV and HDF5, which hold absolute times: HDF5's `t_offset` plus 32-bit times).
pub fn time_period_us(format: EventFormat) -> Option<i64> {
    match format {
        EventFormat::Evt3 => Some(1 << 24),
        EventFormat::Evt2 | EventFormat::Evt21 { .. } => Some(1 << 34),
        EventFormat::Dat => Some(1 << 32),
        EventFormat::Csv | EventFormat::Hdf5 => None,
    }
}

/// The time base for a stream of `format` whose first time is `t` (≥ 0): the multiple of the
/// format's clock period at or below it.
pub fn time_base_for(format: EventFormat, t: i64) -> i64 {
    time_period_us(format).map_or(0, |p| t - t.rem_euclid(p))
}

/// A header's [`TIME_BASE_KEY`] that is not a time base of its stream's clock.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error(
    "header {TIME_BASE_KEY} = {value:?}: expected a non-negative multiple of {period_us} µs (the {format} clock period)"
)]
pub struct TimeBaseError {
    /// The value as the header gives it.
    pub value: String,
    pub period_us: i64,
    pub format: EventFormat,
}

impl RawHeader {
    /// The stream's time base ([`TIME_BASE_KEY`]; 0 when absent), checked to be a non-negative
    /// multiple of the clock period of `format`. The error names the key and the value.
    pub fn time_base_us(&self, format: EventFormat) -> Result<i64, TimeBaseError> {
        let Some(value) = self.get(TIME_BASE_KEY) else {
            return Ok(0);
        };
        let period = time_period_us(format).unwrap_or(1);
        match value.trim().parse::<i64>() {
            Ok(base) if base >= 0 && base % period == 0 => Ok(base),
            _ => Err(TimeBaseError {
                value: value.to_string(),
                period_us: period,
                format,
            }),
        }
    }

    /// Parses the header at the start of `bytes`: the run of lines starting with `"% "`, up to
    /// `% end` or the first other line. Value tokens are re-joined with single spaces.
    pub fn parse(bytes: &[u8]) -> Self {
        let mut header = Self::default();
        let mut pos = 0;
        while bytes[pos..].starts_with(b"% ") {
            let rest = &bytes[pos..];
            let eol = match rest.iter().take(MAX_LINE).position(|&b| b == b'\n') {
                Some(eol) => eol,
                // The last line of a header-only file may lack its newline; binary EVT data
                // (time words, rows) always holds control bytes, text does not.
                None if rest.len() <= MAX_LINE && is_text(rest) => rest.len(),
                None => break,
            };
            let line = String::from_utf8_lossy(&rest[2..eol]);
            let line = line.trim_end_matches('\r');
            pos = (pos + eol + 1).min(bytes.len());
            if line.trim() == "end" {
                header.has_end = true;
                break;
            }
            let mut tokens = line.split_whitespace();
            if let Some(key) = tokens.next() {
                let value = tokens.collect::<Vec<_>>().join(" ");
                header.entries.push((key.to_string(), value));
            }
        }
        header.len = pos;
        header
    }

    pub fn get(&self, key: &str) -> Option<&str> {
        self.entries
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    pub fn set(&mut self, key: &str, value: impl Into<String>) {
        let value = value.into();
        match self.entries.iter_mut().find(|(k, _)| k == key) {
            Some(entry) => entry.1 = value,
            None => self.entries.push((key.to_string(), value)),
        }
    }

    pub fn remove(&mut self, key: &str) {
        self.entries.retain(|(k, _)| k != key);
    }

    fn system_id(&self) -> Option<u32> {
        self.get("system_ID")?.trim().parse().ok()
    }

    /// Format and geometry, from `format`, else the legacy `evt` key, else `system_ID`.
    /// `Ok(None)` when the header says nothing about the format. An error names the key and value.
    pub fn describe(&self) -> Result<Option<StreamDescription>, String> {
        let mut geometry = self.geometry_from_keys()?;
        let format = if let Some(value) = self.get("format") {
            let mut parts = value.split(';');
            let name = parts.next().unwrap_or("").trim();
            let mut width = None;
            let mut height = None;
            let mut endianness = self.get("endianness").map(str::to_string);
            for option in parts {
                let (k, v) = option.split_once('=').unwrap_or((option, ""));
                match k.trim() {
                    "width" => width = Some(parse_dim("format width", v)?),
                    "height" => height = Some(parse_dim("format height", v)?),
                    "endianness" => endianness = Some(v.trim().to_string()),
                    _ => {}
                }
            }
            if let (Some(w), Some(h)) = (width, height) {
                geometry = Some(Geometry::new(w, h));
            }
            match name.to_ascii_uppercase().as_str() {
                "EVT3" | "EVT3.0" => EventFormat::Evt3,
                "EVT2" | "EVT2.0" => EventFormat::Evt2,
                "EVT21" | "EVT2.1" => EventFormat::Evt21 {
                    legacy: self.evt21_legacy(endianness.as_deref())?,
                },
                _ => {
                    return Err(format!(
                        "header key `format` = {value:?}: unsupported format {name:?} (known: EVT2, EVT21, EVT3)"
                    ))
                }
            }
        } else if let Some(value) = self.get("evt") {
            match value.trim() {
                "3.0" | "3" => EventFormat::Evt3,
                "2.0" | "2" => EventFormat::Evt2,
                "2.1" => EventFormat::Evt21 {
                    legacy: self.evt21_legacy(self.get("endianness"))?,
                },
                other => {
                    return Err(format!(
                        "header key `evt` = {other:?}: unsupported version (known: 2.0, 2.1, 3.0)"
                    ))
                }
            }
        } else if let Some((format, g)) = self.system_id().and_then(format_for_system_id) {
            geometry = geometry.or(Some(g));
            format
        } else {
            return Ok(None);
        };
        if geometry.is_none() {
            geometry = self
                .system_id()
                .and_then(format_for_system_id)
                .filter(|(f, _)| *f == format)
                .map(|(_, g)| g);
        }
        Ok(Some(StreamDescription { format, geometry }))
    }

    fn evt21_legacy(&self, endianness: Option<&str>) -> Result<bool, String> {
        match endianness.map(str::trim) {
            Some("legacy") => Ok(true),
            Some("little") => Ok(false),
            Some(other) => Err(format!(
                "header key `endianness` = {other:?}: expected legacy or little"
            )),
            // OpenEB: legacy unless the file is from a newer Prophesee system.
            None => Ok(self.system_id().is_none_or(|id| id < 0x37)),
        }
    }

    fn geometry_from_keys(&self) -> Result<Option<Geometry>, String> {
        if let Some(value) = self.get("geometry") {
            return value
                .parse::<Geometry>()
                .map(Some)
                .map_err(|e| format!("header key `geometry`: {e}"));
        }
        match (self.get("width"), self.get("height")) {
            (Some(w), Some(h)) => Ok(Some(Geometry::new(
                parse_dim("width", w)?,
                parse_dim("height", h)?,
            ))),
            _ => Ok(None),
        }
    }

    /// A header for a stream this crate writes. Keys of `base` (e.g. the header of the file being
    /// converted) are kept as provenance, except those describing the encoding, which are set
    /// anew; the keys Metavision needs to open the file are added when missing.
    pub fn for_stream(format: EventFormat, geometry: Geometry, base: Option<&RawHeader>) -> Self {
        let mut header = base.cloned().unwrap_or_default();
        for key in [
            "format",
            "evt",
            "geometry",
            "endianness",
            "width",
            "height",
            "end",
            TIME_BASE_KEY,
        ] {
            header.remove(key);
        }
        let (name, evt) = match format {
            EventFormat::Evt2 => ("EVT2".to_string(), "2.0"),
            EventFormat::Evt21 { legacy } => (
                format!(
                    "EVT21;endianness={}",
                    if legacy { "legacy" } else { "little" }
                ),
                "2.1",
            ),
            _ => ("EVT3".to_string(), "3.0"),
        };
        let (name, rest) = name
            .split_once(';')
            .map_or((name.as_str(), None), |(a, b)| (a, Some(b)));
        let mut value = format!("{name};height={};width={}", geometry.height, geometry.width);
        if let Some(rest) = rest {
            value.push(';');
            value.push_str(rest);
        }
        header.set("format", value);
        header.set("evt", evt);
        header.set("geometry", geometry.to_string());
        for key in [
            "camera_integrator_name",
            "integrator_name",
            "plugin_integrator_name",
        ] {
            if header.get(key).is_none() {
                header.set(key, "Prophesee");
            }
        }
        if header.get("date").is_none() && header.get("Date").is_none() {
            header.set("date", utc_now_string());
        }
        if header.get("system_ID").is_none() {
            if let Some((id, plugin, generation)) = system_for(format, geometry) {
                header.set("system_ID", id.to_string());
                header.set("plugin_name", plugin);
                header.set("sensor_generation", generation);
            }
        }
        header
    }

    /// The header as bytes: keys sorted (as OpenEB writes them), then `% end`.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut entries = self.entries.clone();
        entries.sort();
        let mut out = String::new();
        for (k, v) in entries {
            out.push_str(&format!("% {k} {v}\n"));
        }
        out.push_str("% end\n");
        out.into_bytes()
    }
}

/// Printable text (tabs allowed): what a header line, and no EVT word stream, consists of.
fn is_text(bytes: &[u8]) -> bool {
    bytes.iter().all(|&b| b >= 0x20 || b == b'\t' || b == b'\r')
}

fn parse_dim(what: &str, value: &str) -> Result<u16, String> {
    match value.trim().parse::<u16>() {
        Ok(v) if (1..=2048).contains(&v) => Ok(v),
        _ => Err(format!(
            "header {what} = {value:?}: expected an integer in 1..=2048"
        )),
    }
}

/// OpenEB's inference of the format from `system_ID` when no `format` key exists.
fn format_for_system_id(id: u32) -> Option<(EventFormat, Geometry)> {
    match id {
        0x15 => Some((EventFormat::Evt2, Geometry::new(640, 480))),
        0x28 => Some((EventFormat::Evt3, Geometry::new(640, 480))),
        0x30..=0x32 => Some((EventFormat::Evt3, Geometry::new(1280, 720))),
        _ => None,
    }
}

/// The Prophesee system a file of this format and size most likely came from, so Metavision
/// picks a plugin that opens it.
fn system_for(format: EventFormat, g: Geometry) -> Option<(u32, &'static str, &'static str)> {
    match (format, g.width, g.height) {
        (EventFormat::Evt3 | EventFormat::Evt21 { .. }, 1280, 720) => {
            Some((49, "hal_plugin_imx636_evk4", "4.2"))
        }
        (EventFormat::Evt3, 640, 480) => Some((40, "hal_plugin_gen31_evk3", "3.1")),
        (EventFormat::Evt2, 640, 480) => Some((21, "hal_plugin_gen3_fx3", "3.0")),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_bases_are_multiples_of_the_clock_period() {
        let header = |value: &str| {
            RawHeader::parse(format!("% {TIME_BASE_KEY} {value}\n% end\n").as_bytes())
        };
        assert_eq!(RawHeader::default().time_base_us(EventFormat::Evt3), Ok(0));
        let base = 3 << 24;
        assert_eq!(
            header(&base.to_string()).time_base_us(EventFormat::Evt3),
            Ok(base)
        );
        let e = header("1000").time_base_us(EventFormat::Evt3).unwrap_err();
        assert_eq!((e.value.as_str(), e.period_us), ("1000", 1 << 24));
        assert_eq!(
            e.to_string(),
            format!(
                "header {TIME_BASE_KEY} = \"1000\": expected a non-negative multiple of 16777216 µs (the evt3 clock period)"
            )
        );
        assert!(header("-16777216").time_base_us(EventFormat::Evt3).is_err());
        assert!(header("x").time_base_us(EventFormat::Evt2).is_err());
    }

    #[test]
    fn header_without_end_stops_at_binary() {
        let mut bytes =
            b"% date 2020-09-25 10:00:00\n% evt 2.0\n% integrator_name   Prophesee\n".to_vec();
        bytes.extend_from_slice(&[0x00, 0x00, 0x00, 0x80]);
        let h = RawHeader::parse(&bytes);
        assert_eq!(h.len, bytes.len() - 4);
        assert!(!h.has_end);
        assert_eq!(h.get("integrator_name"), Some("Prophesee"));
        assert_eq!(h.get("date"), Some("2020-09-25 10:00:00"));
        let d = h.describe().unwrap().unwrap();
        assert_eq!(d.format, EventFormat::Evt2);
        assert_eq!(d.geometry, None);
    }

    #[test]
    fn last_header_line_without_newline_is_header() {
        let text = b"% evt 3.0\n% format EVT3;height=480;width=640";
        let h = RawHeader::parse(text);
        assert_eq!(h.entries.len(), 2);
        assert_eq!(h.len, text.len());
        let d = h.describe().unwrap().unwrap();
        assert_eq!(d.geometry, Some(Geometry::new(640, 480)));
        // Binary data after a header without `% end` is not swallowed.
        let h = RawHeader::parse(b"% evt 3.0\n% x\x00\x80");
        assert_eq!(h.len, 10);
    }

    #[test]
    fn format_key_gives_geometry() {
        let h = RawHeader::parse(b"% format EVT3;height=720;width=1280\n% end\n\x00\x80");
        assert!(h.has_end);
        let d = h.describe().unwrap().unwrap();
        assert_eq!(d.format, EventFormat::Evt3);
        assert_eq!(d.geometry, Some(Geometry::new(1280, 720)));
        let h =
            RawHeader::parse(b"% format EVT21;height=720;width=1280;endianness=little\n% end\n");
        assert_eq!(
            h.describe().unwrap().unwrap().format,
            EventFormat::Evt21 { legacy: false }
        );
    }

    #[test]
    fn system_id_infers_format_and_unknown_names_fail() {
        let h = RawHeader::parse(b"% system_ID 21\n% end\n");
        let d = h.describe().unwrap().unwrap();
        assert_eq!(
            (d.format, d.geometry),
            (EventFormat::Evt2, Some(Geometry::new(640, 480)))
        );
        let err = RawHeader::parse(b"% format HISTO3D;height=1;width=1\n")
            .describe()
            .unwrap_err();
        assert!(err.contains("HISTO3D"), "{err}");
        assert!(RawHeader::parse(b"% geometry 12\n% evt 3.0\n")
            .describe()
            .is_err());
        assert_eq!(RawHeader::parse(b"").describe(), Ok(None));
    }

    #[test]
    fn written_header_round_trips() {
        let h = RawHeader::for_stream(EventFormat::Evt3, Geometry::new(1280, 720), None);
        let bytes = h.to_bytes();
        let text = String::from_utf8(bytes.clone()).unwrap();
        assert!(text.ends_with("% end\n"));
        assert!(text.contains("% integrator_name Prophesee\n"));
        assert!(text.contains("% system_ID 49\n"));
        let parsed = RawHeader::parse(&bytes);
        assert_eq!(parsed.len, bytes.len());
        let d = parsed.describe().unwrap().unwrap();
        assert_eq!(
            (d.format, d.geometry),
            (EventFormat::Evt3, Some(Geometry::new(1280, 720)))
        );
    }
}
