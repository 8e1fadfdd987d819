//! Estimating the contrast thresholds from the data, for sequences whose metadata does not
//! record them (real recordings: the sensor's biases set C only roughly).
//!
//! The `warp` method needs no threshold: it moves pixels by motion that contrast maximisation
//! finds from event *positions*. Where it is right, the warped image `W` is the GS image, so
//! per pixel `log(W + ε) − log(RS + ε) = −Δ = −(C+·on − C−·off)`, with `on`/`off` the FnF sums
//! `integrate` uses. That is linear in (C+, C−): a least-squares fit over the pixels the warp
//! moved and the events touched, refitted twice without the 20 % largest residuals (occlusions,
//! warp errors at motion boundaries). When the two polarities are not both well represented
//! the fit is symmetric (C+ = C−). Threshold quantisation does not bias it: given n events the
//! expected log change is n·C, because both window ends fall at a uniformly random phase
//! between two crossings.
use super::accumulate::{Workspace, SCALE};
use super::{warp, Contrast, CorrectError, CorrectionInput, Method, Options};
use crate::image::LUMA_WEIGHTS;

/// The fitted thresholds and how much data supports them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContrastEstimate {
    pub contrast: Contrast,
    /// Pixels in the final fit.
    pub pixels: usize,
    /// Whether C+ = C− was imposed.
    pub symmetric: bool,
    /// RMS residual of the fit, log units.
    pub rms_residual: f32,
}

/// Estimates C+ and C− for `input` (its `contrast` is not used; give any valid value).
pub fn estimate_contrast(
    input: &CorrectionInput<'_>,
    options: &Options,
) -> Result<ContrastEstimate, CorrectError> {
    options.check()?;
    let copy = input.checked_copy()?;
    let frame = input.frame()?;
    let mut ws = Workspace::default();
    // No integrate fallback: it would use the contrast being estimated.
    let warped = warp::correct(
        &mut ws,
        input,
        &frame,
        options,
        Method::Warp,
        copy,
        false,
        None,
    )
    .0
    .image;
    let (w, h, ch) = input.rs.dims();
    ws.prepare(w, h, options.tile, false);
    ws.accumulate(&frame, input.contrast, false);
    let eps = input.log_eps.max(1e-6);
    let lum = |p: &[f32]| -> f32 {
        if ch == 1 {
            p[0]
        } else {
            p.iter().zip(LUMA_WEIGHTS).map(|(c, w)| c * w).sum()
        }
    };
    // Rows (u, v, target): target = C+·u + C−·v.
    let mut rows: Vec<(f32, f32, f32)> = Vec::new();
    for i in 0..w * h {
        let [on, off] = ws.sums[i];
        if on == 0 && off == 0 {
            continue;
        }
        let a = &warped.data()[i * ch..(i + 1) * ch];
        let b = &input.rs.data()[i * ch..(i + 1) * ch];
        if a == b {
            continue; // not moved by the warp: no estimate there
        }
        let target = (lum(b).max(0.0) + eps).ln() - (lum(a).max(0.0) + eps).ln();
        rows.push((
            on as f32 / SCALE as f32,
            -(off as f32) / SCALE as f32,
            target,
        ));
    }
    const MIN_PIXELS: usize = 64;
    if rows.len() < MIN_PIXELS {
        return Err(CorrectError::Estimate(format!(
            "only {} pixels both moved and saw events (need {MIN_PIXELS}): too little motion or texture",
            rows.len()
        )));
    }
    let mut fit = solve(&rows);
    for _ in 0..2 {
        let mut res: Vec<(f32, usize)> = rows
            .iter()
            .enumerate()
            .map(|(i, r)| ((fit.0 * r.0 + fit.1 * r.1 - r.2).abs(), i))
            .collect();
        res.sort_by(|a, b| a.0.total_cmp(&b.0));
        let keep = rows.len() * 4 / 5;
        let kept: Vec<(f32, f32, f32)> = res[..keep].iter().map(|&(_, i)| rows[i]).collect();
        rows = kept;
        fit = solve(&rows);
    }
    let (pos, neg, symmetric) = fit;
    let rms = (rows
        .iter()
        .map(|r| (pos * r.0 + neg * r.1 - r.2).powi(2) as f64)
        .sum::<f64>()
        / rows.len() as f64)
        .sqrt() as f32;
    let contrast = Contrast { pos, neg };
    contrast.check().map_err(|_| {
        CorrectError::Estimate(format!(
            "the fit gave C+ = {pos}, C− = {neg}: the warp did not explain the events"
        ))
    })?;
    Ok(ContrastEstimate {
        contrast,
        pixels: rows.len(),
        symmetric,
        rms_residual: rms,
    })
}

/// Least squares of `target ≈ p·u + n·v`; symmetric (p = n) when one column is weak.
fn solve(rows: &[(f32, f32, f32)]) -> (f32, f32, bool) {
    let (mut suu, mut svv, mut suv, mut sut, mut svt) = (0f64, 0f64, 0f64, 0f64, 0f64);
    for &(u, v, t) in rows {
        let (u, v, t) = (u as f64, v as f64, t as f64);
        suu += u * u;
        svv += v * v;
        suv += u * v;
        sut += u * t;
        svt += v * t;
    }
    let det = suu * svv - suv * suv;
    let weak = suu.min(svv) < 0.05 * suu.max(svv) || det <= 1e-9 * suu * svv;
    if !weak {
        let p = (sut * svv - svt * suv) / det;
        let n = (svt * suu - sut * suv) / det;
        if p > 0.0 && n > 0.0 {
            return (p as f32, n as f32, false);
        }
    }
    let s = suu + svv + 2.0 * suv;
    let c = if s > 0.0 { (sut + svt) / s } else { 0.0 };
    (c as f32, c as f32, true)
}
