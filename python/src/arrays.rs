//! Event columns between numpy and Rust. Arrays coming in are borrowed without a copy when
//! they are C-contiguous with the exact dtype; arrays going out take over the Rust vectors
//! (no copy either). Every check names the argument and the column.
use evshutter::rig::events::{EventBuffer, EventSlice};
use evshutter::rig::{Geometry, TriggerEvent};
use numpy::{PyArray1, PyReadonlyArray1, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyDictMethods};

use crate::errors;

/// Borrowed event columns of a Python dict `{"t": int64, "x": uint16, "y": uint16, "on": bool}`.
pub struct EventColumns<'py> {
    t: PyReadonlyArray1<'py, i64>,
    x: PyReadonlyArray1<'py, u16>,
    y: PyReadonlyArray1<'py, u16>,
    on: PyReadonlyArray1<'py, bool>,
}

/// One column of `dict[key]` with dtype `T`, or a TypeError naming `arg['key']`.
fn column<'py, T: numpy::Element>(
    dict: &Bound<'py, PyDict>,
    arg: &str,
    key: &str,
    dtype: &str,
) -> PyResult<PyReadonlyArray1<'py, T>> {
    let name = format!("{arg}['{key}']");
    let value = dict.get_item(key)?.ok_or_else(|| {
        errors::value(
            arg,
            format!("no '{key}' column (expected keys t, x, y, on)"),
        )
    })?;
    if let Ok(array) = value.extract::<PyReadonlyArray1<'py, T>>() {
        if array.is_contiguous() {
            return Ok(array);
        }
        return Err(errors::value(
            &name,
            "not contiguous: pass numpy.ascontiguousarray(...)",
        ));
    }
    let got = value
        .getattr("dtype")
        .map(|d| d.to_string())
        .unwrap_or_else(|_| value.get_type().to_string());
    let shape = value
        .getattr("shape")
        .map(|s| format!(" of shape {s}"))
        .unwrap_or_default();
    Err(errors::type_error(
        &name,
        format!("expected a one-dimensional numpy array of {dtype}, got {got}{shape} (use .astype(numpy.{dtype}))"),
    ))
}

impl<'py> EventColumns<'py> {
    /// Takes the columns of `events` and checks that they are equally long and time-sorted.
    pub fn extract(events: &Bound<'py, PyAny>, arg: &str) -> PyResult<Self> {
        let dict = events.cast::<PyDict>().map_err(|_| {
            errors::type_error(
                arg,
                format!(
                    "expected a dict of numpy arrays t, x, y, on (as evshutter.read returns), got {}",
                    events.get_type()
                ),
            )
        })?;
        let columns = Self {
            t: column(dict, arg, "t", "int64")?,
            x: column(dict, arg, "x", "uint16")?,
            y: column(dict, arg, "y", "uint16")?,
            on: column(dict, arg, "on", "bool_")?,
        };
        let n = columns.t.len();
        for (key, len) in [
            ("x", columns.x.len()),
            ("y", columns.y.len()),
            ("on", columns.on.len()),
        ] {
            if len != n {
                return Err(errors::value(
                    arg,
                    format!("'{key}' has {len} values but 't' has {n}: the columns must be equally long"),
                ));
            }
        }
        let slice = columns.slice();
        if let Some(i) = slice.first_unsorted() {
            return Err(errors::value(
                &format!("{arg}['t']"),
                format!(
                    "not sorted: t[{i}] = {} µs is before t[{}] = {} µs",
                    slice.t[i],
                    i - 1,
                    slice.t[i - 1]
                ),
            ));
        }
        Ok(columns)
    }

    /// The columns as an event slice (borrowed, no copy).
    pub fn slice(&self) -> EventSlice<'_> {
        EventSlice {
            t: self.t.as_slice().expect("checked contiguous"),
            x: self.x.as_slice().expect("checked contiguous"),
            y: self.y.as_slice().expect("checked contiguous"),
            on: self.on.as_slice().expect("checked contiguous"),
        }
    }
}

/// `events` as a dict of numpy arrays (the vectors move into numpy, no copy).
pub fn events_dict<'py>(py: Python<'py>, events: EventBuffer) -> PyResult<Bound<'py, PyDict>> {
    let dict = PyDict::new(py);
    dict.set_item("t", PyArray1::from_vec(py, events.t))?;
    dict.set_item("x", PyArray1::from_vec(py, events.x))?;
    dict.set_item("y", PyArray1::from_vec(py, events.y))?;
    dict.set_item("on", PyArray1::from_vec(py, events.on))?;
    Ok(dict)
}

/// Triggers as a dict of numpy arrays t (int64), channel (uint8), rising (bool).
pub fn triggers_dict<'py>(
    py: Python<'py>,
    triggers: &[TriggerEvent],
) -> PyResult<Bound<'py, PyDict>> {
    let dict = PyDict::new(py);
    dict.set_item(
        "t",
        PyArray1::from_vec(py, triggers.iter().map(|t| t.t).collect()),
    )?;
    dict.set_item(
        "channel",
        PyArray1::from_vec(py, triggers.iter().map(|t| t.channel).collect()),
    )?;
    dict.set_item(
        "rising",
        PyArray1::from_vec(py, triggers.iter().map(|t| t.rising).collect()),
    )?;
    Ok(dict)
}

/// Triggers from a dict like [`triggers_dict`] makes (None: no triggers).
pub fn extract_triggers(
    value: Option<&Bound<'_, PyAny>>,
    arg: &str,
) -> PyResult<Vec<TriggerEvent>> {
    let Some(value) = value.filter(|v| !v.is_none()) else {
        return Ok(Vec::new());
    };
    let dict = value.cast::<PyDict>().map_err(|_| {
        errors::type_error(arg, "expected a dict of numpy arrays t, channel, rising")
    })?;
    let t = column::<i64>(dict, arg, "t", "int64")?;
    let channel = column::<u8>(dict, arg, "channel", "uint8")?;
    let rising = column::<bool>(dict, arg, "rising", "bool_")?;
    let (t, channel, rising) = (t.as_slice()?, channel.as_slice()?, rising.as_slice()?);
    if channel.len() != t.len() || rising.len() != t.len() {
        return Err(errors::value(
            arg,
            format!(
                "'channel' has {} and 'rising' {} values but 't' has {}",
                channel.len(),
                rising.len(),
                t.len()
            ),
        ));
    }
    if let Some(i) = (1..t.len()).find(|&i| t[i] < t[i - 1]) {
        return Err(errors::value(
            &format!("{arg}['t']"),
            format!(
                "not sorted: t[{i}] = {} µs is before t[{}] = {} µs",
                t[i],
                i - 1,
                t[i - 1]
            ),
        ));
    }
    Ok((0..t.len())
        .map(|i| TriggerEvent {
            t: t[i],
            channel: channel[i],
            rising: rising[i],
        })
        .collect())
}

/// A `(width, height)` tuple, or None.
pub fn extract_geometry(value: Option<(u32, u32)>, arg: &str) -> PyResult<Option<Geometry>> {
    let Some((w, h)) = value else {
        return Ok(None);
    };
    match (u16::try_from(w), u16::try_from(h)) {
        (Ok(w), Ok(h)) if w > 0 && h > 0 => Ok(Some(Geometry::new(w, h))),
        _ => Err(errors::value(
            arg,
            format!("({w}, {h}): width and height must be 1..=65535 pixels"),
        )),
    }
}
