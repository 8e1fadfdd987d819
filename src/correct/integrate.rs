//! `integrate`: per-pixel brightness integration of the FnF events,
//! `log(I_gs + ε) = log(I_rs + ε) − Δ`, `Δ = C+·(ON) − C−·(OFF)` summed over the pixel's FnF
//! window (original polarities, signed by the flip).
//!
//! Exact under the event model wherever the pixel sees the same scene point's brightness
//! changes — static camera, moving objects, illumination changes, occlusions alike — up to the
//! threshold quantisation (each pixel's error is below one threshold). It cannot move
//! structure that makes no events (textureless motion) and accumulates noise events.
use super::accumulate::{PassReport, Workspace, SCALE};
use super::photometric::{apply_all, apply_listed};
use super::shrink;
use super::tiles::Tiling;
use super::{Correction, CorrectionInput, CorrectionStats, DeblurStats, Method, Options};
use crate::correct::fnf::FnfFrame;
use crate::image::FloatImage;

/// The default [`super::Options::min_tile_events`]: a tile with fewer FnF events than this keeps the RS image (`integrate`, and `edi` also
/// counting its exposure events). Why: every event changes its pixel by a whole contrast
/// threshold, so a stray noise event is a visible blotch. Shot noise of 5 Hz leaves about
/// 0.0075 events per pixel in an FnF window of a 6 ms readout and the background-activity
/// filter keeps 4 % of them: 0.3 per 32×32 tile, which reaches 8 with a probability of
/// about 1e-9; an edge that crosses a tile and moves by one pixel fires ≥ 32.
/// Measured on the `static-mostly` benchmark scene (a small disc over a still background,
/// noisy events): `integrate` went from −2.43 dB under `none` to +0.78 dB.
pub const MIN_TILE_EVENTS: u32 = 8;

/// `integrate`, or `edi` (`method`): one pass over the FnF events (for `edi` with the exposure
/// integrals, where [`super::edi::deblurs`]) into the workspace, then the corrected image.
pub(crate) fn correct(
    ws: &mut Workspace,
    input: &CorrectionInput<'_>,
    frame: &FnfFrame<'_>,
    options: &Options,
    image: FloatImage,
    method: Method,
) -> Correction {
    let deblur = method == Method::Edi && super::edi::deblurs(input);
    let (w, h, _) = input.rs.dims();
    ws.prepare(w, h, options.tile, deblur);
    let report = ws.accumulate(frame, input.contrast, deblur);
    render(ws, input, image, frame.t_ref_us(), options, &report, method)
}

/// The corrected image from the workspace's sums (and, for `edi`, its exposure integrals);
/// `image` is a copy of the RS image.
pub(crate) fn render(
    ws: &Workspace,
    input: &CorrectionInput<'_>,
    mut image: FloatImage,
    t_ref_us: i64,
    options: &Options,
    report: &PassReport,
    method: Method,
) -> Correction {
    let tiling = ws.tiling.expect("prepared");
    let contrast = input.contrast;
    let eps = input.log_eps;
    let exposure = input.timing.exposure_us;
    let deblur = method == Method::Edi && exposure > 0;
    let evidence = |t: usize| ws.fnf_tiles[t] + if deblur { ws.edi_tiles[t] } else { 0 };
    let weak: Vec<bool> = (0..tiling.count())
        .map(|t| (1..options.min_tile_events).contains(&evidence(t)))
        .collect();
    let width = tiling.width;
    let tile_of = |i: usize| tiling.of(i % width, i / width);
    let trusted = |i: usize| !weak[tile_of(i)];
    let single_factor = single_event_factors(ws, &tiling);
    let delta = |i: usize| {
        let d = ws.delta(i, contrast);
        if options.shrink_single_events && is_single(ws.sums[i]) {
            d * single_factor[tile_of(i)]
        } else {
            d
        }
    };
    let changed = match (deblur, options.skip) {
        (true, true) => apply_listed(&mut image, &ws.band_rows, &ws.touched, eps, |i| {
            gain_if(trusted(i), || {
                (-delta(i)).exp() / ws.edi[i].blur_factor(exposure)
            })
        }),
        (true, false) => apply_all(&mut image, eps, |i| {
            gain_if(trusted(i), || {
                (-delta(i)).exp() / ws.edi[i].blur_factor(exposure)
            })
        }),
        (false, true) => apply_listed(&mut image, &ws.band_rows, &ws.touched, eps, |i| {
            gain_if(trusted(i), || (-delta(i)).exp())
        }),
        (false, false) => apply_all(&mut image, eps, |i| {
            gain_if(trusted(i), || (-delta(i)).exp())
        }),
    };
    let weak_tiles = weak.iter().filter(|&&w| w).count();
    let active = (0..tiling.count())
        .filter(|&t| evidence(t) > 0 && !weak[t])
        .count();
    let skipped = if options.skip {
        tiling.count() - active - weak_tiles
    } else {
        0
    };
    let deblur_stats = (method == Method::Edi).then(|| {
        let deblurred = ws.edi_tiles.iter().filter(|&&n| n > 0).count();
        DeblurStats {
            decision: if exposure == 0 {
                "sharp input (zero exposure)"
            } else if report.exposure == 0 {
                "no events in any exposure window"
            } else {
                "ran where events fall in the exposure"
            },
            tiles_deblurred: if deblur { deblurred } else { 0 },
            tiles_sharp: tiling.count() - if deblur { deblurred } else { 0 },
        }
    });
    Correction {
        image,
        stats: CorrectionStats {
            method: Some(method),
            t_ref_us,
            events_in_span: report.pass.in_span,
            events_fnf: report.fnf,
            events_flipped: report.flipped,
            events_exposure: report.exposure,
            events_outside_frame: report.pass.outside_frame,
            tiles: tiling.count(),
            tiles_active: active,
            tiles_skipped: skipped,
            tiles_weak_evidence: weak_tiles,
            deblur: deblur_stats,
            motion: None,
            denoise: None,
            net: None,
            pixels_changed: changed,
            incremental: false,
        },
    }
}

/// The pixel's gain where its tile's evidence is trusted, 1 (unchanged) where it is not.
#[inline(always)]
fn gain_if(trusted: bool, gain: impl FnOnce() -> f32) -> f32 {
    if trusted {
        gain()
    } else {
        1.0
    }
}

/// Whether pixel sums `[on, off]` hold one event (bilinear shares of one event included).
#[inline(always)]
fn is_single([on, off]: [i32; 2]) -> bool {
    let n = on.abs() + off.abs();
    n > 0 && 2 * n < 3 * SCALE
}

/// Per tile, the share of C a one-event pixel applies ([`shrink`]).
fn single_event_factors(ws: &Workspace, tiling: &Tiling) -> Vec<f32> {
    let mut counts = vec![[0u32; 2]; tiling.count()];
    for &i in ws.touched.iter().flatten() {
        let i = i as usize;
        let [on, off] = ws.sums[i];
        if on == 0 && off == 0 {
            continue;
        }
        let t = tiling.of(i % tiling.width, i / tiling.width);
        counts[t][usize::from(!is_single([on, off]))] += 1;
    }
    counts
        .iter()
        .map(|&[single, multiple]| shrink::single_event_factor(single, multiple))
        .collect()
}
