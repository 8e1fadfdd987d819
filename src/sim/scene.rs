//! The scene: a textured background under camera motion, moving objects in depth order, and a
//! global illumination gain — everything needed to know the latent image at any time.
use std::sync::Arc;

use evshutter_calibration::Homography;

use super::motion::MotionPath;
use super::param::{fold, Param};
use super::shape::Shape;
use super::texture::Texture;

/// Illumination is folded into ±10 EV (×1024): an hours-long ramp stays finite.
pub const EV_LIMIT: f64 = 10.0;
/// At most this many subdivision steps per interval when bounding motion (each costs a few
/// homographies per layer); beyond it chords may undercount a fast oscillation.
pub const MAX_STEPS: usize = 4096;

/// A textured plane and how it moves.
#[derive(Clone, Debug)]
pub struct Layer {
    pub texture: Arc<Texture>,
    /// Texels per reference pixel (2 = the texture is shown at half size).
    pub texels_per_px: f64,
    /// Texel coordinates of the layer's reference origin (image centre for the background,
    /// object centre for objects).
    pub texture_offset: (f64, f64),
    pub motion: MotionPath,
}

impl Layer {
    /// A still layer showing `texture` at one texel per pixel.
    pub fn still(texture: Texture) -> Self {
        Self {
            texture: Arc::new(texture),
            texels_per_px: 1.0,
            texture_offset: (0.0, 0.0),
            motion: MotionPath::still(),
        }
    }

    /// Reference → texel coordinates.
    pub(crate) fn texture_matrix(&self) -> Homography {
        let s = self.texels_per_px;
        #[rustfmt::skip]
        let m = [
            s, 0.0, self.texture_offset.0,
            0.0, s, self.texture_offset.1,
            0.0, 0.0, 1.0,
        ];
        Homography::from_row_major(m)
    }
}

/// An independently moving object: a layer cut out by a shape, in front of the background and
/// of every object with a larger depth.
#[derive(Clone, Debug)]
pub struct Object {
    pub name: String,
    pub layer: Layer,
    /// Image position of the object's centre at the scene origin (before its motion).
    pub position: (f64, f64),
    pub shape: Shape,
    /// Nearer objects (smaller depth) occlude farther ones; equal depths keep spec order (the
    /// later one in front).
    pub depth: f64,
}

/// A global brightness change: every layer is multiplied by `2^ev(t)`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Illumination {
    /// Exposure value, folded into ±[`EV_LIMIT`].
    pub ev: Param,
}

impl Illumination {
    #[inline]
    pub fn gain(&self, t: f64) -> f64 {
        fold(self.ev.value(t), EV_LIMIT).exp2()
    }
}

/// A complete scene. Times given to it are absolute µs on the event clock; motion is evaluated
/// at `t − origin_us` seconds in f64, so any offset (2^40 µs and beyond) is exact.
#[derive(Clone, Debug)]
pub struct Scene {
    pub name: String,
    pub width: usize,
    pub height: usize,
    /// The event-clock time at which every motion parameter has its start value.
    pub origin_us: i64,
    pub background: Layer,
    /// Farthest first (the painting order); [`Scene::new`] sorts them.
    pub objects: Vec<Object>,
    pub illumination: Illumination,
}

impl Scene {
    /// A scene; objects are sorted far to near (stable, so equal depths keep their order).
    pub fn new(
        name: impl Into<String>,
        width: usize,
        height: usize,
        background: Layer,
        mut objects: Vec<Object>,
        illumination: Illumination,
    ) -> Self {
        objects.sort_by(|a, b| b.depth.total_cmp(&a.depth));
        Self {
            name: name.into(),
            width,
            height,
            origin_us: 0,
            background,
            objects,
            illumination,
        }
    }

    /// The same scene with its time origin at `origin_us`.
    pub fn with_origin(mut self, origin_us: i64) -> Self {
        self.origin_us = origin_us;
        self
    }

    /// Seconds after the origin of an absolute time (exact integer difference first).
    #[inline]
    pub fn seconds(&self, t_us: i64) -> f64 {
        (t_us as i128 - self.origin_us as i128) as f64 * 1e-6
    }

    /// The image centre, pixels (pixel centres at integers).
    pub fn centre(&self) -> (f64, f64) {
        (
            (self.width as f64 - 1.0) * 0.5,
            (self.height as f64 - 1.0) * 0.5,
        )
    }

    /// The radius that normalises the background's tilt.
    pub fn radius(&self) -> f64 {
        self.width.max(self.height) as f64 * 0.5
    }

    /// The background's reference → image homography at `t` seconds.
    pub fn background_homography(&self, t: f64) -> Homography {
        self.background
            .motion
            .camera(t, self.centre(), self.radius())
    }

    /// An object's local → image homography at `t` seconds.
    pub fn object_homography(&self, object: &Object, t: f64) -> Homography {
        let radius = object
            .shape
            .half_extent()
            .map_or(self.radius(), |(a, b)| a.max(b).max(1.0));
        object.layer.motion.object(t, object.position, radius)
    }

    /// True when nothing moves and the illumination is constant.
    pub fn is_static(&self) -> bool {
        self.background.motion.is_still()
            && self.objects.iter().all(|o| o.layer.motion.is_still())
            && self.illumination.ev.is_fixed()
    }

    /// The longest step over `[t0, t1]` s that resolves every layer's motion, and, with
    /// `illumination`, the illumination change (1/32 EV per step).
    fn max_step(&self, t0: f64, t1: f64, illumination: bool) -> f64 {
        let mut step = self.background.motion.max_step(t0, t1);
        for o in &self.objects {
            step = step.min(o.layer.motion.max_step(t0, t1));
        }
        if illumination {
            step = step.min(self.illumination.ev.max_step(t0, t1, 1.0 / 32.0));
        }
        step
    }

    fn steps(&self, t0: f64, t1: f64, illumination: bool) -> usize {
        let span = t1 - t0;
        if span.is_nan() || span <= 0.0 {
            return 1;
        }
        let step = self.max_step(t0, t1, illumination);
        if step.is_infinite() {
            return 1;
        }
        let n = (span / step).ceil();
        if n.is_finite() {
            (n as usize).clamp(1, MAX_STEPS)
        } else {
            MAX_STEPS
        }
    }

    /// The whole image as a [`Region`].
    pub fn full_region(&self) -> Region {
        Region {
            x0: 0.0,
            x1: self.width as f64 - 1.0,
            y0: 0.0,
            y1: self.height as f64 - 1.0,
        }
    }

    /// How far the content moves in the image between two times `ta`, `tb` (seconds): the
    /// largest displacement of any probe point of any visible layer. See
    /// [`Scene::chord_px_in`].
    pub fn chord_px(&self, ta: f64, tb: f64) -> f64 {
        self.chord_px_in(ta, tb, &self.full_region())
    }

    /// [`Scene::chord_px`] for the pixels of `region` only (one row, for a row's blur). For
    /// the background the probes are a 3×3 grid over the region (exact for affine motion, whose
    /// displacement is largest at a corner); for an object, its bounding box corners, edge
    /// midpoints and centre, if it is near the region at either time.
    pub fn chord_px_in(&self, ta: f64, tb: f64, region: &Region) -> f64 {
        let Region { x0, x1, y0, y1 } = *region;
        let grid = |f: &mut dyn FnMut(f64, f64)| {
            for j in 0..3 {
                for i in 0..3 {
                    f(
                        x0 + (x1 - x0) * i as f64 * 0.5,
                        y0 + (y1 - y0) * j as f64 * 0.5,
                    );
                }
            }
        };
        let mut best = 0.0f64;
        if !self.background.motion.is_still() {
            let ha = self.background_homography(ta);
            let hb = self.background_homography(tb);
            if let Some(back) = ha.inverse() {
                let step = hb.then_after(&back);
                grid(&mut |x, y| {
                    if let Some((u, v)) = step.oriented_at(x, y).apply_in_front(x, y) {
                        best = best.max((u - x).hypot(v - y));
                    }
                });
            }
        }
        for o in &self.objects {
            if o.layer.motion.is_still() {
                continue;
            }
            let ha = self.object_homography(o, ta);
            let hb = self.object_homography(o, tb);
            let mut disp = 0.0f64;
            let mut bounds = [
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY,
            ];
            let mut probe = |lx: f64, ly: f64| {
                if let (Some(a), Some(b)) = (ha.apply_in_front(lx, ly), hb.apply_in_front(lx, ly)) {
                    disp = disp.max((b.0 - a.0).hypot(b.1 - a.1));
                    for p in [a, b] {
                        bounds = [
                            bounds[0].min(p.0),
                            bounds[1].max(p.0),
                            bounds[2].min(p.1),
                            bounds[3].max(p.1),
                        ];
                    }
                }
            };
            match o.shape.half_extent() {
                Some((a, b)) => {
                    for j in -1..=1 {
                        for i in -1..=1 {
                            probe(a * i as f64, b * j as f64);
                        }
                    }
                }
                None => {
                    // A full plane: probe where it shows, the image grid in its local frame.
                    if let Some(inv) = ha.inverse() {
                        grid(&mut |x, y| {
                            if let Some((lx, ly)) = inv.oriented_at(x, y).apply_in_front(x, y) {
                                probe(lx, ly);
                            }
                        });
                    }
                    bounds = [x0, x1, y0, y1];
                }
            }
            let near = bounds[0] <= x1 + 2.0
                && bounds[1] >= x0 - 2.0
                && bounds[2] <= y1 + 2.0
                && bounds[3] >= y0 - 2.0;
            if near {
                best = best.max(disp);
            }
        }
        best
    }

    /// An upper bound (up to the probe approximation of [`Scene::chord_px`]) of how far any
    /// image content travels over `[t0_us, t1_us]`: the path length, summed over steps short
    /// enough that each chord follows the path. Blur sub-sampling and the event simulator
    /// choose their time steps from it.
    pub fn max_displacement_px(&self, t0_us: i64, t1_us: i64) -> f64 {
        let (a, b) = (
            self.seconds(t0_us.min(t1_us)),
            self.seconds(t0_us.max(t1_us)),
        );
        self.path_length(a, b)
    }

    /// [`Scene::max_displacement_px`] on seconds.
    pub fn path_length(&self, t0: f64, t1: f64) -> f64 {
        let n = self.steps(t0, t1, false);
        let dt = (t1 - t0) / n as f64;
        (0..n)
            .map(|i| self.chord_px(t0 + dt * i as f64, t0 + dt * (i + 1) as f64))
            .sum()
    }

    /// Time samples (seconds, weights summing to 1) for the average of the latent image over
    /// `[t0_us, t1_us)` such that content moves at most `max_px` between samples (Eq. 1 of the
    /// paper, row-wise, discretised adaptively). The window is cut into steps that resolve the
    /// motion and the illumination; a step is halved until its two halves move alike (within
    /// [`UNIFORM_TOLERANCE`]) and in a straight line, so motion inside a step is near uniform;
    /// a step whose content moves `d` pixels then gets `⌈d·tolerance / max_px⌉` samples at
    /// the midpoints of equal parts. Constant motion therefore gives the midpoint rule on a
    /// uniform grid. At most `max_samples` samples (the spacing grows beyond that;
    /// [`Schedule::spacing_px`] says by how much).
    pub fn schedule(&self, t0_us: i64, t1_us: i64, max_px: f64, max_samples: usize) -> Schedule {
        self.schedule_in(t0_us, t1_us, &self.full_region(), max_px, max_samples)
    }

    /// [`Scene::schedule`] for the pixels of `region` only: a row far from a fast object
    /// needs no more samples than its own content moves.
    pub fn schedule_in(
        &self,
        t0_us: i64,
        t1_us: i64,
        region: &Region,
        max_px: f64,
        max_samples: usize,
    ) -> Schedule {
        let t0 = self.seconds(t0_us);
        if t1_us <= t0_us {
            return Schedule {
                samples: vec![(t0, 1.0)],
                spacing_px: 0.0,
            };
        }
        let t1 = self.seconds(t1_us);
        let n = self.steps(t0, t1, true);
        let dt = (t1 - t0) / n as f64;
        let mut pieces = Vec::with_capacity(n);
        let mut budget = MAX_STEPS;
        for i in 0..n {
            let (a, b) = (t0 + dt * i as f64, t0 + dt * (i + 1) as f64);
            let d = self.chord_px_in(a, b, region);
            self.refine(a, b, d, region, max_px, &mut budget, &mut pieces);
        }
        let total: f64 = pieces.iter().map(|p| p.1 - p.0).sum();
        let want = |limit: f64| -> Vec<usize> {
            pieces
                .iter()
                .map(|p| {
                    ((p.2 * UNIFORM_TOLERANCE / limit).ceil()).clamp(1.0, max_samples as f64)
                        as usize
                })
                .collect()
        };
        let mut limit = max_px;
        let mut counts = want(limit);
        // Over budget: widen the spacing until the total fits.
        while counts.iter().sum::<usize>() > max_samples.max(pieces.len()) {
            limit *= 1.25;
            counts = want(limit);
        }
        let mut samples = Vec::with_capacity(counts.iter().sum());
        let mut spacing = 0.0f64;
        for (&k, &(a, b, d)) in counts.iter().zip(&pieces) {
            let sub = (b - a) / k as f64;
            let w = sub / total;
            for j in 0..k {
                samples.push((a + sub * (j as f64 + 0.5), w));
            }
            spacing = spacing.max(d * UNIFORM_TOLERANCE / k as f64);
        }
        Schedule {
            samples,
            spacing_px: spacing,
        }
    }

    /// Pushes `[a, b]` (content moving `d` px) as one piece, or halves it while its halves
    /// differ in speed or direction (and it moves enough to matter, and budget remains).
    #[allow(clippy::too_many_arguments)]
    fn refine(
        &self,
        a: f64,
        b: f64,
        d: f64,
        region: &Region,
        max_px: f64,
        budget: &mut usize,
        out: &mut Vec<(f64, f64, f64)>,
    ) {
        if d <= 0.05 * max_px || *budget == 0 || b - a <= 1e-9 {
            out.push((a, b, d));
            return;
        }
        let m = 0.5 * (a + b);
        let (d1, d2) = (
            self.chord_px_in(a, m, region),
            self.chord_px_in(m, b, region),
        );
        let uniform = d1.max(d2) <= UNIFORM_TOLERANCE * 0.5 * d && d1 + d2 <= UNIFORM_TOLERANCE * d;
        if uniform {
            out.push((a, b, d));
            return;
        }
        *budget -= 1;
        self.refine(a, m, d1, region, max_px, budget, out);
        self.refine(m, b, d2, region, max_px, budget, out);
    }
}

/// How far from uniform the motion inside one blur step may be: each half moves at most this
/// fraction of half the step's chord, and the halves' path at most this fraction of the chord.
pub const UNIFORM_TOLERANCE: f64 = 1.1;

/// A rectangle of image pixels (inclusive bounds, pixel centres at integers).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Region {
    pub x0: f64,
    pub x1: f64,
    pub y0: f64,
    pub y1: f64,
}

/// Where to sample a time window, from [`Scene::schedule`].
#[derive(Clone, Debug, PartialEq)]
pub struct Schedule {
    /// (seconds after the origin, weight); weights sum to 1.
    pub samples: Vec<(f64, f64)>,
    /// The largest content motion between neighbouring samples, pixels (≤ the requested
    /// limit unless the sample budget was hit).
    pub spacing_px: f64,
}
