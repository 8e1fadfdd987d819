//! `frames.csv`: one row per stored GS frame, its times and its file.
//!
//! Columns (v1): `frame_id, exposure_start_us, exposure_end_us, exposure_origin,
//! device_timestamp_ns, host_timestamp_ns, file, file_bytes`. Exposure times are µs on the
//! event clock and empty while unknown; `exposure_origin` says how the window was obtained
//! (`measured`, `start_filled`, `end_filled`, `predicted`, see [`WindowOrigin`]).
//! `file_bytes` lets a reader check a frame file is whole without decoding it.
use crate::device::FrameInfo;
use crate::formats::FormatError;
use crate::sync::{ExposureWindow, FrameStamp, WindowOrigin};

use super::table::Row;

/// The columns of `frames.csv`, in order.
pub const FRAME_COLUMNS: [&str; 8] = [
    "frame_id",
    "exposure_start_us",
    "exposure_end_us",
    "exposure_origin",
    "device_timestamp_ns",
    "host_timestamp_ns",
    "file",
    "file_bytes",
];

/// Event-clock times beyond this cannot be right (and keep every difference of two times in
/// range).
const MAX_TIME_US: i64 = 1 << 62;

/// The sub-folder of frame files.
pub const FRAMES_DIR: &str = "frames";

/// What the recorder knows about a frame when it stores it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FrameMeta {
    /// The camera's frame id.
    pub frame_id: u64,
    /// Exposure start on the GS camera clock, ns.
    pub device_ns: i64,
    /// Host time the frame arrived, ns.
    pub host_ns: Option<i64>,
    /// The exposure on the event clock, once trigger sync has it.
    pub exposure: Option<ExposureWindow>,
}

impl From<&FrameInfo> for FrameMeta {
    fn from(info: &FrameInfo) -> Self {
        Self {
            frame_id: info.id,
            device_ns: info.device_ns,
            host_ns: Some(info.host_ns),
            exposure: None,
        }
    }
}

/// One row of `frames.csv`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FrameRecord {
    pub frame_id: u64,
    pub exposure: Option<ExposureWindow>,
    pub device_ns: i64,
    pub host_ns: Option<i64>,
    /// Path of the frame file relative to the sequence folder (`frames/000000.png`).
    pub file: String,
    pub file_bytes: u64,
}

impl FrameRecord {
    pub fn meta(&self) -> FrameMeta {
        FrameMeta {
            frame_id: self.frame_id,
            device_ns: self.device_ns,
            host_ns: self.host_ns,
            exposure: self.exposure,
        }
    }

    /// The frame as trigger sync wants it (device time in µs, rounded down).
    pub fn stamp(&self) -> FrameStamp {
        FrameStamp {
            id: self.frame_id,
            device_t: self.device_ns.div_euclid(1000),
        }
    }

    /// Mid-exposure on the event clock, µs (the usual timestamp of a GS frame).
    pub fn mid_exposure_us(&self) -> Option<i64> {
        self.exposure.map(|w| w.mid_t())
    }

    pub(crate) fn to_row(&self, out: &mut String) {
        use std::fmt::Write;
        let opt = |v: Option<i64>| v.map_or(String::new(), |v| v.to_string());
        let (start, end, origin) = match self.exposure {
            Some(w) => (
                w.start.to_string(),
                w.end.to_string(),
                origin_name(w.origin),
            ),
            None => (String::new(), String::new(), ""),
        };
        let _ = writeln!(
            out,
            "{},{start},{end},{origin},{},{},{},{}",
            self.frame_id,
            self.device_ns,
            opt(self.host_ns),
            self.file,
            self.file_bytes
        );
    }

    pub(crate) fn from_row(row: &Row<'_>) -> Result<Self, FormatError> {
        let start: Option<i64> = row.parse_opt(1)?;
        let end: Option<i64> = row.parse_opt(2)?;
        let origin = row.text(3).trim();
        let exposure = match (start, end) {
            (None, None) if origin.is_empty() => None,
            (Some(start), Some(end)) => {
                if !(0..MAX_TIME_US).contains(&start) {
                    return Err(row.invalid(1, "event-clock times are in 0..2^62 µs"));
                }
                if !(0..MAX_TIME_US).contains(&end) {
                    return Err(row.invalid(2, "event-clock times are in 0..2^62 µs"));
                }
                if end < start {
                    return Err(row.invalid(2, format!("exposure ends before it starts ({start})")));
                }
                let origin = parse_origin(origin).ok_or_else(|| {
                    row.invalid(
                        3,
                        "expected measured, start_filled, end_filled or predicted",
                    )
                })?;
                Some(ExposureWindow { start, end, origin })
            }
            _ => {
                return Err(row.invalid(
                    3,
                    "exposure start, end and origin must be all given or all empty",
                ))
            }
        };
        let file = row.text(6).trim().to_string();
        check_frame_path(&file).map_err(|reason| row.invalid(6, reason))?;
        Ok(Self {
            frame_id: row.parse(0)?,
            exposure,
            device_ns: row.parse(4)?,
            host_ns: row.parse_opt(5)?,
            file,
            file_bytes: row.parse(7)?,
        })
    }
}

fn origin_name(o: WindowOrigin) -> &'static str {
    match o {
        WindowOrigin::Measured => "measured",
        WindowOrigin::StartFilled => "start_filled",
        WindowOrigin::EndFilled => "end_filled",
        WindowOrigin::Predicted => "predicted",
    }
}

fn parse_origin(s: &str) -> Option<WindowOrigin> {
    Some(match s {
        "measured" => WindowOrigin::Measured,
        "start_filled" => WindowOrigin::StartFilled,
        "end_filled" => WindowOrigin::EndFilled,
        "predicted" => WindowOrigin::Predicted,
        _ => return None,
    })
}

/// A frame path must stay inside the sequence: `frames/<name>.png|exr`, no other folders.
pub(crate) fn check_frame_path(file: &str) -> Result<(), &'static str> {
    let Some(name) = file.strip_prefix("frames/") else {
        return Err("frame files live under frames/");
    };
    if name.is_empty()
        || name.contains(['/', '\\'])
        || name.starts_with('.')
        || !(name.ends_with(".png") || name.ends_with(".exr"))
    {
        return Err("expected frames/<name>.png or frames/<name>.exr");
    }
    Ok(())
}

/// The file name of the `ordinal`-th frame stored.
pub(crate) fn frame_file_name(ordinal: u64, extension: &str) -> String {
    format!("{FRAMES_DIR}/{ordinal:06}.{extension}")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sequence::table;

    #[test]
    fn rows_round_trip() {
        let records = [
            FrameRecord {
                frame_id: 7,
                exposure: Some(ExposureWindow {
                    start: 1000,
                    end: 6000,
                    origin: WindowOrigin::EndFilled,
                }),
                device_ns: -5,
                host_ns: Some(1_675_956_550_318_678_998),
                file: frame_file_name(0, "png"),
                file_bytes: 1234,
            },
            FrameRecord {
                frame_id: 8,
                exposure: None,
                device_ns: 10_000_000,
                host_ns: None,
                file: frame_file_name(1, "exr"),
                file_bytes: 1,
            },
        ];
        let mut text = FRAME_COLUMNS.join(",") + "\n";
        for r in &records {
            r.to_row(&mut text);
        }
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("frames.csv");
        std::fs::write(&p, &text).unwrap();
        let mut got = Vec::new();
        table::read(&p, &FRAME_COLUMNS, |row| {
            got.push(FrameRecord::from_row(row)?);
            Ok(())
        })
        .unwrap();
        assert_eq!(got, records);
        assert_eq!(got[0].mid_exposure_us(), Some(3500));
        assert_eq!(
            got[0].stamp(),
            FrameStamp {
                id: 7,
                device_t: -1
            }
        );
    }

    #[test]
    fn paths_stay_inside() {
        assert!(check_frame_path("frames/000001.png").is_ok());
        for bad in [
            "../x.png",
            "frames/../x.png",
            "/etc/passwd",
            "frames/a/b.png",
            "frames/x.txt",
            "frames/.png",
        ] {
            assert!(check_frame_path(bad).is_err(), "{bad}");
        }
    }
}
