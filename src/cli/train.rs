//! `evshutter train`: trains the network on simulator scenes made on the fly, with checkpoints
//! and `--resume`; Ctrl-C stops at the next step and saves.
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use anyhow::{anyhow, Result};
use clap::Args;
use evshutter::correct::model::train::{default_textures, train, TrainConfig};
use evshutter::correct::model::Encoding;

#[derive(Args)]
pub struct TrainArgs {
    /// Output folder: checkpoint.safetensors, weights.safetensors, best.safetensors, curve.csv/png.
    #[arg(short, long)]
    out: PathBuf,
    /// Total steps of the schedule.
    #[arg(long, default_value_t = 20_000)]
    steps: u64,
    /// Continue from OUT/checkpoint.safetensors.
    #[arg(long)]
    resume: bool,
    /// Stop after this many steps in this run (resume later).
    #[arg(long)]
    max_steps_now: Option<u64>,
    /// Event input: fnf (the paper's) or linearised (the ablation).
    #[arg(long, default_value = "fnf")]
    encoding: String,
    #[arg(long, default_value_t = 4)]
    batch: usize,
    /// Crop size WIDTHxHEIGHT (multiples of 16).
    #[arg(long, default_value = "128x96")]
    crop: String,
    #[arg(long, default_value_t = 4e-4)]
    lr: f64,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Photographs for textures (default ../shared/data/textures when present).
    #[arg(long)]
    textures: Option<PathBuf>,
    /// Use procedural textures only.
    #[arg(long)]
    no_photos: bool,
    #[arg(long, default_value_t = 500)]
    validate_every: u64,
    /// Minutes between checkpoints.
    #[arg(long, default_value_t = 5.0)]
    checkpoint_minutes: f64,
}

pub fn run(a: TrainArgs) -> Result<()> {
    let encoding = Encoding::parse(&a.encoding)
        .ok_or_else(|| anyhow!("--encoding {:?}: expected fnf or linearised", a.encoding))?;
    let (w, h) = a
        .crop
        .split_once('x')
        .and_then(|(w, h)| Some((w.parse().ok()?, h.parse().ok()?)))
        .ok_or_else(|| anyhow!("--crop {:?}: expected WIDTHxHEIGHT", a.crop))?;
    if !(a.checkpoint_minutes > 0.0 && a.checkpoint_minutes.is_finite()) {
        return Err(anyhow!(
            "--checkpoint-minutes {}: must be positive",
            a.checkpoint_minutes
        ));
    }
    let mut c = TrainConfig::new(a.out);
    c.encoding = encoding;
    c.steps = a.steps;
    c.resume = a.resume;
    c.max_steps_now = a.max_steps_now;
    c.batch = a.batch;
    c.width = w;
    c.height = h;
    c.lr = a.lr;
    c.seed = a.seed;
    c.textures = if a.no_photos {
        None
    } else {
        a.textures.or_else(default_textures)
    };
    c.validate_every = a.validate_every.max(1);
    c.checkpoint_every = Duration::from_secs_f64(a.checkpoint_minutes * 60.0);
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        ctrlc::set_handler(move || stop.store(true, Ordering::Relaxed))?;
    }
    let r = train(&c, stop)?;
    outln!(
        "trained steps {}..{} in {:.1} min: loss {:.4} -> {:.4}; best validation {}",
        r.start_step,
        r.end_step,
        r.elapsed.as_secs_f64() / 60.0,
        r.first_loss,
        r.last_loss,
        r.best_val_psnr
            .map_or("not measured".to_string(), |v| format!("{v:.2} dB"))
    );
    Ok(())
}
