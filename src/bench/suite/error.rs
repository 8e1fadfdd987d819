//! Why `evshutter bench` stopped: the scene, setting or file at fault, with the error of the
//! layer below (scene spec, simulation, sequence files, correction, metrics, plot) as the
//! `source()`.
use std::path::PathBuf;

use evshutter_rig::formats::FormatError;

use crate::correct::alignment::AlignmentError;
use crate::correct::metrics::MetricError;
use crate::correct::CorrectError;
use crate::figure::FigureError;
use crate::sim::{SimSequenceError, SpecError};

#[derive(Debug, thiserror::Error)]
pub enum SuiteError {
    #[error("benchmark scene {name}")]
    Scene {
        name: String,
        #[source]
        source: SpecError,
    },
    /// A scene name that is not one of the benchmark's (`have` lists them).
    #[error("scene {name:?}: not a benchmark scene (have {})", have.join(", "))]
    UnknownScene { name: String, have: Vec<String> },
    #[error("event sensor {name:?}: expected noisy or clean")]
    UnknownEvents { name: String },
    /// `seeds` is empty: the noisy sensor would have nothing to run with.
    #[error("seeds: the list is empty (give at least one seed of the noisy sensor)")]
    NoSeeds,
    /// A seed given twice: its two sequences would share one folder.
    #[error("seed {seed} is given twice (each seed is a sequence of its own)")]
    DuplicateSeed { seed: u64 },
    /// [`super::simulate_sensors`] was given a folder count that does not match its recordings.
    #[error("scene {name}: {recordings} recordings but {folders} sequence folders (one each)")]
    FoldersPerRecording {
        name: String,
        recordings: usize,
        folders: usize,
    },
    #[error("simulating scene {name}")]
    Simulate {
        name: String,
        #[source]
        source: SimSequenceError,
    },
    #[error("{}: the sequence has no frame", path.display())]
    NoFrame { path: PathBuf },
    /// Opening a simulated sequence, reading a frame's images, ground truth or events (the
    /// error names the file).
    #[error(transparent)]
    Read(#[from] FormatError),
    #[error(transparent)]
    Alignment(#[from] AlignmentError),
    /// `[simulation]` of a benchmark sequence does not describe its event sensor.
    #[error("{}: the event model of its [simulation] table", path.display())]
    Model {
        path: PathBuf,
        #[source]
        source: CorrectError,
    },
    #[error("correcting with {setting}")]
    Correct {
        setting: String,
        #[source]
        source: CorrectError,
    },
    #[error("scoring {setting}")]
    Scores {
        setting: String,
        #[source]
        source: MetricError,
    },
    #[error("the run-time plot")]
    Plot(#[source] FigureError),
    #[error("the summary as JSON")]
    Json(#[source] serde_json::Error),
    /// An operation on a named file or folder (`creating`, `reading`, `writing`, `removing`, …).
    #[error(transparent)]
    Io(#[from] crate::file_io::FileIoError),
    /// Writing the plot (the error names the file).
    #[error(transparent)]
    Image(#[from] crate::image::io::ImageIoError),
}

impl SuiteError {
    /// The corrector's error for setting `s` (method and what differs from its defaults).
    pub(super) fn correct(s: &super::Setting, source: CorrectError) -> Self {
        Self::Correct {
            setting: format!("{} {}", s.method, s.label()),
            source,
        }
    }
}
