//! `evshutter demo`: the main job on an embedded default. A small sequence is simulated from the
//! built-in `demo` scene (vertical bars that a rolling shutter slants under a fast pan, a
//! spinning box crossing them, noisy events), every correction method corrects it, and the RS
//! inputs, corrections, ground truth, the comparison figure (`side_by_side.png`: labelled
//! panels with an error map each) and the metrics are written.
use std::path::{Path, PathBuf};

use crate::bench::evaluate::{
    default_cases, evaluate, summarise, summary_table, EvaluateError, InputKind,
};
use crate::correct::{Denoise, Method, Options};
use crate::figure::comparison::{comparison, Cell};
use crate::figure::FigureError;
use crate::image::io::{save_png, ImageIoError};
use crate::image::{FloatImage, Transfer};
use crate::rig::formats::FormatError;
use crate::rig::sequence::{Durability, WriterOptions};
use crate::sim::builtin;
use crate::sim::events::{AdaptiveConfig, EventSimConfig};
use crate::sim::output::SimSequence;
use crate::sim::pipeline::{simulate_scene, RefPoint, SceneSimReport, SceneSimSettings};
use crate::sim::spec::BuildOptions;
use crate::sim::{Scene, SimSequenceError, SpecError};

/// Why the demo stopped; each variant names the file or the step.
#[derive(Debug, thiserror::Error)]
pub enum DemoError {
    #[error("the built-in demo scene")]
    Scene(#[source] SpecError),
    /// `OUT/sequence` holds something the demo did not write: it is not removed.
    #[error("{} exists and is not a simulated sequence: choose another --out", path.display())]
    NotASimulation { path: PathBuf },
    /// An operation on a named file or folder (`creating`, `reading`, `writing`, `removing`, …).
    #[error(transparent)]
    Io(#[from] crate::file_io::FileIoError),
    #[error("simulating the demo sequence")]
    Simulate(#[source] SimSequenceError),
    /// The caller's `simulated` callback failed (e.g. its output went away: the error stays
    /// in the chain, where the CLI finds a closed pipe).
    #[error("reporting the simulation")]
    Report(#[source] std::io::Error),
    #[error("opening the simulated sequence")]
    Open(#[source] FormatError),
    #[error(transparent)]
    Evaluate(#[from] EvaluateError),
    #[error("the comparison figure")]
    Figure(#[source] FigureError),
    #[error(transparent)]
    Image(#[from] ImageIoError),
    #[error("the metrics as JSON")]
    Json(#[source] serde_json::Error),
}

impl DemoError {
    fn io(action: &'static str, path: &Path) -> impl FnOnce(std::io::Error) -> Self {
        let at = crate::file_io::FileIoError::at(action, path);
        move |source| DemoError::Io(at(source))
    }
}

/// What the demo does.
#[derive(Clone, Debug)]
pub struct DemoConfig {
    /// Folder for the demo's files (the simulated sequence goes into OUT/sequence).
    pub out: PathBuf,
    /// Frame width (the height follows the scene's aspect).
    pub width: usize,
    pub frames: usize,
    pub seed: u64,
}

/// Readout of the simulated RS camera, µs.
pub const READOUT_US: i64 = 30_000;
/// Exposure of the blurry RS images, µs.
pub const BLURRY_EXPOSURE_US: i64 = 8_000;

/// The panels of the comparison figure, by evaluation label, with their titles (the truth
/// goes second).
const FIGURE: [(&str, &str); 7] = [
    ("sharp none", "RS input (sharp)"),
    ("sharp integrate", "integrate"),
    ("sharp warp", "warp"),
    ("sharp linear", "linear (baseline)"),
    ("sharp net", "net"),
    ("blurry none", "RS input (blurry)"),
    ("blurry edi", "edi (on the blurry input)"),
];

/// What a demo run wrote.
pub struct DemoReport {
    pub simulation: SceneSimReport,
    pub sequence: PathBuf,
    /// The metrics table (per method, mean over the frames).
    pub table: String,
    /// The comparison figure.
    pub figure: PathBuf,
    /// Frame 0 of every case, and the ground truth.
    pub images: Vec<PathBuf>,
    pub metrics: PathBuf,
}

/// The built-in demo scene at `width`.
pub fn scene(width: usize, seed: u64) -> Result<Scene, DemoError> {
    builtin::scene(
        "demo",
        &BuildOptions {
            width: Some(width),
            seed: Some(seed),
            ..BuildOptions::default()
        },
    )
    .map_err(DemoError::Scene)
}

/// A previous demo's sequence may be replaced; anything else in the way is an error.
fn clear_previous(seq: &Path) -> Result<(), DemoError> {
    if !seq.exists() {
        return Ok(());
    }
    let manifest = std::fs::read_to_string(seq.join("sequence.toml")).unwrap_or_default();
    if !manifest.contains("evshutter simulate") {
        return Err(DemoError::NotASimulation {
            path: seq.to_path_buf(),
        });
    }
    std::fs::remove_dir_all(seq).map_err(DemoError::io("removing", seq))
}

/// Simulates, corrects and writes everything; `simulated` is told when the sequence is
/// written (correction takes longer); an error it returns (it prints) ends the run.
pub fn run(
    config: &DemoConfig,
    simulated: impl FnOnce(&SceneSimReport) -> std::io::Result<()>,
) -> Result<DemoReport, DemoError> {
    let out = &config.out;
    std::fs::create_dir_all(out).map_err(DemoError::io("creating", out))?;
    let seq_dir = out.join("sequence");
    clear_previous(&seq_dir)?;
    let scene = scene(config.width, config.seed)?;
    let settings = SceneSimSettings {
        frames: config.frames,
        frame_rate_hz: 30.0,
        // 0.5 s in: the pan is at full speed.
        start_us: 500_000,
        readout_us: READOUT_US,
        blurry_exposure_us: BLURRY_EXPOSURE_US,
        t_refs: vec![RefPoint::Middle],
        events: EventSimConfig::noisy().with_seed(config.seed),
        adaptive: AdaptiveConfig::default(),
        event_sensor: None,
        scene_name: "demo".into(),
        writer: WriterOptions {
            durability: Durability::Flush,
            ..WriterOptions::default()
        },
        strobe: None,
    };
    let simulation =
        simulate_scene(&scene, &settings, &seq_dir, |_, _| {}).map_err(DemoError::Simulate)?;
    simulated(&simulation).map_err(DemoError::Report)?;

    let seq = SimSequence::open(&seq_dir).map_err(DemoError::Open)?;
    let transfer = seq.transfer();
    let cases = default_cases();
    let mut images = Vec::new();
    let mut truth: Option<FloatImage> = None;
    let mut outputs: Vec<(String, f64, FloatImage)> = Vec::new();
    let options = Options {
        denoise: Denoise::OFFLINE_DEFAULT,
        ..Options::default()
    };
    let rows = evaluate(&seq, &cases, &options, |im| {
        if im.row.frame != 0 {
            return;
        }
        let name = format!(
            "{}_{}.png",
            im.row.case.input.name(),
            im.row.case.method.name()
        );
        let path = out.join(&name);
        if save_png(&path, im.output, 8, transfer).is_ok() {
            images.push(path);
        }
        if im.row.case.method == Method::None && im.row.case.input == InputKind::Sharp {
            let path = out.join("ground_truth.png");
            if save_png(&path, im.truth, 8, transfer).is_ok() {
                images.push(path);
            }
            truth = Some(im.truth.clone());
        }
        outputs.push((
            im.row.case.label(),
            im.row.scores.psnr_db,
            im.output.clone(),
        ));
    })?;
    let summary = summarise(&rows, &cases);
    let figure = out.join("side_by_side.png");
    if let Some(truth) = &truth {
        let img = figure_of(truth, &outputs, transfer)?;
        save_png(&figure, &img, 8, Transfer::Linear)?;
    }
    let json = serde_json::json!({ "summary": summary, "images": rows });
    let metrics = out.join("metrics.json");
    let text = serde_json::to_string_pretty(&json).map_err(DemoError::Json)?;
    std::fs::write(&metrics, text).map_err(DemoError::io("writing", &metrics))?;
    Ok(DemoReport {
        simulation,
        sequence: seq_dir,
        table: summary_table(&summary),
        figure,
        images,
        metrics,
    })
}

/// The comparison figure of frame 0: the panels of [`FIGURE`] that were evaluated, with
/// their PSNR, the truth second.
fn figure_of(
    truth: &FloatImage,
    outputs: &[(String, f64, FloatImage)],
    transfer: Transfer,
) -> Result<FloatImage, DemoError> {
    let mut cells = Vec::new();
    for (i, (label, title)) in FIGURE.iter().enumerate() {
        if i == 1 {
            cells.push(Cell::Truth {
                title: "GS truth (mid-exposure)".into(),
            });
        }
        if let Some((_, psnr, img)) = outputs.iter().find(|(l, _, _)| l == label) {
            cells.push(Cell::Output {
                title: format!("{title}: {psnr:.1} dB"),
                image: img,
            });
        }
    }
    comparison(
        "Frame 0 corrected to the central row's mid-exposure; under each image its error |output − truth|",
        truth,
        &cells,
        transfer,
    )
    .map_err(DemoError::Figure)
}
