//! `evshutter eval-net`: the network against `none` and every model-free method on the
//! validation scenes (textures never used in training), with t_ref at the first, central and
//! last rows — the figures the README's accuracy table reports. Two network scores: the
//! network's own output (what training optimises) and `--method net` as users get it, with
//! tiles the events contradict reverted to the RS image (`correct::guard`).
use std::sync::Arc;

use serde::Serialize;

use super::train::data::{make_sample, TextureSet, TrefChoice};
use super::train::validation::{
    method_scores, model_free_scores, none_and_best, run_net, scene_settings, score_planes,
};
use super::{ModelError, NetCorrector};
use crate::correct::{Corrector, Method, Options};

#[derive(Clone, Debug, Serialize)]
pub struct SceneScores {
    pub t_ref: &'static str,
    pub seed: u64,
    pub none_psnr: f64,
    pub best_method: Method,
    pub best_psnr: f64,
    pub best_ssim: f64,
    pub net_psnr: f64,
    pub net_ssim: f64,
    /// `--method net`: the network with its do-no-harm guard.
    pub method_psnr: f64,
    pub method_ssim: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    pub t_ref: &'static str,
    pub scenes: usize,
    pub none_psnr: f64,
    pub best_model_free_psnr: f64,
    pub best_model_free_ssim: f64,
    pub net_psnr: f64,
    pub net_ssim: f64,
    /// Lowest `net − none` over the scenes, dB.
    pub worst_gain_over_none: f64,
    /// Scenes where the network beats the best model-free method.
    pub net_wins: usize,
    pub method_psnr: f64,
    pub method_ssim: f64,
    /// Lowest `--method net` − `none` over the scenes, dB.
    pub method_worst_gain_over_none: f64,
}

/// Scores every validation scene `0..scenes` at each t_ref choice.
pub fn evaluate_net(
    net: &Arc<NetCorrector>,
    textures: &TextureSet,
    scenes: u64,
) -> Result<(Vec<SceneScores>, Vec<Summary>), ModelError> {
    let mut corrector = Corrector::new(Options::default())?;
    corrector.set_network(net.clone());
    let mut rows = Vec::new();
    let mut summaries = Vec::new();
    for (name, choice) in [
        ("first", TrefChoice::First),
        ("middle", TrefChoice::Middle),
        ("last", TrefChoice::Last),
    ] {
        let settings = scene_settings(net.encoding(), choice);
        let mut these = Vec::new();
        for seed in 0..scenes {
            let sample = make_sample(seed, &settings, textures)?;
            let (none, best) = none_and_best(&model_free_scores(&sample)?);
            let (p, s) = score_planes(&run_net(&net.loaded().net, &sample)?, &sample)?;
            let (mp, ms) = method_scores(&mut corrector, Method::Net, &sample)?;
            these.push(SceneScores {
                t_ref: name,
                seed,
                none_psnr: none.1,
                best_method: best.0,
                best_psnr: best.1,
                best_ssim: best.2,
                net_psnr: p,
                net_ssim: s,
                method_psnr: mp,
                method_ssim: ms,
            });
        }
        let n = these.len().max(1) as f64;
        let mean = |f: &dyn Fn(&SceneScores) -> f64| these.iter().map(f).sum::<f64>() / n;
        summaries.push(Summary {
            t_ref: name,
            scenes: these.len(),
            none_psnr: mean(&|r| r.none_psnr),
            best_model_free_psnr: mean(&|r| r.best_psnr),
            best_model_free_ssim: mean(&|r| r.best_ssim),
            net_psnr: mean(&|r| r.net_psnr),
            net_ssim: mean(&|r| r.net_ssim),
            worst_gain_over_none: these
                .iter()
                .map(|r| r.net_psnr - r.none_psnr)
                .fold(f64::INFINITY, f64::min),
            net_wins: these.iter().filter(|r| r.net_psnr > r.best_psnr).count(),
            method_psnr: mean(&|r| r.method_psnr),
            method_ssim: mean(&|r| r.method_ssim),
            method_worst_gain_over_none: these
                .iter()
                .map(|r| r.method_psnr - r.none_psnr)
                .fold(f64::INFINITY, f64::min),
        });
        rows.extend(these);
    }
    Ok((rows, summaries))
}
