//! The validation set: scenes on textures never used in training ([`super::data::
//! VALIDATION_TEXTURES`], or procedural ones from a seed range training never draws), t_ref at
//! the central row, noisy events; scored on sRGB images with the same PSNR/SSIM as
//! `evshutter eval`, beside `none` and the best model-free method of each scene (given the true
//! contrast threshold, which the network never is).
use candle_core::{Device, Tensor};

use super::data::{make_sample, Sample, SampleSettings, Split, TextureSet, TrefChoice};
use crate::correct::metrics::{for_metrics, ImageScores};
use crate::correct::model::input::Encoding;
use crate::correct::model::network::EvShutterNet;
use crate::correct::model::ModelError;
use crate::correct::{Corrector, Method, Options};
use crate::image::{FloatImage, Transfer};

/// Validation scenes (default count), their size and seeds.
pub const SCENES: u64 = 16;
pub const WIDTH: usize = 160;
pub const HEIGHT: usize = 112;

/// One validation scene with the model-free scores.
pub struct ValScene {
    pub sample: Sample,
    pub none_psnr: f64,
    pub none_ssim: f64,
    /// The best model-free method's name and scores on this scene.
    pub best: (Method, f64, f64),
}

pub fn scene_settings(encoding: Encoding, t_ref: TrefChoice) -> SampleSettings {
    SampleSettings {
        width: WIDTH,
        height: HEIGHT,
        split: Split::Validation,
        t_ref,
        encoding,
        keep_linear: true,
    }
}

/// Scores of `image` (sRGB planes, channel-major) against the sample's ground truth.
pub fn score_planes(planes: &[f32], sample: &Sample) -> Result<(f64, f64), ModelError> {
    let to_img = |p: &[f32]| -> Result<FloatImage, ModelError> {
        let n = sample.width * sample.height;
        FloatImage::from_fn(sample.width, sample.height, 3, |x, y, px| {
            for (c, v) in px.iter_mut().enumerate() {
                *v = p[c * n + y * sample.width + x].clamp(0.0, 1.0);
            }
        })
        .map_err(|e| ModelError::Input(e.to_string()))
    };
    let s = ImageScores::compute("net", &to_img(planes)?, &to_img(&sample.gt)?, 1.0)
        .map_err(|e| ModelError::Input(e.to_string()))?;
    Ok((s.psnr_db, s.ssim))
}

/// Scores of every model-free method on the sample (as `eval` computes them).
pub fn model_free_scores(sample: &Sample) -> Result<Vec<(Method, f64, f64)>, ModelError> {
    let mut corrector = Corrector::new(Options::default())?;
    [
        Method::None,
        Method::Integrate,
        Method::Warp,
        Method::Linear,
    ]
    .into_iter()
    .map(|m| {
        let (psnr, ssim) = method_scores(&mut corrector, m, sample)?;
        Ok((m, psnr, ssim))
    })
    .collect()
}

/// PSNR and SSIM (sRGB) of `method` through `corrector` on the sample's linear data.
pub fn method_scores(
    corrector: &mut Corrector,
    method: Method,
    sample: &Sample,
) -> Result<(f64, f64), ModelError> {
    let lin = sample
        .linear
        .as_ref()
        .expect("validation samples keep linear data");
    let alignment = lin.alignment()?;
    let input = lin.input(&alignment);
    let c = match corrector.correct(method, &input) {
        Ok(c) => c,
        // No events at all: every method is the RS image.
        Err(_) => corrector.correct(Method::None, &input)?,
    };
    let s = ImageScores::compute(
        method.name(),
        &for_metrics(&c.image, Transfer::Srgb),
        &for_metrics(&lin.gt, Transfer::Srgb),
        1.0,
    )
    .map_err(|e| ModelError::Input(e.to_string()))?;
    Ok((s.psnr_db, s.ssim))
}

/// `none`'s scores and the best method's (by PSNR; `none` when nothing beats it), from
/// [`model_free_scores`], whose first entry is `none`.
pub fn none_and_best(scores: &[(Method, f64, f64)]) -> ((Method, f64, f64), (Method, f64, f64)) {
    let none = scores[0];
    let best = scores
        .iter()
        .copied()
        .filter(|s| s.0 != Method::None)
        .fold(none, |a, b| if b.1 > a.1 { b } else { a });
    (none, best)
}

/// Makes the validation set and scores the model-free methods on it.
pub fn build(
    encoding: Encoding,
    textures: &TextureSet,
    scenes: u64,
) -> Result<Vec<ValScene>, ModelError> {
    (0..scenes)
        .map(|seed| {
            let sample = make_sample(
                seed,
                &scene_settings(encoding, TrefChoice::Middle),
                textures,
            )?;
            let scores = model_free_scores(&sample)?;
            let (none, best) = none_and_best(&scores);
            Ok(ValScene {
                sample,
                none_psnr: none.1,
                none_ssim: none.2,
                best,
            })
        })
        .collect()
}

/// The network's output planes on one sample.
pub fn run_net(net: &EvShutterNet, sample: &Sample) -> Result<Vec<f32>, ModelError> {
    let dev = Device::Cpu;
    let (w, h) = (sample.width, sample.height);
    let rs = Tensor::from_vec(sample.rs.clone(), (1, 3, h, w), &dev)?;
    let ev = Tensor::from_vec(
        sample.events.clone(),
        (1, net.encoding().channels(), h, w),
        &dev,
    )?;
    Ok(net
        .forward(&rs, &ev)?
        .image
        .flatten_all()?
        .to_vec1::<f32>()?)
}

/// Mean scores of the network on the set: (PSNR, SSIM, worst PSNR − none).
pub fn evaluate(net: &EvShutterNet, set: &[ValScene]) -> Result<(f64, f64, f64), ModelError> {
    let (mut p, mut s, mut worst) = (0.0, 0.0, f64::INFINITY);
    for v in set {
        let (psnr, ssim) = score_planes(&run_net(net, &v.sample)?, &v.sample)?;
        p += psnr;
        s += ssim;
        worst = worst.min(psnr - v.none_psnr);
    }
    let n = set.len().max(1) as f64;
    Ok((p / n, s / n, worst))
}
