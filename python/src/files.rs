//! Event files: read whole or in time windows, write, inspect, digests.
use std::path::PathBuf;

use evshutter::acquire::convert::format_for_output;
use evshutter::rig::events::{EventBuffer, StreamSummary};
use evshutter::rig::formats::file::{EventReader, EventWriter, OpenOptions};
use evshutter::rig::formats::EventFormat;
use evshutter::rig::TriggerEvent;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::{events_dict, extract_geometry, extract_triggers, triggers_dict, EventColumns};
use crate::errors;

fn open_options(format: Option<&str>, geometry: Option<(u32, u32)>) -> PyResult<OpenOptions> {
    let format = format
        .map(|f| {
            f.parse::<EventFormat>()
                .map_err(|e| errors::value("format", e))
        })
        .transpose()?;
    Ok(OpenOptions {
        format,
        geometry: extract_geometry(geometry, "geometry")?,
        ..OpenOptions::default()
    })
}

fn open(
    path: &std::path::Path,
    format: Option<&str>,
    geometry: Option<(u32, u32)>,
) -> PyResult<EventReader> {
    let options = open_options(format, geometry)?;
    EventReader::open(path, &options).map_err(|e| errors::format("path", e))
}

/// The file's facts beside the columns: format, width, height (None when unknown), triggers.
fn describe<'py>(
    py: Python<'py>,
    reader: &EventReader,
    dict: &Bound<'py, PyDict>,
    triggers: &[TriggerEvent],
) -> PyResult<()> {
    dict.set_item("triggers", triggers_dict(py, triggers)?)?;
    dict.set_item("format", reader.format().name())?;
    dict.set_item("width", reader.geometry().map(|g| g.width))?;
    dict.set_item("height", reader.geometry().map(|g| g.height))?;
    Ok(())
}

/// Reads every event of an event file (.raw EVT 2/2.1/3, .dat, .csv, .h5 with the hdf5
/// feature) into numpy: a dict with t (int64 µs), x, y (uint16), on (bool), triggers (a dict
/// t, channel, rising), format, width, height.
#[pyfunction]
#[pyo3(signature = (path, format=None, geometry=None))]
pub fn read<'py>(
    py: Python<'py>,
    path: PathBuf,
    format: Option<&str>,
    geometry: Option<(u32, u32)>,
) -> PyResult<Bound<'py, PyDict>> {
    let mut reader = open(&path, format, geometry)?;
    let (events, triggers) = py
        .detach(|| reader.read_all())
        .map_err(|e| errors::format("path", e))?;
    let dict = events_dict(py, events)?;
    describe(py, &reader, &dict, &triggers)?;
    Ok(dict)
}

/// Streams an event file in consecutive windows of `window_us` µs (the first starts at the
/// first event), each a dict like [`read`]'s plus t0 and t1 (the window is [t0, t1)).
#[pyclass(unsendable)]
pub struct Windows {
    reader: EventReader,
    window_us: i64,
    t0: Option<i64>,
    events: EventBuffer,
    triggers: Vec<TriggerEvent>,
    exhausted: bool,
}

#[pyfunction]
#[pyo3(signature = (path, window_us, format=None, geometry=None))]
pub fn windows(
    path: PathBuf,
    window_us: i64,
    format: Option<&str>,
    geometry: Option<(u32, u32)>,
) -> PyResult<Windows> {
    if window_us <= 0 {
        return Err(errors::value(
            "window_us",
            format!("{window_us}: must be positive"),
        ));
    }
    Ok(Windows {
        reader: open(&path, format, geometry)?,
        window_us,
        t0: None,
        events: EventBuffer::new(),
        triggers: Vec::new(),
        exhausted: false,
    })
}

#[pymethods]
impl Windows {
    fn __iter__(slf: PyRef<'_, Self>) -> PyRef<'_, Self> {
        slf
    }

    fn __next__<'py>(&mut self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        // Read until the buffer holds an event past the window (or the file ends).
        loop {
            let t0 = self
                .t0
                .or_else(|| self.events.t.first().copied())
                .or_else(|| self.triggers.first().map(|t| t.t));
            if let Some(t0) = t0 {
                let t1 = t0.saturating_add(self.window_us);
                let past = self.events.t.last().is_some_and(|&t| t >= t1);
                if past || self.exhausted {
                    if self.exhausted && self.events.is_empty() && self.triggers.is_empty() {
                        return Ok(None);
                    }
                    return self.take(py, t0, t1).map(Some);
                }
            } else if self.exhausted {
                return Ok(None);
            }
            let more = self
                .reader
                .read_chunk(&mut self.events, &mut self.triggers)
                .map_err(|e| errors::format("path", e))?;
            self.exhausted = !more;
        }
    }
}

impl Windows {
    /// Moves the events and triggers before `t1` out as the window [t0, t1).
    fn take<'py>(&mut self, py: Python<'py>, t0: i64, t1: i64) -> PyResult<Bound<'py, PyDict>> {
        let n = self.events.t.partition_point(|&t| t < t1);
        let window = self.events.as_slice().range(0, n).to_buffer();
        self.events.drain_front(n);
        let k = self.triggers.partition_point(|t| t.t < t1);
        let triggers: Vec<TriggerEvent> = self.triggers.drain(..k).collect();
        self.t0 = Some(t1);
        let dict = events_dict(py, window)?;
        describe(py, &self.reader, &dict, &triggers)?;
        dict.set_item("t0", t0)?;
        dict.set_item("t1", t1)?;
        Ok(dict)
    }
}

/// Writes events (a dict t/x/y/on as [`read`] returns) to `path`: EVT 3.0 `.raw`, `.evt2`,
/// `.dat`, `.csv`, `.h5` (hdf5 feature), by extension or `format`. A `.raw` needs `geometry`
/// (taken from the dict's width/height when absent).
#[pyfunction]
#[pyo3(signature = (path, events, geometry=None, triggers=None, format=None))]
pub fn write(
    py: Python<'_>,
    path: PathBuf,
    events: &Bound<'_, PyAny>,
    geometry: Option<(u32, u32)>,
    triggers: Option<&Bound<'_, PyAny>>,
    format: Option<&str>,
) -> PyResult<()> {
    let columns = EventColumns::extract(events, "events")?;
    let geometry = match geometry {
        Some(g) => Some(g),
        None => dict_geometry(events)?,
    };
    let geometry = extract_geometry(geometry, "geometry")?;
    let triggers = match triggers {
        Some(t) => extract_triggers(Some(t), "triggers")?,
        None => extract_triggers(
            events.get_item("triggers").ok().as_ref(),
            "events['triggers']",
        )?,
    };
    let format = match format {
        Some(f) => f.parse::<EventFormat>().map_err(|e| errors::value("format", e))?,
        None => format_for_output(&path).ok_or_else(|| {
            errors::value(
                "path",
                format!(
                    "{}: cannot tell the format from the extension; pass format='evt3'|'evt2'|'dat'|'csv'|'hdf5'",
                    path.display()
                ),
            )
        })?,
    };
    let slice = columns.slice();
    py.detach(|| {
        let mut writer = EventWriter::create(&path, format, geometry, None)?;
        writer.write(slice, &triggers)?;
        writer.finish()
    })
    .map_err(|e| errors::format("path", e))
}

/// (width, height) of a dict that [`read`] made, if it has both.
fn dict_geometry(events: &Bound<'_, PyAny>) -> PyResult<Option<(u32, u32)>> {
    let get = |k: &str| -> Option<u32> { events.get_item(k).ok()?.extract::<Option<u32>>().ok()? };
    Ok(get("width").zip(get("height")))
}

/// The four SHA3-224 digests of events (t as u64 LE, x and y as u16 LE, on as one byte),
/// the same as `evshutter inspect` prints: a dict t, x, y, on of hex strings.
#[pyfunction]
pub fn digests<'py>(py: Python<'py>, events: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyDict>> {
    let columns = EventColumns::extract(events, "events")?;
    let slice = columns.slice();
    let d = py.detach(|| {
        let mut s = StreamSummary::new();
        s.add_events(slice);
        s.digests()
    });
    let dict = PyDict::new(py);
    dict.set_item("t", d.t)?;
    dict.set_item("x", d.x)?;
    dict.set_item("y", d.y)?;
    dict.set_item("on", d.on)?;
    Ok(dict)
}

/// `evshutter inspect --json` of a file, as a JSON string (the Python wrapper parses it).
#[pyfunction]
#[pyo3(signature = (path, format=None, geometry=None))]
pub fn inspect_json(
    py: Python<'_>,
    path: PathBuf,
    format: Option<&str>,
    geometry: Option<(u32, u32)>,
) -> PyResult<String> {
    let options = open_options(format, geometry)?;
    let report = py
        .detach(|| evshutter::acquire::inspect::inspect_file(&path, &options, None))
        .map_err(|e| errors::format("path", e))?;
    Ok(report.to_json().to_string())
}
