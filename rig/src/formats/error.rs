//! The error of every file-level reader and writer: it always names the file, and where the
//! problem is in the bytes, the offset, the field and the value.
//!
//! Each message is complete in itself (the underlying I/O or encoding error is part of it), so
//! the wrapped errors are fields, not `source()`s: a printed error chain would repeat them.
use std::path::{Path, PathBuf};

use super::common::EncodeError;

#[derive(Debug, thiserror::Error)]
pub enum FormatError {
    #[error("{}: {error}", path.display())]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    /// A field holds a value that cannot be right (bad header, bad record, bad number).
    #[error("{}: byte {offset}: {field} = {value:?}: {reason}", path.display())]
    Invalid {
        path: PathBuf,
        offset: u64,
        field: String,
        value: String,
        reason: String,
    },
    /// The file as a whole cannot be used as asked (unknown format, missing geometry, …).
    #[error("{}: {message}", path.display())]
    Unusable { path: PathBuf, message: String },
    #[error("{}: {error}", path.display())]
    Encode { path: PathBuf, error: EncodeError },
}

impl FormatError {
    pub fn io(path: &Path, error: std::io::Error) -> Self {
        Self::Io {
            path: path.to_path_buf(),
            error,
        }
    }

    pub fn invalid(
        path: &Path,
        offset: u64,
        field: impl Into<String>,
        value: impl ToString,
        reason: impl Into<String>,
    ) -> Self {
        Self::Invalid {
            path: path.to_path_buf(),
            offset,
            field: field.into(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }

    pub fn unusable(path: &Path, message: impl Into<String>) -> Self {
        Self::Unusable {
            path: path.to_path_buf(),
            message: message.into(),
        }
    }

    pub fn encode(path: &Path, error: EncodeError) -> Self {
        Self::Encode {
            path: path.to_path_buf(),
            error,
        }
    }
}

/// Checks (in tests) that `error` is [`FormatError::Invalid`], names `path` and has the field and
/// value wanted; returns its offset.
#[cfg(test)]
pub(crate) fn assert_invalid(
    error: &FormatError,
    path: &Path,
    want_field: &str,
    want_value: &str,
) -> u64 {
    let message = error.to_string();
    assert!(message.contains(&path.display().to_string()), "{message}");
    match error {
        FormatError::Invalid {
            field,
            value,
            offset,
            ..
        } => {
            assert_eq!(field, want_field, "{message}");
            assert_eq!(value, want_value, "{message}");
            *offset
        }
        other => panic!("expected an Invalid error, got {other:?}"),
    }
}
