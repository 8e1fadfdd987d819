//! [`Plane`]: the one-channel working image of the flow estimator, its pyramid and gradients.
use rayon::prelude::*;

use super::field::bilinear_taps;
use crate::image::{FloatImage, Transfer};

/// A one-channel f32 image, row-major, no padding.
#[derive(Clone, Debug, PartialEq)]
pub struct Plane {
    pub width: usize,
    pub height: usize,
    pub data: Vec<f32>,
}

impl Plane {
    pub fn zeros(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            data: vec![0.0; width * height],
        }
    }

    /// The flow estimator's view of an image: luminance, sRGB-encoded, scaled to 0..255.
    ///
    /// Why encoded and not linear: brightness-constancy residuals are compared against fixed
    /// thresholds (patch acceptance, densification weights, the robust penalty's ε), and in
    /// linear light a shadow's texture has a hundredth of the contrast of a highlight's, so dark
    /// regions would be matched by their noise. The sRGB curve is close to perceptual lightness
    /// and makes contrast comparable across the range; the 0..255 scale lets the constants read
    /// as 8-bit grey levels.
    pub fn from_image(img: &FloatImage) -> Self {
        let luma = img.luminance();
        let data = luma
            .data()
            .par_iter()
            .map(|&v| Transfer::Srgb.from_linear(v.max(0.0)) * 255.0)
            .collect();
        Self {
            width: img.width(),
            height: img.height(),
            data,
        }
    }

    #[inline]
    pub fn at(&self, x: usize, y: usize) -> f32 {
        self.data[y * self.width + x]
    }

    /// Bilinear sample at real coordinates, clamped to the border.
    #[inline]
    pub fn sample(&self, x: f32, y: f32) -> f32 {
        let (i00, i10, i01, i11, fx, fy) = bilinear_taps(self.width, self.height, x, y);
        let d = &self.data;
        let top = d[i00] + (d[i10] - d[i00]) * fx;
        let bottom = d[i01] + (d[i11] - d[i01]) * fx;
        top + (bottom - top) * fy
    }

    /// Half resolution by 2×2 area averaging (an odd last row/column is averaged with itself).
    /// Coarse pixel `c` covers fine pixels `2c` and `2c + 1`, so its centre sits at fine
    /// coordinate `2c + 0.5`; [`upsample_flow`](super::upsample_flow) uses the same relation.
    pub fn half(&self) -> Plane {
        let (w, h) = (self.width, self.height);
        let (cw, ch) = (w.div_ceil(2), h.div_ceil(2));
        let mut out = Plane::zeros(cw, ch);
        out.data
            .par_chunks_mut(cw)
            .enumerate()
            .for_each(|(cy, row)| {
                let y0 = 2 * cy;
                let y1 = (y0 + 1).min(h - 1);
                for (cx, o) in row.iter_mut().enumerate() {
                    let x0 = 2 * cx;
                    let x1 = (x0 + 1).min(w - 1);
                    *o = 0.25
                        * (self.at(x0, y0) + self.at(x1, y0) + self.at(x0, y1) + self.at(x1, y1));
                }
            });
        out
    }

    /// Central-difference gradients `(∂x, ∂y)` (one-sided at the border).
    pub fn gradients(&self) -> (Plane, Plane) {
        let (w, h) = (self.width, self.height);
        let mut gx = Plane::zeros(w, h);
        let mut gy = Plane::zeros(w, h);
        gx.data
            .par_chunks_mut(w)
            .zip(gy.data.par_chunks_mut(w))
            .enumerate()
            .for_each(|(y, (rx, ry))| {
                let up = y.saturating_sub(1);
                let down = (y + 1).min(h - 1);
                let sy = if down - up == 2 { 0.5 } else { 1.0 };
                for x in 0..w {
                    let left = x.saturating_sub(1);
                    let right = (x + 1).min(w - 1);
                    let sx = if right - left == 2 { 0.5 } else { 1.0 };
                    rx[x] = if right > left {
                        (self.at(right, y) - self.at(left, y)) * sx
                    } else {
                        0.0
                    };
                    ry[x] = if down > up {
                        (self.at(x, down) - self.at(x, up)) * sy
                    } else {
                        0.0
                    };
                }
            });
        (gx, gy)
    }
}

/// Image pyramid, finest (the input) first; each level is [`Plane::half`] of the previous.
pub fn pyramid(base: Plane, levels: usize) -> Vec<Plane> {
    let mut out = vec![base];
    while out.len() < levels {
        let next = out.last().expect("non-empty").half();
        out.push(next);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn half_gradients_and_encoding() {
        let p = Plane {
            width: 5,
            height: 3,
            data: (0..15)
                .map(|i| (i % 5) as f32 * 2.0 + (i / 5) as f32 * 10.0)
                .collect(),
        };
        let h = p.half();
        assert_eq!((h.width, h.height), (3, 2));
        // Pixel (0,0) averages x∈{0,1}, y∈{0,1}: (0+2+10+12)/4.
        assert_eq!(h.at(0, 0), 6.0);
        // Odd last column/row average with themselves: x=4, y=2 only.
        assert_eq!(h.at(2, 1), 28.0);
        let (gx, gy) = p.gradients();
        assert_eq!(gx.at(2, 1), 2.0);
        assert_eq!(gx.at(0, 1), 2.0);
        assert_eq!(gy.at(2, 1), 10.0);
        assert_eq!(gy.at(2, 2), 10.0);
        assert!((p.sample(1.5, 0.5) - 8.0).abs() < 1e-5);

        let img = FloatImage::from_vec(2, 1, 3, vec![0.0, 0.0, 0.0, 1.0, 1.0, 1.0]).unwrap();
        let e = Plane::from_image(&img);
        assert_eq!(e.data[0], 0.0);
        assert!((e.data[1] - 255.0).abs() < 1e-3);
        let mid = FloatImage::filled(1, 1, 1, 0.214_041).unwrap();
        assert!((Plane::from_image(&mid).data[0] - 127.5).abs() < 0.01);
        assert_eq!(pyramid(p, 3).last().unwrap().width, 2);
    }
}
