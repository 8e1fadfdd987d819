//! What can go wrong loading, running or training the network: each error names the file,
//! tensor or field and the value at fault.
use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// A tensor operation failed (a shape the network cannot take, out of memory).
    #[error("network: {0}")]
    Tensor(#[from] candle_core::Error),
    /// A weights file that cannot be read as this network's weights.
    #[error("{file}: {why}")]
    Weights { file: String, why: String },
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The image and the events disagree, or an input is unusable.
    #[error("network input: {0}")]
    Input(String),
    #[error(transparent)]
    Correct(#[from] crate::correct::CorrectError),
    #[error("training: {0}")]
    Training(String),
}

impl ModelError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        ModelError::Io {
            path: path.into(),
            source,
        }
    }
}
