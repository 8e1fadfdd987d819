//! Every correction method against ground truth on a simulated sequence: what `evshutter eval`
//! and `evshutter demo` print.
//!
//! Each case is an input (the sharp RS images, or the blurry ones) and a method; each RS frame is
//! corrected to each of its ground-truth times. Scores are computed on the images as stored
//! (encoded with the sequence's transfer, clamped to [0, 1]; [`crate::correct::metrics::for_metrics`]),
//! so they compare with numbers computed on the PNG files.
use std::fmt::Write as _;
use std::time::Instant;

use evshutter_rig::events::EventBuffer;
use evshutter_rig::formats::FormatError;
use serde::Serialize;

use crate::correct::alignment::{AlignmentError, EventToFrame};
use crate::correct::metrics::{for_metrics, ImageScores, MetricError};
use crate::correct::{
    CorrectError, CorrectionInput, CorrectionStats, Corrector, EventModel, Method, Options,
};
use crate::image::FloatImage;
use crate::sim::output::SimSequence;
use crate::timing::RowTiming;

/// Why a simulated sequence could not be scored; each variant names the frame or the part of
/// the sequence at fault.
#[derive(Debug, thiserror::Error)]
pub enum EvaluateError {
    /// `[simulation]` of the manifest does not describe the event sensor (contrast, ε).
    #[error("{}: the event model of its [simulation] table", path.display())]
    Model {
        path: std::path::PathBuf,
        #[source]
        source: CorrectError,
    },
    /// The corrector refused its options.
    #[error("the correction options")]
    Options(#[source] CorrectError),
    /// Reading an image, the ground truth or the events of a frame.
    #[error(transparent)]
    Read(#[from] FormatError),
    #[error("frame {frame}: the event → frame alignment")]
    Alignment {
        frame: usize,
        #[source]
        source: AlignmentError,
    },
    #[error("frame {frame}, {case} at t_ref {t_ref_us} µs")]
    Correct {
        frame: usize,
        case: String,
        t_ref_us: i64,
        #[source]
        source: CorrectError,
    },
    #[error("frame {frame}, {case}: scoring against the ground truth")]
    Scores {
        frame: usize,
        case: String,
        #[source]
        source: MetricError,
    },
}

/// Which RS images a case corrects.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum InputKind {
    Sharp,
    Blurry,
}

impl InputKind {
    pub fn name(self) -> &'static str {
        match self {
            InputKind::Sharp => "sharp",
            InputKind::Blurry => "blurry",
        }
    }
}

/// One input and one method.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct EvalCase {
    pub input: InputKind,
    pub method: Method,
}

impl EvalCase {
    pub fn label(&self) -> String {
        format!("{} {}", self.input.name(), self.method.name())
    }
}

/// The cases `eval` runs by default: every method that applies to each input (`edi` is the
/// deblurring one; the others, the network included, assume sharp rows).
pub fn default_cases() -> Vec<EvalCase> {
    let sharp = [
        Method::None,
        Method::Integrate,
        Method::Warp,
        Method::Linear,
        Method::Net,
    ];
    let blurry = [Method::None, Method::Edi];
    sharp
        .into_iter()
        .map(|method| EvalCase {
            input: InputKind::Sharp,
            method,
        })
        .chain(blurry.into_iter().map(|method| EvalCase {
            input: InputKind::Blurry,
            method,
        }))
        .collect()
}

/// One corrected image against its ground truth.
#[derive(Clone, Debug, Serialize)]
pub struct EvalRow {
    pub frame: usize,
    pub t_ref_us: i64,
    pub case: EvalCase,
    pub scores: ImageScores,
    pub runtime_ms: f64,
    pub stats: CorrectionStats,
}

/// What a caller may keep of each corrected image (e.g. to write PNGs).
pub struct EvalImages<'a> {
    pub row: &'a EvalRow,
    pub input: &'a FloatImage,
    pub output: &'a FloatImage,
    pub truth: &'a FloatImage,
}

/// Corrects every frame of `seq` to each of its ground-truth times with every case.
pub fn evaluate(
    seq: &SimSequence,
    cases: &[EvalCase],
    options: &Options,
    mut keep: impl FnMut(EvalImages<'_>),
) -> Result<Vec<EvalRow>, EvaluateError> {
    let manifest = seq.sequence().manifest();
    let model = EventModel::from_simulation(&manifest.simulation).map_err(|source| {
        EvaluateError::Model {
            path: seq.dir().to_path_buf(),
            source,
        }
    })?;
    let transfer = seq.transfer();
    let mut corrector = Corrector::new(Options {
        denoise: options.denoise.for_stream(model.noise_free),
        ..options.clone()
    })
    .map_err(EvaluateError::Options)?;
    let mut rows = Vec::new();
    for (i, record) in seq.frames().iter().enumerate() {
        let sharp = seq.read_sharp(i)?;
        let blurry = seq.read_blurry(i)?;
        let (w, h, _) = sharp.dims();
        let alignment =
            EventToFrame::from_table(&manifest.simulation, seq.sequence().geometry(), w, h)
                .map_err(|source| EvaluateError::Alignment { frame: i, source })?;
        let gts: Vec<(i64, FloatImage)> = (0..record.gt.len())
            .map(|j| seq.read_gt(i, j))
            .collect::<Result<_, _>>()?;
        let events = frame_events(seq, &[record.sharp, record.blurry], &gts)?;
        for case in cases {
            let (image, timing) = match case.input {
                InputKind::Sharp => (&sharp, record.sharp),
                InputKind::Blurry => (&blurry, record.blurry),
            };
            for (t_ref_us, truth) in &gts {
                let input = CorrectionInput {
                    rs: image,
                    timing,
                    events: events.as_slice(),
                    t_ref_us: *t_ref_us,
                    contrast: model.contrast,
                    log_eps: model.log_eps,
                    alignment: &alignment,
                };
                let start = Instant::now();
                let corrected = corrector.correct(case.method, &input).map_err(|source| {
                    EvaluateError::Correct {
                        frame: i,
                        case: case.label(),
                        t_ref_us: *t_ref_us,
                        source,
                    }
                })?;
                let runtime_ms = start.elapsed().as_secs_f64() * 1e3;
                let scores = ImageScores::compute(
                    case.label(),
                    &for_metrics(&corrected.image, transfer),
                    &for_metrics(truth, transfer),
                    1.0,
                )
                .map_err(|source| EvaluateError::Scores {
                    frame: i,
                    case: case.label(),
                    source,
                })?;
                let row = EvalRow {
                    frame: i,
                    t_ref_us: *t_ref_us,
                    case: *case,
                    scores,
                    runtime_ms,
                    stats: corrected.stats,
                };
                keep(EvalImages {
                    row: &row,
                    input: image,
                    output: &corrected.image,
                    truth,
                });
                rows.push(row);
            }
        }
    }
    Ok(rows)
}

/// The events any of the timings' rows or ground-truth times can need.
pub fn frame_events(
    seq: &SimSequence,
    timings: &[RowTiming],
    gts: &[(i64, FloatImage)],
) -> Result<EventBuffer, FormatError> {
    let mut t0 = i64::MAX;
    let mut t1 = i64::MIN;
    for t in timings {
        let (a, b) = t.span_us();
        t0 = t0.min(a).min(t.first_row_mid_us);
        t1 = t1.max(b).max(t.last_row_mid_us());
    }
    for (t, _) in gts {
        t0 = t0.min(*t);
        t1 = t1.max(*t);
    }
    let mut events = EventBuffer::new();
    let mut triggers = Vec::new();
    seq.sequence()
        .read_window(t0, t1 + 1, &mut events, &mut triggers)?;
    Ok(events)
}

/// Mean scores and run time per case, in case order.
#[derive(Clone, Debug, Serialize)]
pub struct CaseSummary {
    pub case: EvalCase,
    pub images: usize,
    pub psnr_db: f64,
    pub ssim: f64,
    pub runtime_ms: f64,
    /// PSNR minus that of `none` on the same input.
    pub gain_db: Option<f64>,
    pub tiles_skipped: usize,
    pub tiles: usize,
}

/// Per-case means (PSNR capped at 100 dB so an exact result does not make the mean infinite).
pub fn summarise(rows: &[EvalRow], cases: &[EvalCase]) -> Vec<CaseSummary> {
    let mut out: Vec<CaseSummary> = cases
        .iter()
        .filter_map(|case| {
            let sel: Vec<&EvalRow> = rows.iter().filter(|r| r.case == *case).collect();
            if sel.is_empty() {
                return None;
            }
            let n = sel.len() as f64;
            Some(CaseSummary {
                case: *case,
                images: sel.len(),
                psnr_db: sel.iter().map(|r| r.scores.psnr_db.min(100.0)).sum::<f64>() / n,
                ssim: sel.iter().map(|r| r.scores.ssim).sum::<f64>() / n,
                runtime_ms: sel.iter().map(|r| r.runtime_ms).sum::<f64>() / n,
                gain_db: None,
                tiles_skipped: sel.iter().map(|r| r.stats.tiles_skipped).sum(),
                tiles: sel.iter().map(|r| r.stats.tiles).sum(),
            })
        })
        .collect();
    let floors: Vec<(InputKind, f64)> = out
        .iter()
        .filter(|s| s.case.method == Method::None)
        .map(|s| (s.case.input, s.psnr_db))
        .collect();
    for s in &mut out {
        s.gain_db = floors
            .iter()
            .find(|(input, _)| *input == s.case.input)
            .map(|(_, floor)| s.psnr_db - floor);
    }
    out
}

/// The summary as a text table.
pub fn summary_table(summary: &[CaseSummary]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<18} {:>6} {:>9} {:>7} {:>9} {:>11} {:>13}",
        "input method", "images", "PSNR dB", "SSIM", "gain dB", "runtime ms", "tiles skipped"
    );
    for c in summary {
        let gain = c.gain_db.map_or("-".to_string(), |g| format!("{g:+.2}"));
        let _ = writeln!(
            s,
            "{:<18} {:>6} {:>9.2} {:>7.4} {:>9} {:>11.2} {:>6}/{:<6}",
            c.case.label(),
            c.images,
            c.psnr_db,
            c.ssim,
            gain,
            c.runtime_ms,
            c.tiles_skipped,
            c.tiles
        );
    }
    s
}
