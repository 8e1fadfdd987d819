//! `evshutter eval SEQ`: every correction method against the ground truth of a simulated
//! sequence: PSNR, SSIM, run time, gain over `none`, and what skipping saved.
use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use evshutter::bench::evaluate::{
    default_cases, evaluate, summarise, summary_table, EvalCase, InputKind,
};
use evshutter::correct::{Denoise, Method, Options};
use evshutter::sim::output::SimSequence;

#[derive(Args)]
pub struct EvalArgs {
    /// A simulated sequence (`evshutter simulate`), with ground truth.
    seq: PathBuf,
    /// Only these methods (comma-separated: none, integrate, edi, warp, linear, net).
    #[arg(long, value_delimiter = ',')]
    methods: Vec<String>,
    /// Network weights for `net` (default: the built-in weights).
    #[arg(long)]
    weights: Option<PathBuf>,
    /// Tile size, px (skipping and motion estimation).
    #[arg(long, default_value_t = 32)]
    tile: usize,
    /// Correct every tile, even those with no events (to measure what skipping saves).
    #[arg(long)]
    no_skip: bool,
    /// Event denoising: auto (a background-activity filter of ±500 µs for integrate and
    /// edi, none for warp and linear), off, baf or baf:DT_US (keep an event only if a
    /// neighbouring pixel fired within ±DT_US µs).
    #[arg(long, default_value = "auto")]
    denoise: Denoise,
    /// Print one JSON object (per-image rows and the summary).
    #[arg(long)]
    json: bool,
}

pub fn run(a: EvalArgs) -> Result<()> {
    let seq = SimSequence::open(&a.seq)?;
    check_frames(&a.seq)?;
    if seq.is_empty() {
        anyhow::bail!(
            "{}: no frames (frames.csv lists none): nothing to evaluate",
            a.seq.join("frames.csv").display()
        );
    }
    let mut cases = default_cases();
    if !a.methods.is_empty() {
        let wanted: Vec<Method> = a
            .methods
            .iter()
            .map(|m| m.parse::<Method>())
            .collect::<Result<_, _>>()?;
        cases = [InputKind::Sharp, InputKind::Blurry]
            .into_iter()
            .flat_map(|input| wanted.iter().map(move |&method| EvalCase { input, method }))
            .collect();
    }
    let options = Options {
        tile: a.tile,
        skip: !a.no_skip,
        denoise: a.denoise,
        net_weights: a.weights.clone(),
        ..Options::default()
    };
    let rows = evaluate(&seq, &cases, &options, |_| {})?;
    let summary = summarise(&rows, &cases);
    if a.json {
        outln!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({"summary": summary, "images": rows}))?
        );
    } else {
        outln!(
            "{}: {} frames, {} ground-truth images each",
            a.seq.display(),
            seq.len(),
            seq.frames().first().map_or(0, |f| f.gt.len())
        );
        out!("{}", summary_table(&summary));
    }
    Ok(())
}

/// A frame the reader had to drop (file missing or not whole), or rows missing from a complete
/// `frames.csv`, is an error naming it: scores over the frames that happen to remain would be
/// silently about another set of frames.
fn check_frames(dir: &std::path::Path) -> Result<()> {
    use evshutter::rig::sequence::{RecoveryIssue, SequenceReader};
    let reader = SequenceReader::open(dir)?;
    for issue in &reader.recovery().issues {
        if matches!(
            issue,
            RecoveryIssue::FrameDropped { .. }
                | RecoveryIssue::RowsMissing {
                    file: "frames.csv",
                    ..
                }
        ) {
            anyhow::bail!("{}: {issue}", dir.display());
        }
    }
    Ok(())
}
