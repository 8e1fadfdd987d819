//! The error of every file-level reader and writer: it always names the file, and where the
//! problem is in the bytes, the offset, the field and the value.
use std::path::{Path, PathBuf};

use super::common::EncodeError;

#[derive(Debug, thiserror::Error)]
pub enum FormatError {
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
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
    #[error("{}: {source}", path.display())]
    Encode { path: PathBuf, source: EncodeError },
}

impl FormatError {
    pub fn io(path: &Path, source: std::io::Error) -> Self {
        Self::Io {
            path: path.to_path_buf(),
            source,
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

    pub fn encode(path: &Path, source: EncodeError) -> Self {
        Self::Encode {
            path: path.to_path_buf(),
            source,
        }
    }
}
