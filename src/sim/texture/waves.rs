//! Analytic textures: sums of plane waves, exactly box-filtered over a pixel.
use std::f64::consts::PI;

use super::{channels, luma, Footprint};

/// One plane wave `amplitude · cos(2π(fu·u + fv·v) + phase)`.
#[derive(Clone, Debug, PartialEq)]
pub struct Wave {
    /// Spatial frequency, cycles per texel, along u and v.
    pub freq: (f64, f64),
    /// Linear RGB amplitude.
    pub amplitude: [f32; 3],
    /// Radians.
    pub phase: f64,
}

/// `offset + Σ waves`: smooth, periodic, and known in closed form at every point, so a render
/// of it under known motion can be checked against a formula rather than against itself.
#[derive(Clone, Debug, PartialEq)]
pub struct Waves {
    pub offset: [f32; 3],
    pub waves: Vec<Wave>,
}

/// sin(πx)/(πx): the response of a unit box filter to a wave of `x` cycles per box.
#[inline]
pub fn sinc(x: f64) -> f64 {
    let a = PI * x;
    if a.abs() < 1e-8 {
        1.0
    } else {
        a.sin() / a
    }
}

impl Wave {
    /// The wave's response to the box filter of footprint `fp`.
    #[inline(always)]
    fn attenuation(&self, fp: &Footprint) -> f64 {
        let (fu, fv) = self.freq;
        sinc(fu * fp.dudx + fv * fp.dvdx) * sinc(fu * fp.dudy + fv * fp.dvdy)
    }
}

impl Waves {
    /// The value averaged over the pixel square mapped by `fp` (exact for an affine mapping:
    /// a wave's box average is the wave times one sinc per footprint side).
    #[inline]
    pub fn sample<const C: usize>(&self, u: f64, v: f64, fp: &Footprint) -> [f32; C] {
        self.sum(u, v, self.waves.iter().map(|w| w.attenuation(fp)))
    }

    /// Each wave's box-filter response to footprint `fp`.
    pub fn attenuations(&self, fp: &Footprint) -> Vec<f64> {
        self.waves.iter().map(|w| w.attenuation(fp)).collect()
    }

    /// [`Waves::sample`] with the attenuations of [`Waves::attenuations`].
    #[inline]
    pub fn sample_attenuated<const C: usize>(&self, u: f64, v: f64, atten: &[f64]) -> [f32; C] {
        self.sum(u, v, atten.iter().copied())
    }

    /// `offset + Σ attenuation · wave` at (u, v), one attenuation per wave.
    #[inline(always)]
    fn sum<const C: usize>(&self, u: f64, v: f64, atten: impl Iterator<Item = f64>) -> [f32; C] {
        let mut acc = [0.0f64; C];
        for (w, att) in self.waves.iter().zip(atten) {
            let (fu, fv) = w.freq;
            let wave = att * (2.0 * PI * (fu * u + fv * v) + w.phase).cos();
            let a = channels::<C>(w.amplitude);
            for c in 0..C {
                acc[c] += a[c] as f64 * wave;
            }
        }
        let mut out = channels::<C>(self.offset);
        for c in 0..C {
            out[c] += acc[c] as f32;
        }
        out
    }

    pub fn mean<const C: usize>(&self) -> [f32; C] {
        channels::<C>(self.offset)
    }

    /// The luminance of the offset (what a constant-colour texture is in a luma render).
    pub fn offset_luma(&self) -> f32 {
        luma(self.offset)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_average_matches_numeric_integration() {
        let w = Waves {
            offset: [0.5, 0.4, 0.3],
            waves: vec![Wave {
                freq: (0.11, -0.07),
                amplitude: [0.2, 0.1, 0.05],
                phase: 0.4,
            }],
        };
        let fp = Footprint {
            dudx: 1.3,
            dvdx: 0.4,
            dudy: -0.2,
            dvdy: 0.9,
        };
        let (u0, v0) = (12.3, -4.5);
        let n = 200;
        let mut num = [0.0f64; 3];
        for i in 0..n {
            for j in 0..n {
                let dx = (i as f64 + 0.5) / n as f64 - 0.5;
                let dy = (j as f64 + 0.5) / n as f64 - 0.5;
                let u = u0 + fp.dudx * dx + fp.dudy * dy;
                let v = v0 + fp.dvdx * dx + fp.dvdy * dy;
                let p = w.sample::<3>(u, v, &Footprint::POINT);
                for c in 0..3 {
                    num[c] += p[c] as f64 / (n * n) as f64;
                }
            }
        }
        let got = w.sample::<3>(u0, v0, &fp);
        for c in 0..3 {
            assert!(
                (got[c] as f64 - num[c]).abs() < 1e-5,
                "{c}: {} vs {}",
                got[c],
                num[c]
            );
        }
    }
}
