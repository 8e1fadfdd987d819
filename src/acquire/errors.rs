//! What the acquisition layer's error types share.
//!
//! Each module (or folder) of [`crate::acquire`] has its own error enum; an error that wraps
//! another keeps it as its `source()`, so nothing of a device's or a file's message is lost.
//! Two things are common to them:
//!
//! - [`Origin`]: the file a checked value came from, where the check knows it — the same
//!   validation runs on a file just read (named) and on values built in memory (unnamed);
//! - [`chain`]: an error and its sources on one line, as the CLI prints them, for the places
//!   that keep an error as text (skipped frames, a calibration step that failed, a doctor
//!   check).
use std::fmt;
use std::path::{Path, PathBuf};

/// The file an error is about, where known; shown as a `PATH: ` prefix (nothing when unknown).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Origin(pub Option<PathBuf>);

impl Origin {
    /// The file `path`.
    pub fn file(path: &Path) -> Self {
        Self(Some(path.to_path_buf()))
    }

    /// No file: the values were built in memory.
    pub fn none() -> Self {
        Self(None)
    }
}

impl fmt::Display for Origin {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.0 {
            Some(p) => write!(f, "{}: ", p.display()),
            None => Ok(()),
        }
    }
}

/// `error` and every `source()` below it, joined by `": "` (as the CLI prints an error
/// with `{:#}`).
pub fn chain(error: &(dyn std::error::Error + 'static)) -> String {
    let mut s = error.to_string();
    let mut next = error.source();
    while let Some(e) = next {
        s.push_str(": ");
        s.push_str(&e.to_string());
        next = e.source();
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, thiserror::Error)]
    #[error("{at}opening the camera")]
    struct Outer {
        at: Origin,
        #[source]
        source: std::io::Error,
    }

    #[test]
    fn the_chain_names_the_file_and_every_cause() {
        let e = Outer {
            at: Origin::file(Path::new("rig.toml")),
            source: std::io::Error::other("no such device"),
        };
        assert_eq!(chain(&e), "rig.toml: opening the camera: no such device");
        let e = Outer {
            at: Origin::none(),
            source: std::io::Error::other("gone"),
        };
        assert_eq!(chain(&e), "opening the camera: gone");
    }
}
