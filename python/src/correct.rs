//! Correction on numpy images: `evshutter correct`'s single-image form, same code path, so
//! the result equals the CLI's to the last bit.
use evshutter::correct::alignment::EventToFrame;
use evshutter::correct::{Contrast, CorrectionInput, Corrector, Denoise, Method, Options};
use evshutter::image::FloatImage;
use evshutter::sim::pipeline::RefPoint;
use evshutter::timing::RowTiming;
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::{extract_geometry, EventColumns};
use crate::errors;

/// A float32 image (H, W) or (H, W, C) in linear light as a FloatImage (one copy).
pub fn image_from_numpy(image: &Bound<'_, PyAny>, arg: &str) -> PyResult<FloatImage> {
    let array: PyReadonlyArrayDyn<'_, f32> = image.extract().map_err(|_| {
        let got = image
            .getattr("dtype")
            .map(|d| d.to_string())
            .unwrap_or_else(|_| image.get_type().to_string());
        errors::type_error(
            arg,
            format!("expected a numpy array of float32 (linear light), got {got} (use .astype(numpy.float32))"),
        )
    })?;
    let shape = array.shape().to_vec();
    let (h, w, c) = match shape.as_slice() {
        [h, w] => (*h, *w, 1),
        [h, w, c] => (*h, *w, *c),
        _ => {
            return Err(errors::value(
                arg,
                format!("shape {shape:?}: expected (height, width) or (height, width, channels)"),
            ))
        }
    };
    let data = array.as_array().iter().copied().collect();
    FloatImage::from_vec(w, h, c, data).map_err(|e| errors::value(arg, e))
}

/// A FloatImage as a float32 numpy array (H, W) for one channel, else (H, W, C).
pub fn image_to_numpy<'py>(py: Python<'py>, image: FloatImage) -> PyResult<Bound<'py, PyAny>> {
    let (w, h, c) = image.dims();
    let flat = PyArray1::from_vec(py, image.into_vec());
    let shape: Vec<usize> = if c == 1 { vec![h, w] } else { vec![h, w, c] };
    Ok(flat.reshape(shape)?.into_any())
}

/// Row timing from a dict {row0_us, readout_us, exposure_us} (as `Sequence.timing` gives).
pub(crate) fn timing_from(timing: &Bound<'_, PyAny>, height: usize) -> PyResult<RowTiming> {
    let get = |key: &str, default: Option<i64>| -> PyResult<i64> {
        match timing.get_item(key) {
            Ok(v) => v.extract::<i64>().map_err(|_| {
                errors::type_error(
                    &format!("timing['{key}']"),
                    format!("expected an integer number of µs, got {v}"),
                )
            }),
            Err(_) => default.ok_or_else(|| {
                errors::value(
                    "timing",
                    format!("no '{key}' (expected row0_us, readout_us and optionally exposure_us)"),
                )
            }),
        }
    };
    let row0 = get("row0_us", None)?;
    let readout = get("readout_us", None)?;
    let exposure = get("exposure_us", Some(0))?;
    RowTiming::new(height as u32, row0, readout, exposure).map_err(|e| errors::value("timing", e))
}

/// One t_ref or several: "first", "middle", "last", or µs after row 0's mid-exposure.
pub(crate) fn t_refs(t_ref: &Bound<'_, PyAny>, timing: &RowTiming) -> PyResult<(Vec<i64>, bool)> {
    let one = |v: &Bound<'_, PyAny>| -> PyResult<i64> {
        let point = if let Ok(s) = v.extract::<String>() {
            s.parse::<RefPoint>()
                .map_err(|e| errors::value("t_ref", e))?
        } else if let Ok(d) = v.extract::<i64>() {
            RefPoint::Offset(d)
        } else {
            return Err(errors::type_error(
                "t_ref",
                format!("expected 'first', 'middle', 'last' or µs after row 0, got {v}"),
            ));
        };
        Ok(point.time_us(timing.first_row_mid_us, timing.readout_us, timing.height))
    };
    if let Ok(list) = t_ref.extract::<Vec<Bound<'_, PyAny>>>() {
        if !t_ref.is_instance_of::<pyo3::types::PyString>() {
            return Ok((list.iter().map(one).collect::<PyResult<_>>()?, true));
        }
    }
    Ok((vec![one(t_ref)?], false))
}

/// Corrects a rolling-shutter image to the global-shutter image at `t_ref`.
///
/// `rs`: float32 (H, W[, C]) linear light; `events`: dict t/x/y/on (as `read` gives);
/// `timing`: dict row0_us, readout_us, exposure_us; `method`: none, integrate, edi, warp,
/// linear, net; `t_ref`: first/middle/last/µs after row 0, or a list of them (then a list of
/// images comes back); `contrast`: the sensor's threshold C; `geometry`: the event sensor's
/// (width, height), default the dict's width/height, else the image's size.
#[pyfunction]
#[pyo3(signature = (rs, events, timing, method="integrate", t_ref=None, contrast=None, log_eps=None, geometry=None, tile=32, denoise="auto"))]
#[allow(clippy::too_many_arguments)]
pub fn correct<'py>(
    py: Python<'py>,
    rs: &Bound<'py, PyAny>,
    events: &Bound<'py, PyAny>,
    timing: &Bound<'py, PyAny>,
    method: &str,
    t_ref: Option<&Bound<'py, PyAny>>,
    contrast: Option<f32>,
    log_eps: Option<f32>,
    geometry: Option<(u32, u32)>,
    tile: usize,
    denoise: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let image = image_from_numpy(rs, "rs")?;
    let columns = EventColumns::extract(events, "events")?;
    let (w, h, _) = image.dims();
    let timing = timing_from(timing, h)?;
    let method: Method = method.parse().map_err(|e| errors::value("method", e))?;
    let denoise: Denoise = denoise.parse().map_err(|e| errors::value("denoise", e))?;
    let contrast = contrast.ok_or_else(|| {
        errors::value("contrast", "the contrast threshold is unknown: give contrast=C (Sequence.event_model() has a simulated sequence's)")
    })?;
    let middle = pyo3::types::PyString::new(py, "middle").into_any();
    let (refs, many) = t_refs(t_ref.unwrap_or(&middle), &timing)?;
    let geometry = match extract_geometry(geometry, "geometry")? {
        Some(g) => g,
        None => {
            let get = |k: &str| events.get_item(k).ok()?.extract::<Option<u32>>().ok()?;
            let from_dict = extract_geometry(
                get("width").zip(get("height")),
                "events['width'], events['height']",
            )?;
            from_dict.unwrap_or(extract_geometry(Some((w as u32, h as u32)), "rs")?.expect("given"))
        }
    };
    let align = EventToFrame::identity(geometry, w, h).map_err(|e| errors::value("geometry", e))?;
    let mut corrector = Corrector::new(Options {
        tile,
        denoise,
        ..Options::default()
    })
    .map_err(|e| errors::value("tile", e))?;
    let slice = columns.slice();
    let outputs = py
        .detach(|| {
            let input = CorrectionInput {
                rs: &image,
                timing,
                events: slice,
                t_ref_us: refs[0],
                contrast: Contrast::symmetric(contrast),
                log_eps: log_eps.unwrap_or(1e-3),
                alignment: &align,
            };
            corrector.sweep(method, &input, &refs)
        })
        .map_err(|e| errors::value("correct", e))?;
    let mut images = Vec::with_capacity(outputs.len());
    for c in outputs {
        images.push(image_to_numpy(py, c.image)?);
    }
    if many {
        Ok(pyo3::types::PyList::new(py, images)?.into_any())
    } else {
        Ok(images.pop().expect("one t_ref gives one image"))
    }
}

/// Reads a PNG/JPEG/EXR as float32 linear light; `transfer` says how PNG/JPEG codes encode
/// light (linear or srgb).
#[pyfunction]
#[pyo3(signature = (path, transfer="srgb"))]
pub fn load_image<'py>(
    py: Python<'py>,
    path: std::path::PathBuf,
    transfer: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let transfer = transfer.parse().map_err(|e| errors::value("transfer", e))?;
    if !path.exists() {
        return Err(pyo3::exceptions::PyFileNotFoundError::new_err(format!(
            "path: {}: no such file",
            path.display()
        )));
    }
    let image = py
        .detach(|| evshutter::image::io::load(&path, transfer))
        .map_err(|e| errors::value("path", e))?;
    image_to_numpy(py, image)
}

/// Writes a float32 linear image as an 8- or 16-bit PNG encoded with `transfer` (as
/// `evshutter correct` writes its output).
#[pyfunction]
#[pyo3(signature = (path, image, transfer="srgb", bits=16))]
pub fn save_png(
    py: Python<'_>,
    path: std::path::PathBuf,
    image: &Bound<'_, PyAny>,
    transfer: &str,
    bits: u8,
) -> PyResult<()> {
    let transfer = transfer.parse().map_err(|e| errors::value("transfer", e))?;
    if bits != 8 && bits != 16 {
        return Err(errors::value("bits", format!("{bits}: expected 8 or 16")));
    }
    let image = image_from_numpy(image, "image")?;
    py.detach(|| evshutter::image::io::save_png(&path, &image, bits, transfer))
        .map_err(|e| errors::value("path", e))
}

/// The timing dict of a RowTiming.
pub fn timing_dict<'py>(py: Python<'py>, t: &RowTiming) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("row0_us", t.first_row_mid_us)?;
    d.set_item("readout_us", t.readout_us)?;
    d.set_item("exposure_us", t.exposure_us)?;
    d.set_item("height", t.height)?;
    Ok(d)
}
