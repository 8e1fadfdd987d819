//! Rendering a scene: the latent image at any time, global-shutter frames, exact rolling-shutter
//! images (each row at its own time) and motion blur by temporal integration.
//!
//! Every output row is independent (its own time or time window), so rows are rendered in
//! parallel with rayon. Per row and time sample, each layer's image → texel mapping is one
//! homography; along a row it is evaluated incrementally (and with a constant footprint where
//! the motion is affine).
use evshutter_calibration::Homography;
use nalgebra::Matrix3;
use rayon::prelude::*;

use super::scene::{Object, Region, Scene};
use super::texture::{Footprint, Texture};
use super::SimError;
use crate::image::FloatImage;
use crate::timing::RowTiming;

/// Content may move at most this far between two time samples of a blurred row.
pub const BLUR_MAX_PX: f64 = 0.5;
/// The sample budget per row (spacing grows beyond it; [`RenderStats`] reports it).
pub const MAX_SAMPLES_PER_ROW: usize = 4096;

/// The pixel grid an image is rendered on. By default the scene's own; a different grid (an
/// event sensor behind a misaligned beamsplitter) maps its pixels into the scene's image with
/// `scene_from_view` — the `[simulation] event_to_frame` homography of `docs/format.md` §9,
/// row-major. Footprints and anti-aliasing follow the composed mapping, so a smaller event
/// sensor sees the scene correctly filtered.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct View {
    pub width: usize,
    pub height: usize,
    /// View pixel → scene image pixel.
    pub scene_from_view: Homography,
}

impl View {
    /// The scene's own pixel grid.
    pub fn of(scene: &Scene) -> Self {
        Self {
            width: scene.width,
            height: scene.height,
            scene_from_view: Homography::IDENTITY,
        }
    }
}

/// What a render did, for tests and benchmarks.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RenderStats {
    /// Time samples over all rows.
    pub samples: u64,
    /// The most time samples one row needed.
    pub max_samples_per_row: usize,
    /// The largest content motion between neighbouring time samples of a row, pixels.
    pub max_spacing_px: f64,
}

impl RenderStats {
    fn merge(self, o: Self) -> Self {
        Self {
            samples: self.samples + o.samples,
            max_samples_per_row: self.max_samples_per_row.max(o.max_samples_per_row),
            max_spacing_px: self.max_spacing_px.max(o.max_spacing_px),
        }
    }
}

/// The sharp global-shutter RGB frame at `t_us` (the latent image).
///
/// # Panics
/// On a scene of zero width or height (specs cannot make one).
pub fn render_gs(scene: &Scene, t_us: i64) -> FloatImage {
    let timing = RowTiming::global(scene.height as u32, t_us, 0).expect("scene height ≥ 1");
    render::<3>(scene, &View::of(scene), &timing)
        .expect("the timing is made for the scene")
        .0
}

/// The sharp luminance frame at `t_us` (linear light, one channel), for the event simulator.
///
/// # Panics
/// On a scene of zero width or height (specs cannot make one).
pub fn render_luma(scene: &Scene, t_us: i64) -> FloatImage {
    let timing = RowTiming::global(scene.height as u32, t_us, 0).expect("scene height ≥ 1");
    render::<1>(scene, &View::of(scene), &timing)
        .expect("the timing is made for the scene")
        .0
}

/// The rolling-shutter RGB image of `timing`: row `y` at `timing.row_mid_us(y)` when the
/// exposure is 0 (sharp), else the average of the latent row over `timing.row_window_us(y)`
/// (blurry). A global timing (`readout_us = 0`) gives a GS frame, blurred by its exposure.
pub fn render_rs(scene: &Scene, timing: &RowTiming) -> Result<FloatImage, SimError> {
    render::<3>(scene, &View::of(scene), timing).map(|r| r.0)
}

/// Renders `C` channels (3: linear RGB, 1: luminance) on `view` with `timing` (whose height
/// must be the view's), with statistics.
pub fn render<const C: usize>(
    scene: &Scene,
    view: &View,
    timing: &RowTiming,
) -> Result<(FloatImage, RenderStats), SimError> {
    if timing.height as usize != view.height {
        return Err(SimError::TimingHeight {
            timing: timing.height,
            image: view.height,
        });
    }
    let Some(view_from_scene) = view.scene_from_view.inverse() else {
        return Err(SimError::View("scene_from_view is singular".into()));
    };
    let mut img =
        FloatImage::zeros(view.width, view.height, C).map_err(|e| SimError::View(e.to_string()))?;
    let target = Target {
        view: *view,
        view_from_scene,
    };
    let stats = img
        .data_mut()
        .par_chunks_mut(view.width * C)
        .enumerate()
        .map_init(
            || vec![0.0f32; view.width * C],
            |scratch, (y, row)| render_row::<C>(scene, &target, timing, y, row, scratch),
        )
        .reduce(RenderStats::default, RenderStats::merge);
    Ok((img, stats))
}

struct Target {
    view: View,
    view_from_scene: Homography,
}

fn render_row<const C: usize>(
    scene: &Scene,
    target: &Target,
    timing: &RowTiming,
    y: usize,
    row: &mut [f32],
    scratch: &mut [f32],
) -> RenderStats {
    let (start, end) = timing.row_window_us(y as u32);
    if timing.exposure_us == 0 {
        let t = scene.seconds(timing.row_mid_us(y as u32));
        let p = Prepared::new(scene, target, t);
        shade_row::<C>(scene, &p, target.view.width, y, row);
        return RenderStats {
            samples: 1,
            max_samples_per_row: 1,
            max_spacing_px: 0.0,
        };
    }
    // On the scene's own grid, only this row's content matters; on another view, the whole
    // scene's (its rows do not map to scene rows).
    let region = if target.view.scene_from_view == Homography::IDENTITY {
        Region {
            x0: 0.0,
            x1: scene.width as f64 - 1.0,
            y0: y as f64,
            y1: y as f64,
        }
    } else {
        scene.full_region()
    };
    let schedule = scene.schedule_in(start, end, &region, BLUR_MAX_PX, MAX_SAMPLES_PER_ROW);
    row.fill(0.0);
    for &(t, w) in &schedule.samples {
        let p = Prepared::new(scene, target, t);
        shade_row::<C>(scene, &p, target.view.width, y, scratch);
        let w = w as f32;
        for (o, s) in row.iter_mut().zip(scratch.iter()) {
            *o += w * s;
        }
    }
    RenderStats {
        samples: schedule.samples.len() as u64,
        max_samples_per_row: schedule.samples.len(),
        max_spacing_px: schedule.spacing_px,
    }
}

/// A layer's view pixel → plane mapping at one time, normalised to `w = 1` at a reference
/// point so that `w ≤ HORIZON_W` reliably means "beyond the horizon".
struct PlaneMap {
    m: Matrix3<f64>,
    affine: bool,
}

/// Below this projective denominator a pixel sees the plane's horizon (its mean colour).
const HORIZON_W: f64 = 1e-6;

impl PlaneMap {
    fn new(h: Homography, at: (f64, f64)) -> Option<Self> {
        let h = h.oriented_at(at.0, at.1);
        let m = h.matrix();
        let w = m[(2, 0)] * at.0 + m[(2, 1)] * at.1 + m[(2, 2)];
        if w.is_nan() || w <= 0.0 || !h.is_finite() {
            return None;
        }
        let m = m / w;
        let affine = m[(2, 0)] == 0.0 && m[(2, 1)] == 0.0;
        Some(Self { m, affine })
    }

    /// Plane coordinates and footprint at view pixel `(x, y)`; `None` beyond the horizon.
    #[inline]
    fn at(&self, x: f64, y: f64) -> Option<(f64, f64, Footprint)> {
        let m = &self.m;
        let w = m[(2, 0)] * x + m[(2, 1)] * y + m[(2, 2)];
        if w.is_nan() || w <= HORIZON_W {
            return None;
        }
        let iw = 1.0 / w;
        let u = (m[(0, 0)] * x + m[(0, 1)] * y + m[(0, 2)]) * iw;
        let v = (m[(1, 0)] * x + m[(1, 1)] * y + m[(1, 2)]) * iw;
        let fp = Footprint {
            dudx: (m[(0, 0)] - u * m[(2, 0)]) * iw,
            dvdx: (m[(1, 0)] - v * m[(2, 0)]) * iw,
            dudy: (m[(0, 1)] - u * m[(2, 1)]) * iw,
            dvdy: (m[(1, 1)] - v * m[(2, 1)]) * iw,
        };
        Some((u, v, fp))
    }
}

/// An object at one time: its mapping into its local frame and the view rectangle it can
/// touch.
struct ObjectFrame<'a> {
    object: &'a Object,
    local: PlaneMap,
    /// x0, x1, y0, y1 in view pixels (inclusive), already clipped.
    bounds: Option<(usize, usize, usize, usize)>,
}

/// Everything about one time that a row needs.
struct Prepared<'a> {
    background: Option<PlaneMap>,
    objects: Vec<ObjectFrame<'a>>,
    gain: f32,
}

impl<'a> Prepared<'a> {
    fn new(scene: &'a Scene, target: &Target, t: f64) -> Self {
        let view = &target.view;
        let centre = (
            (view.width as f64 - 1.0) * 0.5,
            (view.height as f64 - 1.0) * 0.5,
        );
        let scene_from_view = view.scene_from_view;
        let background = scene
            .background_homography(t)
            .inverse()
            .and_then(|ref_from_scene| {
                let m = scene
                    .background
                    .texture_matrix()
                    .then_after(&ref_from_scene)
                    .then_after(&scene_from_view);
                PlaneMap::new(m, centre)
            });
        let objects = scene
            .objects
            .iter()
            .filter_map(|o| {
                let h = scene.object_homography(o, t);
                let view_from_local = target.view_from_scene.then_after(&h);
                let local = view_from_local.inverse()?;
                // Orient at the object's centre where it is visible, else at the view centre.
                let at = view_from_local.apply_in_front(0.0, 0.0).unwrap_or(centre);
                let local = PlaneMap::new(local, at)?;
                let bounds = object_bounds(o, &view_from_local, view.width, view.height);
                if bounds == Some(None) {
                    return None;
                }
                Some(ObjectFrame {
                    object: o,
                    local,
                    bounds: bounds.flatten(),
                })
            })
            .collect();
        Self {
            background,
            objects,
            gain: scene.illumination.gain(t) as f32,
        }
    }
}

/// `None`: the object may touch any pixel (a full plane, or corners behind the camera);
/// `Some(None)`: it touches none; `Some(Some(rect))`: only pixels in `rect`.
#[allow(clippy::option_option)]
fn object_bounds(
    o: &Object,
    view_from_local: &Homography,
    width: usize,
    height: usize,
) -> Option<Option<(usize, usize, usize, usize)>> {
    let (a, b) = o.shape.half_extent()?;
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for (lx, ly) in [(-a, -b), (a, -b), (-a, b), (a, b)] {
        let (x, y) = view_from_local.apply_in_front(lx, ly)?;
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    // One pixel of anti-aliased edge on every side, and one for rounding.
    let (x0, x1, y0, y1) = (x0 - 2.0, x1 + 2.0, y0 - 2.0, y1 + 2.0);
    let (wm, hm) = (width as f64 - 1.0, height as f64 - 1.0);
    if !(x1 >= 0.0 && y1 >= 0.0 && x0 <= wm && y0 <= hm) {
        return Some(None);
    }
    Some(Some((
        x0.max(0.0).floor() as usize,
        x1.min(wm).ceil() as usize,
        y0.max(0.0).floor() as usize,
        y1.min(hm).ceil() as usize,
    )))
}

/// The latent row `y` at one time into `out` (`width·C` samples).
fn shade_row<const C: usize>(
    scene: &Scene,
    p: &Prepared<'_>,
    width: usize,
    y: usize,
    out: &mut [f32],
) {
    let yf = y as f64;
    let bg = &scene.background;
    match &p.background {
        Some(map) => shade_plane::<C>(&bg.texture, map, yf, 0, width, out),
        None => {
            let mean = bg.texture.mean::<C>();
            for px in out.chunks_exact_mut(C) {
                px.copy_from_slice(&mean);
            }
        }
    }
    for f in &p.objects {
        let (x0, x1) = match f.bounds {
            Some((x0, x1, y0, y1)) => {
                if y < y0 || y > y1 {
                    continue;
                }
                (x0, x1.min(width - 1))
            }
            None => (0, width - 1),
        };
        shade_object::<C>(f, yf, x0, x1, out);
    }
    if p.gain != 1.0 {
        for v in out.iter_mut() {
            *v *= p.gain;
        }
    }
}

/// Pixels `x0..x1` (exclusive end) of a full plane into `out`.
#[inline]
fn shade_plane<const C: usize>(
    texture: &Texture,
    map: &PlaneMap,
    y: f64,
    x0: usize,
    x1: usize,
    out: &mut [f32],
) {
    if map.affine {
        // Constant footprint; coordinates step linearly along the row.
        let m = &map.m;
        let fp = Footprint {
            dudx: m[(0, 0)],
            dvdx: m[(1, 0)],
            dudy: m[(0, 1)],
            dvdy: m[(1, 1)],
        };
        let filter = texture.filter(&fp);
        let u0 = m[(0, 1)] * y + m[(0, 2)];
        let v0 = m[(1, 1)] * y + m[(1, 2)];
        for (x, px) in out.chunks_exact_mut(C).enumerate().take(x1).skip(x0) {
            let xf = x as f64;
            px.copy_from_slice(&texture.sample_filtered::<C>(
                u0 + m[(0, 0)] * xf,
                v0 + m[(1, 0)] * xf,
                &filter,
            ));
        }
        return;
    }
    let mean = texture.mean::<C>();
    for x in x0..x1 {
        let px = match map.at(x as f64, y) {
            Some((u, v, fp)) => texture.sample::<C>(u, v, &fp),
            None => mean,
        };
        out[x * C..x * C + C].copy_from_slice(&px);
    }
}

/// Composites an object over pixels `x0..=x1` of `out`.
#[inline]
fn shade_object<const C: usize>(
    f: &ObjectFrame<'_>,
    y: f64,
    x0: usize,
    x1: usize,
    out: &mut [f32],
) {
    let layer = &f.object.layer;
    let s = layer.texels_per_px;
    let (ou, ov) = layer.texture_offset;
    for x in x0..=x1 {
        let Some((lu, lv, j)) = f.local.at(x as f64, y) else {
            continue;
        };
        let px_size = (j.dudx * j.dvdy - j.dudy * j.dvdx).abs().sqrt();
        let cover = f.object.shape.coverage(lu, lv, px_size);
        if cover <= 0.0 {
            continue;
        }
        let fp = Footprint {
            dudx: j.dudx * s,
            dvdx: j.dvdx * s,
            dudy: j.dudy * s,
            dvdy: j.dvdy * s,
        };
        let c = layer.texture.sample::<C>(lu * s + ou, lv * s + ov, &fp);
        let dst = &mut out[x * C..x * C + C];
        for k in 0..C {
            dst[k] += cover * (c[k] - dst[k]);
        }
    }
}
