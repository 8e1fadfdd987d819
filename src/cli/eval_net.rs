//! `evshutter eval-net`: the network against the model-free methods on held-out scenes.
use std::path::PathBuf;
use std::sync::Arc;

use anyhow::Result;
use clap::Args;
use evshutter::correct::model::evaluate::evaluate_net;
use evshutter::correct::model::train::data::TextureSet;
use evshutter::correct::model::train::default_textures;
use evshutter::correct::model::weights::load_file;
use evshutter::correct::model::NetCorrector;

#[derive(Args)]
pub struct EvalNetArgs {
    /// Weights file (default: the built-in weights).
    #[arg(long)]
    weights: Option<PathBuf>,
    /// Validation scenes per t_ref (seeds 0..N).
    #[arg(long, default_value_t = 16)]
    scenes: u64,
    /// Photographs (default ../shared/data/textures when present; only its validation
    /// textures are used).
    #[arg(long)]
    textures: Option<PathBuf>,
    /// Procedural textures only (what the regression test scores, with or without the shared
    /// data).
    #[arg(long)]
    no_photos: bool,
    /// Print every scene.
    #[arg(long)]
    per_scene: bool,
    #[arg(long)]
    json: bool,
}

pub fn run(a: EvalNetArgs) -> Result<()> {
    let net = match &a.weights {
        Some(p) => Arc::new(NetCorrector::new(load_file(p)?)),
        None => NetCorrector::builtin()?,
    };
    let dir = if a.no_photos {
        None
    } else {
        a.textures.or_else(default_textures)
    };
    let textures = TextureSet::from_dir(dir.as_deref())?;
    let (rows, summary) = evaluate_net(&net, &textures, a.scenes)?;
    if a.json {
        outln!("{}", serde_json::to_string_pretty(&(summary, rows))?);
        return Ok(());
    }
    outln!(
        "weights: {} (step {}); {} validation scenes per t_ref, noisy events, sharp RS",
        net.loaded().source,
        net.loaded()
            .metadata
            .get("step")
            .map_or("?", String::as_str),
        a.scenes
    );
    outln!(
        "t_ref   none dB  best model-free dB / SSIM  network dB / SSIM  worst − none  wins   --method net dB / SSIM  worst − none"
    );
    for s in &summary {
        outln!(
            "{:<7} {:7.2}  {:10.2} / {:.4}        {:6.2} / {:.4}     {:+7.2}      {:>2}/{:<2}  {:6.2} / {:.4}         {:+7.2}",
            s.t_ref,
            s.none_psnr,
            s.best_model_free_psnr,
            s.best_model_free_ssim,
            s.net_psnr,
            s.net_ssim,
            s.worst_gain_over_none,
            s.net_wins,
            s.scenes,
            s.method_psnr,
            s.method_ssim,
            s.method_worst_gain_over_none
        );
    }
    if a.per_scene {
        for r in &rows {
            outln!(
                "{:<7} seed {:2}: none {:6.2}, best {} {:6.2}, network {:6.2}, --method net {:6.2}",
                r.t_ref,
                r.seed,
                r.none_psnr,
                r.best_method,
                r.best_psnr,
                r.net_psnr,
                r.method_psnr
            );
        }
    }
    Ok(())
}
