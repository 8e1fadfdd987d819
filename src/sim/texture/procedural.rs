//! Procedural textures compiled into the binary: deterministic from their parameters and seed,
//! tileable (use [`super::Addressing::Wrap`]), rasterised once when a scene is built.
use rayon::prelude::*;

use crate::image::FloatImage;
use crate::sim::param::splitmix64;

/// Multi-octave value noise.
#[derive(Clone, Debug, PartialEq)]
pub struct NoiseParams {
    /// Texture side, texels (square).
    pub size: usize,
    /// Lattice spacing of the coarsest octave, texels (rounded so the lattice tiles `size`).
    pub cell: f64,
    /// Octaves; each halves the spacing. Octaves finer than one texel are skipped.
    pub octaves: u32,
    /// Amplitude ratio of one octave to the previous.
    pub persistence: f64,
    /// Colour noise (a shared luminance field plus one field per channel) or grey.
    pub colour: bool,
    /// Linear-light range the texture is stretched to (the 1st percentile → `range[0]`, the
    /// 99th → `range[1]`, tails clamped).
    pub range: [f32; 2],
    pub seed: u64,
}

/// Multi-octave value noise (quintic interpolation of hashed lattice values), tileable.
pub fn noise(p: &NoiseParams) -> FloatImage {
    let size = p.size;
    let fields = if p.colour { 4 } else { 1 };
    let base_cells = ((size as f64 / p.cell).round() as usize).clamp(1, size);
    // Every (field, octave) lattice, hashed once: n×n values in [0, 1).
    let mut lattices = Vec::new();
    let (mut cells, mut amp) = (base_cells, 1.0);
    for o in 0..p.octaves {
        if cells > size {
            break;
        }
        for k in 0..fields {
            let seed = splitmix64(p.seed ^ splitmix64(((k as u64) << 32) | o as u64));
            lattices.push(Lattice::new(cells, amp, k, seed));
        }
        cells *= 2;
        amp *= p.persistence;
    }
    let total: f64 = lattices
        .iter()
        .filter(|l| l.field == 0)
        .map(|l| l.amp)
        .sum();
    let channels = if p.colour { 3 } else { 1 };
    let mut data = vec![0.0f32; size * size * channels];
    data.par_chunks_mut(size * channels)
        .enumerate()
        .for_each(|(y, row)| {
            for x in 0..size {
                let mut f = [0.0f64; 4];
                for l in &lattices {
                    let scale = l.n as f64 / size as f64;
                    f[l.field] += l.amp * l.at(x as f64 * scale, y as f64 * scale);
                }
                if p.colour {
                    for c in 0..3 {
                        row[x * 3 + c] = ((0.35 * f[0] + 0.65 * f[c + 1]) / total) as f32;
                    }
                } else {
                    row[x] = (f[0] / total) as f32;
                }
            }
        });
    stretch(&mut data, p.range);
    FloatImage::from_vec(size, size, channels, data).expect("size checked by the caller")
}

/// One octave of one field: hashed values on an `n`×`n` lattice that wraps.
struct Lattice {
    n: usize,
    amp: f64,
    field: usize,
    values: Vec<f64>,
}

impl Lattice {
    fn new(n: usize, amp: f64, field: usize, seed: u64) -> Self {
        let values = (0..n * n)
            .map(|i| {
                let (x, y) = ((i % n) as u64, (i / n) as u64);
                let h = splitmix64(seed ^ splitmix64((y << 32) | x));
                (h >> 11) as f64 / (1u64 << 53) as f64
            })
            .collect();
        Self {
            n,
            amp,
            field,
            values,
        }
    }

    /// Value noise at `(x, y)` in lattice units.
    #[inline]
    fn at(&self, x: f64, y: f64) -> f64 {
        let n = self.n;
        let (xi, yi) = (super::raster::floor(x), super::raster::floor(y));
        let (fx, fy) = (fade(x - xi), fade(y - yi));
        // Texel coordinates stay inside one lattice period, so no modulo is needed.
        let (x0, y0) = ((xi as usize).min(n - 1), (yi as usize).min(n - 1));
        let (x1, y1) = (
            if x0 + 1 == n { 0 } else { x0 + 1 },
            if y0 + 1 == n { 0 } else { y0 + 1 },
        );
        let at = |i: usize, j: usize| self.values[j * n + i];
        let top = at(x0, y0) + (at(x1, y0) - at(x0, y0)) * fx;
        let bottom = at(x0, y1) + (at(x1, y1) - at(x0, y1)) * fx;
        top + (bottom - top) * fy
    }
}

/// Quintic fade: C² continuous, so the noise has no visible lattice creases.
#[inline]
fn fade(t: f64) -> f64 {
    t * t * t * (t * (t * 6.0 - 15.0) + 10.0)
}

/// Maps the data's 1st..99th percentile onto `range`, clamping the tails there: a sum of
/// octaves is concentrated around its mean, and a plain min..max stretch would leave most of
/// the texture at low contrast. The extremes of `range` are therefore reached exactly.
fn stretch(data: &mut [f32], range: [f32; 2]) {
    let mut sorted = data.to_vec();
    let n = sorted.len();
    let (i_lo, i_hi) = (n / 100, n - 1 - n / 100);
    let lo = *sorted.select_nth_unstable_by(i_lo, f32::total_cmp).1;
    let hi = *sorted.select_nth_unstable_by(i_hi, f32::total_cmp).1;
    let span = hi - lo;
    for v in data.iter_mut() {
        let t = if span > 0.0 {
            ((*v - lo) / span).clamp(0.0, 1.0)
        } else {
            0.5
        };
        *v = range[0] + (range[1] - range[0]) * t;
    }
}

/// A checkerboard of `cell`-texel squares in two linear RGB colours.
pub fn checker(size: usize, cell: usize, a: [f32; 3], b: [f32; 3]) -> FloatImage {
    FloatImage::from_fn(size, size, 3, |x, y, p| {
        p.copy_from_slice(if (x / cell + y / cell).is_multiple_of(2) {
            &a
        } else {
            &b
        });
    })
    .expect("size checked by the caller")
}

/// Which way stripes run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StripeAxis {
    /// Colour changes along x (vertical stripes).
    X,
    /// Colour changes along y (horizontal stripes).
    Y,
}

/// Square-wave stripes of `period` texels, half in each colour.
pub fn stripes(
    size: usize,
    period: usize,
    axis: StripeAxis,
    a: [f32; 3],
    b: [f32; 3],
) -> FloatImage {
    FloatImage::from_fn(size, size, 3, |x, y, p| {
        let s = match axis {
            StripeAxis::X => x,
            StripeAxis::Y => y,
        };
        p.copy_from_slice(if (s % period) * 2 < period { &a } else { &b });
    })
    .expect("size checked by the caller")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(seed: u64) -> NoiseParams {
        NoiseParams {
            size: 64,
            cell: 16.0,
            octaves: 4,
            persistence: 0.5,
            colour: true,
            range: [0.1, 0.8],
            seed,
        }
    }

    #[test]
    fn noise_is_deterministic_stretched_and_tileable() {
        let a = noise(&params(3));
        assert_eq!(a, noise(&params(3)));
        assert_ne!(a, noise(&params(4)));
        let (lo, hi) = a
            .data()
            .iter()
            .fold((f32::MAX, f32::MIN), |(l, h), &v| (l.min(v), h.max(v)));
        assert!((lo - 0.1).abs() < 1e-6 && (hi - 0.8).abs() < 1e-6);
        // Tileable: the step across the seam is like a step inside.
        let step = |x0: usize, x1: usize| {
            (0..64)
                .map(|y| (a.pixel(x0, y)[0] - a.pixel(x1, y)[0]).abs())
                .fold(0.0f32, f32::max)
        };
        assert!(step(63, 0) < 3.0 * step(31, 32).max(step(10, 11)) + 1e-3);
    }

    #[test]
    fn checker_and_stripes() {
        let c = checker(8, 2, [0.0; 3], [1.0; 3]);
        assert_eq!(c.pixel(0, 0)[0], 0.0);
        assert_eq!(c.pixel(2, 0)[0], 1.0);
        assert_eq!(c.pixel(2, 2)[0], 0.0);
        let s = stripes(8, 4, StripeAxis::Y, [0.0; 3], [1.0; 3]);
        assert_eq!(s.pixel(5, 1)[0], 0.0);
        assert_eq!(s.pixel(5, 2)[0], 1.0);
    }
}
