//! Rust errors as Python exceptions whose message names the argument: a missing file is a
//! `FileNotFoundError`, other I/O an `OSError`, bad data a `ValueError`, a wrong dtype or
//! type a `TypeError`. The message after the argument's name is the CLI's.
use std::fmt::Display;

use evshutter::rig::formats::FormatError;
use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyTypeError, PyValueError};
use pyo3::PyErr;

/// `ValueError("{arg}: {error}")`.
pub fn value(arg: &str, error: impl Display) -> PyErr {
    PyValueError::new_err(format!("{arg}: {error}"))
}

/// `TypeError("{arg}: {error}")`.
pub fn type_error(arg: &str, error: impl Display) -> PyErr {
    PyTypeError::new_err(format!("{arg}: {error}"))
}

/// A reader's or writer's error about the file given as `arg`.
pub fn format(arg: &str, error: FormatError) -> PyErr {
    let message = format!("{arg}: {error}");
    match &error {
        FormatError::Io { error: io, .. } if io.kind() == std::io::ErrorKind::NotFound => {
            PyFileNotFoundError::new_err(message)
        }
        FormatError::Io { .. } => PyOSError::new_err(message),
        _ => PyValueError::new_err(message),
    }
}

/// An error of the library's pipelines (typed or anyhow), with its whole chain of causes as
/// the CLI prints it.
pub fn chain(arg: &str, error: impl Into<anyhow::Error>) -> PyErr {
    let error = error.into();
    PyValueError::new_err(format!("{arg}: {error:#}"))
}
