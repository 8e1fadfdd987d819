//! The native part of the Python package `evshutter` (`evshutter._evshutter`); the package's
//! `__init__.py` re-exports it. Every function checks its arguments and raises a Python
//! exception naming the bad one; the heavy work runs without the GIL.
//!
//! All of it is behind the `python` feature (pyo3, numpy): the workspace's own builds
//! (`cargo test --workspace`, clippy) compile this crate empty and need no Python.
#![cfg(feature = "python")]
mod arrays;
mod correct;
mod errors;
mod files;
mod representation;
mod sequence;
mod simulate;

use pyo3::prelude::*;

/// Every Rust allocation of the extension (event columns handed to numpy included: numpy frees
/// them through this allocator when the array goes).
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

#[pymodule]
fn _evshutter(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(files::read, m)?)?;
    m.add_function(wrap_pyfunction!(files::windows, m)?)?;
    m.add_function(wrap_pyfunction!(files::write, m)?)?;
    m.add_function(wrap_pyfunction!(files::digests, m)?)?;
    m.add_function(wrap_pyfunction!(files::inspect_json, m)?)?;
    m.add_function(wrap_pyfunction!(correct::correct, m)?)?;
    m.add_function(wrap_pyfunction!(correct::load_image, m)?)?;
    m.add_function(wrap_pyfunction!(correct::save_png, m)?)?;
    m.add_function(wrap_pyfunction!(simulate::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(simulate::simulate_frames, m)?)?;
    m.add_function(wrap_pyfunction!(representation::fnf, m)?)?;
    m.add_function(wrap_pyfunction!(representation::voxel_grid, m)?)?;
    m.add_class::<sequence::Sequence>()?;
    m.add_class::<files::Windows>()?;
    m.add("HDF5", cfg!(feature = "hdf5"))?;
    Ok(())
}
