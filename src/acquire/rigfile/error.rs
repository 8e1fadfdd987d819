//! What is wrong with a rig description: every problem names its key.
use std::fmt;
use std::path::PathBuf;

/// One mistake: the dotted key it is about (`frame_camera.exposure_us`) and what was expected.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Problem {
    pub key: String,
    pub message: String,
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.key, self.message)
    }
}

/// Why a rig description could not be used.
#[derive(Debug, thiserror::Error)]
pub enum RigFileError {
    #[error("{}: {error}", path.display())]
    Io {
        path: PathBuf,
        /// Part of the message, deliberately not a `source()`.
        error: std::io::Error,
    },
    /// Not TOML at all; the message carries line and column.
    #[error("{}: not valid TOML: {message}", path.display())]
    Syntax { path: PathBuf, message: String },
    /// Valid TOML, but keys are missing, unknown or hold the wrong values. All problems are
    /// listed at once, so one edit fixes them all.
    #[error("{}: {}", path.display(), list(problems))]
    Invalid {
        path: PathBuf,
        problems: Vec<Problem>,
    },
}

fn list(problems: &[Problem]) -> String {
    match problems {
        [one] => one.to_string(),
        many => {
            let mut s = format!("{} problems:", many.len());
            for p in many {
                s.push_str("\n  ");
                s.push_str(&p.to_string());
            }
            s
        }
    }
}

impl RigFileError {
    /// The problems of an [`RigFileError::Invalid`] description (empty otherwise).
    pub fn problems(&self) -> &[Problem] {
        match self {
            Self::Invalid { problems, .. } => problems,
            _ => &[],
        }
    }
}
