//! [`FileIoError`]: one failed operation on a named file or folder, shared by the library's
//! error enums (`#[error(transparent)] Io(#[from] FileIoError)`), so that every such message
//! reads the same: what was being done, and to which path.

use std::path::{Path, PathBuf};

/// An I/O operation on `path` failed; the message is `{action} {path}`, the OS error its source.
#[derive(Debug, thiserror::Error)]
#[error("{action} {}", path.display())]
pub struct FileIoError {
    /// What was being done: `reading`, `writing`, `creating`, `removing`, `syncing`, …
    pub action: &'static str,
    pub path: PathBuf,
    #[source]
    pub source: std::io::Error,
}

impl FileIoError {
    /// For `map_err`: `std::fs::write(p, b).map_err(FileIoError::at("writing", p))?` (into
    /// any error enum with a `From<FileIoError>` variant).
    pub fn at(action: &'static str, path: &Path) -> impl FnOnce(std::io::Error) -> Self {
        let path = path.to_path_buf();
        move |source| FileIoError {
            action,
            path,
            source,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_the_action_and_the_path_and_keeps_the_os_error() {
        let path = Path::new("/nonexistent/evshutter-file-io-test");
        let e = std::fs::read(path)
            .map_err(FileIoError::at("reading", path))
            .unwrap_err();
        assert_eq!(e.to_string(), "reading /nonexistent/evshutter-file-io-test");
        let source = std::error::Error::source(&e).expect("the OS error is the source");
        assert!(source.to_string().contains("No such file"), "{source}");
    }
}
