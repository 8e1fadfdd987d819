//! Raster textures with a mip pyramid and wrap / mirror addressing.
use rayon::prelude::*;

use super::{luma, Footprint};
use crate::image::FloatImage;

/// What lies beyond a texture's edge. Either way the plane is covered without holes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Addressing {
    /// Repeat (for textures that tile seamlessly: every procedural texture here).
    Wrap,
    /// Repeat mirrored (for photographs: no seam, at the cost of a visible symmetry).
    Mirror,
}

/// One pyramid level: linear RGB and its luminance.
#[derive(Clone, Debug)]
struct Level {
    w: usize,
    h: usize,
    rgb: Vec<f32>,
    luma: Vec<f32>,
    /// This level's size over level 0's: coordinates scale by it, so tiling periods agree on
    /// every level even for odd sizes.
    sx: f64,
    sy: f64,
    /// Addressing periods (w or 2w) and their inverses.
    pu: f64,
    pv: f64,
    inv_pu: f64,
    inv_pv: f64,
    pu_n: usize,
    pv_n: usize,
}

/// Which pyramid level(s) to read: `level`, blended towards `level + 1` by `blend`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lod {
    pub level: usize,
    pub blend: f32,
}

/// A raster texture (linear RGB) with its mip pyramid.
#[derive(Clone, Debug)]
pub struct Raster {
    levels: Vec<Level>,
    addressing: Addressing,
}

impl Raster {
    /// Builds the pyramid of `image` (grey images are replicated to RGB). Each level is the
    /// 2×2 box average of the previous one (with the addressing rule at odd edges), down to 1×1.
    pub fn new(image: &FloatImage, addressing: Addressing) -> Self {
        let rgb = image.to_rgb();
        let mut levels = vec![Level::new(
            rgb.width(),
            rgb.height(),
            rgb.into_vec(),
            1.0,
            1.0,
            addressing,
        )];
        let (w0, h0) = (levels[0].w as f64, levels[0].h as f64);
        while levels.last().is_some_and(|l| l.w > 1 || l.h > 1) {
            let prev = levels.last().expect("at least level 0");
            let (w, h) = (prev.w.div_ceil(2), prev.h.div_ceil(2));
            let mut data = vec![0.0f32; w * h * 3];
            data.par_chunks_mut(w * 3).enumerate().for_each(|(y, row)| {
                let ys = [2 * y, (2 * y + 1).min(prev.h - 1)];
                for x in 0..w {
                    let xs = [2 * x, (2 * x + 1).min(prev.w - 1)];
                    for c in 0..3 {
                        let mut s = 0.0;
                        for &yy in &ys {
                            for &xx in &xs {
                                s += prev.rgb[(yy * prev.w + xx) * 3 + c];
                            }
                        }
                        row[x * 3 + c] = s * 0.25;
                    }
                }
            });
            let level = Level::new(w, h, data, w as f64 / w0, h as f64 / h0, addressing);
            levels.push(level);
        }
        Self { levels, addressing }
    }

    pub fn width(&self) -> usize {
        self.levels[0].w
    }

    pub fn height(&self) -> usize {
        self.levels[0].h
    }

    pub fn addressing(&self) -> Addressing {
        self.addressing
    }

    /// Bilinear where the footprint is at most a texel, trilinear between levels beyond.
    #[inline]
    pub fn sample<const C: usize>(&self, u: f64, v: f64, fp: &Footprint) -> [f32; C] {
        self.sample_lod::<C>(u, v, self.lod(fp))
    }

    /// The pyramid levels a footprint reads (constant along a row under affine motion, so the
    /// renderer chooses them once per row).
    #[inline]
    pub fn lod(&self, fp: &Footprint) -> Lod {
        let extent = fp.extent();
        if extent <= 1.0 || self.levels.len() == 1 {
            return Lod {
                level: 0,
                blend: 0.0,
            };
        }
        let top = (self.levels.len() - 1) as f64;
        // NaN extents (a degenerate mapping) take the top level: `min` ignores NaN.
        let lambda = extent.log2().min(top);
        let l0 = floor(lambda);
        let level = l0 as usize;
        let blend = if level + 1 >= self.levels.len() {
            0.0
        } else {
            (lambda - l0) as f32
        };
        Lod { level, blend }
    }

    /// Samples the levels chosen by [`Raster::lod`].
    #[inline]
    pub fn sample_lod<const C: usize>(&self, u: f64, v: f64, lod: Lod) -> [f32; C] {
        let a = self.levels[lod.level].bilinear::<C>(u, v, self.addressing);
        if lod.blend == 0.0 {
            return a;
        }
        let b = self.levels[lod.level + 1].bilinear::<C>(u, v, self.addressing);
        let mut out = a;
        for c in 0..C {
            out[c] += (b[c] - a[c]) * lod.blend;
        }
        out
    }

    /// The 1×1 top of the pyramid.
    pub fn mean<const C: usize>(&self) -> [f32; C] {
        let top = self.levels.last().expect("a pyramid has a level");
        super::channels::<C>([top.rgb[0], top.rgb[1], top.rgb[2]])
    }
}

impl Level {
    fn new(w: usize, h: usize, rgb: Vec<f32>, sx: f64, sy: f64, addressing: Addressing) -> Self {
        let luma = rgb
            .chunks_exact(3)
            .map(|p| luma([p[0], p[1], p[2]]))
            .collect();
        let k = match addressing {
            Addressing::Wrap => 1.0,
            Addressing::Mirror => 2.0,
        };
        let (pu, pv) = (w as f64 * k, h as f64 * k);
        Self {
            w,
            h,
            rgb,
            luma,
            sx,
            sy,
            pu,
            pv,
            inv_pu: 1.0 / pu,
            inv_pv: 1.0 / pv,
            pu_n: pu as usize,
            pv_n: pv as usize,
        }
    }

    #[inline(always)]
    fn bilinear<const C: usize>(&self, u: f64, v: f64, addressing: Addressing) -> [f32; C] {
        // Level-0 texel centres at integers → this level's texel centres at integers.
        let u = (u + 0.5) * self.sx - 0.5;
        let v = (v + 0.5) * self.sy - 0.5;
        let (x0, x1, fx) = address(u, self.pu, self.inv_pu, self.pu_n, self.w, addressing);
        let (y0, y1, fy) = address(v, self.pv, self.inv_pv, self.pv_n, self.h, addressing);
        let data: &[f32] = if C == 1 { &self.luma } else { &self.rgb };
        let (r0, r1) = (y0 * self.w, y1 * self.w);
        let texel = |i: usize| -> &[f32] { &data[i * C..i * C + C] };
        let (a, b, c, d) = (
            texel(r0 + x0),
            texel(r0 + x1),
            texel(r1 + x0),
            texel(r1 + x1),
        );
        let mut out = [0.0f32; C];
        for k in 0..C {
            let top = a[k] + (b[k] - a[k]) * fx;
            let bottom = c[k] + (d[k] - c[k]) * fx;
            out[k] = top + (bottom - top) * fy;
        }
        out
    }
}

/// The two texel indices around coordinate `u` and the weight of the second, with `u` reduced
/// to one period in f64 first (so coordinates far out in an hours-long pan keep sub-texel
/// precision; non-finite coordinates land on texel 0 instead of panicking).
///
/// `inline(always)` here and on the other per-texel helpers: at opt-level 1 (the test profile)
/// LLVM left them out of line, and this call alone took 23 % of `tests/do_no_harm.rs`'s time.
#[inline(always)]
fn address(
    u: f64,
    period: f64,
    inv_period: f64,
    period_n: usize,
    n: usize,
    addressing: Addressing,
) -> (usize, usize, f32) {
    let mut r = u - floor(u * inv_period) * period;
    if !(r >= 0.0 && r < period) {
        r = if r >= period { r - period } else { 0.0 };
        if !(r >= 0.0 && r < period) {
            r = 0.0;
        }
    }
    // r ≥ 0, so truncation is the floor.
    let i0 = (r as usize).min(period_n - 1);
    let f = (r - i0 as f64) as f32;
    let i1 = if i0 + 1 >= period_n { 0 } else { i0 + 1 };
    match addressing {
        Addressing::Wrap => (i0, i1, f),
        Addressing::Mirror => (mirror(i0, n), mirror(i1, n), f),
    }
}

/// `x.floor()` without the libm call that baseline x86-64 (no SSE4.1 `roundsd`) makes of it:
/// a truncating conversion, corrected below zero. Half the cost of a texel fetch otherwise.
#[inline(always)]
pub(crate) fn floor(x: f64) -> f64 {
    if x.abs() < 4.5e15 {
        let t = x as i64 as f64;
        if t > x {
            t - 1.0
        } else {
            t
        }
    } else {
        x.floor()
    }
}

#[inline(always)]
fn mirror(i: usize, n: usize) -> usize {
    if i < n {
        i
    } else {
        2 * n - 1 - i
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp(w: usize, h: usize) -> FloatImage {
        FloatImage::from_fn(w, h, 3, |x, y, p| {
            p[0] = x as f32;
            p[1] = y as f32;
            p[2] = 1.0;
        })
        .unwrap()
    }

    #[test]
    fn bilinear_wraps_and_mirrors() {
        let img = ramp(4, 3);
        let wrap = Raster::new(&img, Addressing::Wrap);
        let f = Footprint::UNIT;
        assert_eq!(wrap.sample::<3>(1.5, 1.0, &f), [1.5, 1.0, 1.0]);
        // Between the last and the first texel.
        assert_eq!(wrap.sample::<3>(3.5, 0.0, &f)[0], 1.5);
        assert_eq!(wrap.sample::<3>(-0.5, 0.0, &f)[0], 1.5);
        assert_eq!(wrap.sample::<3>(4.0 * 1e9 + 1.0, 0.0, &f)[0], 1.0);
        let mirror = Raster::new(&img, Addressing::Mirror);
        // Texel 4 is texel 3 again, texel −1 is texel 0.
        assert_eq!(mirror.sample::<3>(3.5, 0.0, &f)[0], 3.0);
        assert_eq!(mirror.sample::<3>(-0.5, 0.0, &f)[0], 0.0);
        assert_eq!(mirror.sample::<3>(5.0, 0.0, &f)[0], 2.0);
        // Luminance agrees with the RGB sample.
        let l = mirror.sample::<1>(1.25, 0.5, &f)[0];
        assert!((l - luma(mirror.sample::<3>(1.25, 0.5, &f))).abs() < 1e-6);
        // Non-finite coordinates do not panic.
        assert!(wrap.sample::<3>(f64::NAN, f64::INFINITY, &f)[0].is_finite());
    }

    #[test]
    fn fast_floor_is_floor() {
        for x in [
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.0,
            -1.0,
            2.999,
            -2.999,
            1e15 + 0.5,
            -1e15 - 0.5,
            1e300,
            -1e300,
            f64::INFINITY,
        ] {
            assert_eq!(floor(x), x.floor(), "{x}");
        }
        assert!(floor(f64::NAN).is_nan());
    }

    #[test]
    fn minification_averages() {
        // A texel-level checkerboard of 0/1 averages to ½ when a pixel covers 8 texels.
        let img = FloatImage::from_fn(64, 64, 1, |x, y, p| p[0] = ((x + y) % 2) as f32).unwrap();
        let r = Raster::new(&img, Addressing::Wrap);
        let fp = Footprint {
            dudx: 8.0,
            dvdx: 0.0,
            dudy: 0.0,
            dvdy: 8.0,
        };
        for i in 0..20 {
            let v = r.sample::<1>(i as f64 * 3.7, i as f64 * 1.3, &fp)[0];
            assert!((v - 0.5).abs() < 1e-5, "{v}");
        }
        assert!((r.mean::<1>()[0] - 0.5).abs() < 1e-6);
    }
}
