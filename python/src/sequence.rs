//! Recorded or simulated sequences: frames with their exposure windows and row timing,
//! events of a time window through the seek index, the event model.
use std::path::PathBuf;

use evshutter::acquire::sequence_setup::{self, WindowMeaning};
use evshutter::correct::frame_transfer;
use evshutter::image::io;
use evshutter::rig::events::EventBuffer;
use evshutter::rig::sequence::SequenceReader;
use evshutter::timing::RowTiming;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::arrays::{events_dict, triggers_dict};
use crate::correct::{image_to_numpy, timing_dict};
use crate::errors;

/// A sequence folder (sequence.toml, frames/, events/) opened for reading.
#[pyclass(unsendable)]
pub struct Sequence {
    reader: SequenceReader,
}

#[pymethods]
impl Sequence {
    #[new]
    fn new(path: PathBuf) -> PyResult<Self> {
        if !path.exists() {
            return Err(pyo3::exceptions::PyFileNotFoundError::new_err(format!(
                "path: {}: no such folder",
                path.display()
            )));
        }
        Ok(Self {
            reader: SequenceReader::open(&path).map_err(|e| errors::format("path", e))?,
        })
    }

    /// (width, height) of the event sensor.
    #[getter]
    fn geometry(&self) -> (u16, u16) {
        let g = self.reader.geometry();
        (g.width, g.height)
    }

    /// The sequence's EVT 3.0 event file (events/events.raw).
    #[getter]
    fn events_path(&self) -> PathBuf {
        self.reader.events_path()
    }

    /// Number of frames.
    fn __len__(&self) -> usize {
        self.reader.frames().len()
    }

    /// The frames: dicts index, frame_id, file, exposure_start_us, exposure_end_us (None
    /// without a window on the event clock).
    #[getter]
    fn frames<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let list = PyList::empty(py);
        for (i, f) in self.reader.frames().iter().enumerate() {
            let d = PyDict::new(py);
            d.set_item("index", i)?;
            d.set_item("frame_id", f.frame_id)?;
            d.set_item("file", &f.file)?;
            d.set_item("exposure_start_us", f.exposure.map(|w| w.start))?;
            d.set_item("exposure_end_us", f.exposure.map(|w| w.end))?;
            list.append(d)?;
        }
        Ok(list)
    }

    /// Frame `i` as float32 linear light (H, W[, C]), decoded with the sequence's transfer.
    fn frame<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyAny>> {
        self.check_index(i)?;
        let transfer =
            frame_transfer(self.reader.manifest()).map_err(|e| errors::value("sequence", e))?;
        let raw = self
            .reader
            .read_frame(i)
            .map_err(|e| errors::format("i", e))?;
        let image = io::from_rig_image(&raw, transfer).map_err(|e| errors::value("i", e))?;
        image_to_numpy(py, image)
    }

    /// How frame codes encode light: "linear" or "srgb".
    #[getter]
    fn transfer(&self) -> PyResult<&'static str> {
        Ok(frame_transfer(self.reader.manifest())
            .map_err(|e| errors::value("sequence", e))?
            .name())
    }

    /// Row timing of frame `i` (dict row0_us, readout_us, exposure_us, height), as
    /// `evshutter correct` derives it from the exposure window.
    fn timing<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyDict>> {
        timing_dict(py, &self.row_timing(i)?)
    }

    /// Events and triggers with t0 <= t < t1 (µs), read through the seek index.
    fn events<'py>(&self, py: Python<'py>, t0: i64, t1: i64) -> PyResult<Bound<'py, PyDict>> {
        let mut events = EventBuffer::new();
        let mut triggers = Vec::new();
        py.detach(|| self.reader.read_window(t0, t1, &mut events, &mut triggers))
            .map_err(|e| errors::format("sequence", e))?;
        let d = events_dict(py, events)?;
        d.set_item("triggers", triggers_dict(py, &triggers)?)?;
        let g = self.reader.geometry();
        d.set_item("width", g.width)?;
        d.set_item("height", g.height)?;
        Ok(d)
    }

    /// (contrast, log_eps) the sequence records (a simulated one's [simulation] table).
    fn event_model(&self) -> PyResult<(f32, f32)> {
        let (c, eps) = sequence_setup::event_model(None, None, Some(self.reader.manifest()))
            .map_err(|e| errors::chain("sequence", e))?;
        if c.pos != c.neg {
            return Err(errors::value(
                "sequence",
                format!(
                    "asymmetric thresholds (pos {}, neg {}) are not supported from Python yet",
                    c.pos, c.neg
                ),
            ));
        }
        Ok((c.pos, eps))
    }
}

impl Sequence {
    fn check_index(&self, i: usize) -> PyResult<()> {
        let n = self.reader.frames().len();
        if i >= n {
            return Err(pyo3::exceptions::PyIndexError::new_err(format!(
                "i: frame {i} of a sequence with {n} frames"
            )));
        }
        Ok(())
    }

    fn row_timing(&self, i: usize) -> PyResult<RowTiming> {
        self.check_index(i)?;
        let m = self.reader.manifest();
        let record = &self.reader.frames()[i];
        let fs = m
            .frame_sensor
            .as_ref()
            .ok_or_else(|| errors::value("sequence", "no [frame_sensor] in sequence.toml"))?;
        let readout = fs
            .readout_us
            .ok_or_else(|| errors::value("sequence", "frame_sensor.readout_us is missing"))?;
        let w = record.exposure.ok_or_else(|| {
            errors::value(
                "i",
                format!(
                    "{}: frame {i} has no exposure window on the event clock",
                    record.file
                ),
            )
        })?;
        sequence_setup::frame_timing(&w, fs.height, readout, WindowMeaning::of_sequence(m))
            .map_err(|e| errors::chain("i", e))
    }
}
