//! Filter and Flip and the voxel grid on numpy events: what a PyTorch model of the paper
//! takes as input, computed by the same code as the correction methods use.
use evshutter::correct::alignment::EventToFrame;
use evshutter::correct::fnf::{FnfEvents, FnfFrame, Side};
use evshutter::correct::representation::{
    voxel_grid as grid, Spatial, TimeWindow, ValueNorm, VoxelOptions,
};
use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::{extract_geometry, EventColumns};
use crate::correct::{t_refs, timing_from};
use crate::errors;

/// The transformed stream of one frame (events of `frame_size` = (width, height) under
/// `timing`, flipped at `t_ref`), with the CLI's checks and messages.
fn transform(
    events: &Bound<'_, PyAny>,
    timing: &Bound<'_, PyAny>,
    frame_size: (usize, usize),
    t_ref: Option<&Bound<'_, PyAny>>,
    geometry: Option<(u32, u32)>,
) -> PyResult<FnfEvents> {
    let py = events.py();
    let (w, h) = frame_size;
    if w == 0 || h == 0 || w > u16::MAX as usize || h > u16::MAX as usize {
        return Err(errors::value(
            "frame_size",
            format!("{w}x{h}: width and height must be 1..=65535"),
        ));
    }
    let columns = EventColumns::extract(events, "events")?;
    let timing = timing_from(timing, h)?;
    let middle = pyo3::types::PyString::new(py, "middle").into_any();
    let (refs, many) = t_refs(t_ref.unwrap_or(&middle), &timing)?;
    if many {
        return Err(errors::value(
            "t_ref",
            "give one reference time here, not a list",
        ));
    }
    let geometry = match extract_geometry(geometry, "geometry")? {
        Some(g) => g,
        None => extract_geometry(Some((w as u32, h as u32)), "frame_size")?.expect("given"),
    };
    let align = EventToFrame::identity(geometry, w, h).map_err(|e| errors::value("geometry", e))?;
    let slice = columns.slice();
    let frame =
        FnfFrame::new(slice, &timing, &align, refs[0]).map_err(|e| errors::value("events", e))?;
    Ok(py.detach(|| frame.transform()))
}

/// Filter and Flip: for each row, only the events between its capture time and `t_ref`, those
/// before `t_ref` flipped in time and polarity, so that they describe the change from the GS
/// image at `t_ref` to the RS image.
///
/// `events`: dict t/x/y/on (as `read` gives); `timing`: dict row0_us, readout_us, exposure_us;
/// `frame_size`: (width, height) of the RS frame; `geometry`: the event sensor's (width,
/// height), default the frame's (identity alignment). Returns a dict: `t` (int64, flipped time
/// in [t_ref, t_ref + span]), `x`, `y` (float32 frame coordinates), `on` (bool, flipped
/// polarity), `flipped` (bool: the event was before t_ref), `span_us` (int64: its row's
/// |t_y − t_ref|), `t_ref_us`, `max_span_us`, and the counts `in_span`, `kept`, `flipped_count`,
/// `outside_frame`.
#[pyfunction]
#[pyo3(signature = (events, timing, frame_size, t_ref=None, geometry=None))]
pub fn fnf<'py>(
    py: Python<'py>,
    events: &Bound<'py, PyAny>,
    timing: &Bound<'py, PyAny>,
    frame_size: (usize, usize),
    t_ref: Option<&Bound<'py, PyAny>>,
    geometry: Option<(u32, u32)>,
) -> PyResult<Bound<'py, PyDict>> {
    let out = transform(events, timing, frame_size, t_ref, geometry)?;
    let d = PyDict::new(py);
    let flipped: Vec<bool> = out.side.iter().map(|s| *s == Side::Before).collect();
    d.set_item("t", PyArray1::from_vec(py, out.t))?;
    d.set_item("x", PyArray1::from_vec(py, out.x))?;
    d.set_item("y", PyArray1::from_vec(py, out.y))?;
    d.set_item("on", PyArray1::from_vec(py, out.on))?;
    d.set_item("flipped", PyArray1::from_vec(py, flipped))?;
    d.set_item("span_us", PyArray1::from_vec(py, out.span_us))?;
    d.set_item("t_ref_us", out.t_ref_us)?;
    d.set_item("max_span_us", out.max_span_us)?;
    d.set_item("in_span", out.counts.pass.in_span)?;
    d.set_item("outside_frame", out.counts.pass.outside_frame)?;
    d.set_item("kept", out.counts.kept)?;
    d.set_item("flipped_count", out.counts.flipped)?;
    Ok(d)
}

fn parse<T>(arg: &str, value: &str, options: &[(&str, T)]) -> PyResult<T>
where
    T: Copy,
{
    options
        .iter()
        .find(|(name, _)| *name == value)
        .map(|(_, v)| *v)
        .ok_or_else(|| {
            let names: Vec<&str> = options.iter().map(|(n, _)| *n).collect();
            errors::value(
                arg,
                format!("{value:?}: expected one of {}", names.join(", ")),
            )
        })
}

/// The voxel grid of a frame's FnF stream (Zhu et al. 2019, linear in time): a float32 array
/// (bins, height, width), bin 0 at the GS time t_ref, the last bin at the RS time.
///
/// Arguments as [`fnf`]'s, and: `bins` (≥ 1, TimeLens' 5 by default); `window`: "global" (one
/// time window for the frame: max |t_y − t_ref|), "per_row" (each row's own span, so every row
/// fills all bins) or "event_range" (first to last kept event, as E2VID); `spatial`: "nearest"
/// or "bilinear"; `norm`: "none" or "nonzero_mean_std" (E2VID's normalisation).
#[pyfunction]
#[pyo3(signature = (events, timing, frame_size, bins=5, t_ref=None, window="global", spatial="nearest", norm="none", geometry=None))]
#[allow(clippy::too_many_arguments)]
pub fn voxel_grid<'py>(
    py: Python<'py>,
    events: &Bound<'py, PyAny>,
    timing: &Bound<'py, PyAny>,
    frame_size: (usize, usize),
    bins: usize,
    t_ref: Option<&Bound<'py, PyAny>>,
    window: &str,
    spatial: &str,
    norm: &str,
    geometry: Option<(u32, u32)>,
) -> PyResult<Bound<'py, PyAny>> {
    let options = VoxelOptions {
        bins,
        window: parse(
            "window",
            window,
            &[
                ("global", TimeWindow::Global),
                ("per_row", TimeWindow::PerRow),
                ("event_range", TimeWindow::EventRange),
            ],
        )?,
        spatial: parse(
            "spatial",
            spatial,
            &[
                ("nearest", Spatial::Nearest),
                ("bilinear", Spatial::Bilinear),
            ],
        )?,
        norm: parse(
            "norm",
            norm,
            &[
                ("none", ValueNorm::None),
                ("nonzero_mean_std", ValueNorm::NonzeroMeanStd),
            ],
        )?,
    };
    if bins == 0 || bins > 1024 {
        return Err(errors::value("bins", format!("{bins}: must be 1..=1024")));
    }
    // The grid is allocated whole: refuse sizes that cannot be (rather than abort Python).
    let cells = bins * frame_size.0 * frame_size.1;
    if cells > 1 << 30 {
        return Err(errors::value(
            "frame_size",
            format!(
                "{}x{} with {bins} bins is {cells} float32 cells (at most 2^30, 4 GiB)",
                frame_size.0, frame_size.1
            ),
        ));
    }
    let events = transform(events, timing, frame_size, t_ref, geometry)?;
    let planes = py
        .detach(|| grid(&events, &options))
        .map_err(|e| errors::value("bins", e))?;
    let shape = [planes.planes, planes.height, planes.width];
    Ok(PyArray1::from_vec(py, planes.data)
        .reshape(shape)?
        .into_any())
}
