//! Why a correction could not run.
use crate::correct::alignment::AlignmentError;
use crate::correct::fnf::FnfError;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CorrectError {
    #[error(transparent)]
    Input(#[from] FnfError),
    /// The network could not load or run (its weights, or a tensor it could not take).
    #[error("{0}")]
    Network(String),
    #[error(transparent)]
    Alignment(#[from] AlignmentError),
    #[error("RS image is {image_width}x{image_height} but {what} says {width}x{height}")]
    SizeMismatch {
        what: &'static str,
        image_width: usize,
        image_height: usize,
        width: usize,
        height: usize,
    },
    #[error("RS image has a non-finite value {value} at ({x}, {y}) channel {c}")]
    NonFinite {
        x: usize,
        y: usize,
        c: usize,
        value: f32,
    },
    #[error(
        "contrast threshold {name} = {value}: must be positive and finite (log-intensity units)"
    )]
    BadContrast { name: &'static str, value: f32 },
    #[error("log_eps = {0}: must be finite and ≥ 0 (ε in log(I + ε) of linear intensity)")]
    BadLogEps(f32),
    #[error("missing metadata {key}: {hint}")]
    MissingMetadata { key: String, hint: &'static str },
    #[error("metadata {key} = {value}: {why}")]
    BadMetadata {
        key: String,
        value: String,
        why: String,
    },
    #[error(
        "unknown correction method {0:?} (expected one of: none, integrate, edi, warp, linear, net)"
    )]
    UnknownMethod(String),
    #[error("option {name} = {value}: {why}")]
    BadOption {
        name: &'static str,
        value: String,
        why: &'static str,
    },
    #[error("cannot estimate the contrast threshold: {0}")]
    Estimate(String),
}

impl From<crate::correct::model::ModelError> for CorrectError {
    fn from(e: crate::correct::model::ModelError) -> Self {
        match e {
            crate::correct::model::ModelError::Correct(inner) => inner,
            other => CorrectError::Network(other.to_string()),
        }
    }
}
