//! [`FlowField`]: a dense 2-D displacement per pixel, with the few operations everything else
//! needs (bilinear sampling, magnitudes, endpoint error).
use rayon::prelude::*;

/// A dense optical-flow field: pixel `(x, y)` of the *source* image moved to
/// `(x + u, y + v)` in the *target* image, so `source(x) ≈ target(x + flow(x))`.
///
/// `u` and `v` are stored as separate planes (row-major, no padding) because every consumer
/// reads them per component and the layout vectorises better than interleaved pairs.
#[derive(Clone, Debug, PartialEq)]
pub struct FlowField {
    pub width: usize,
    pub height: usize,
    /// Horizontal displacement, pixels (positive = to the right).
    pub u: Vec<f32>,
    /// Vertical displacement, pixels (positive = down).
    pub v: Vec<f32>,
}

impl FlowField {
    /// An all-zero field.
    pub fn zeros(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            u: vec![0.0; width * height],
            v: vec![0.0; width * height],
        }
    }

    /// A field from a function of the pixel position returning `(u, v)`.
    pub fn from_fn(width: usize, height: usize, f: impl Fn(usize, usize) -> (f32, f32)) -> Self {
        let mut out = Self::zeros(width, height);
        for y in 0..height {
            for x in 0..width {
                let (u, v) = f(x, y);
                out.u[y * width + x] = u;
                out.v[y * width + x] = v;
            }
        }
        out
    }

    /// Flow of pixel `(x, y)`.
    #[inline]
    pub fn at(&self, x: usize, y: usize) -> (f32, f32) {
        let i = y * self.width + x;
        (self.u[i], self.v[i])
    }

    /// Bilinear sample at real coordinates (pixel centres at integers), clamped to the field.
    #[inline]
    pub fn sample(&self, x: f32, y: f32) -> (f32, f32) {
        let (i00, i10, i01, i11, fx, fy) = bilinear_taps(self.width, self.height, x, y);
        let lerp = |p: &[f32]| {
            let top = p[i00] + (p[i10] - p[i00]) * fx;
            let bottom = p[i01] + (p[i11] - p[i01]) * fx;
            top + (bottom - top) * fy
        };
        (lerp(&self.u), lerp(&self.v))
    }

    /// Largest displacement length over the field, pixels.
    pub fn max_magnitude(&self) -> f32 {
        self.u
            .par_iter()
            .zip(self.v.par_iter())
            .map(|(&u, &v)| (u * u + v * v).sqrt())
            .reduce(|| 0.0, f32::max)
    }

    /// Mean and maximum endpoint error against `truth` over the pixels where `mask` is true
    /// (all pixels when `mask` is `None`). Returns `(mean, max, pixels counted)`.
    pub fn endpoint_error(&self, truth: &FlowField, mask: Option<&[bool]>) -> (f64, f64, usize) {
        assert_eq!((self.width, self.height), (truth.width, truth.height));
        let mut sum = 0.0f64;
        let mut max = 0.0f64;
        let mut n = 0usize;
        for i in 0..self.u.len() {
            if mask.is_some_and(|m| !m[i]) {
                continue;
            }
            let du = (self.u[i] - truth.u[i]) as f64;
            let dv = (self.v[i] - truth.v[i]) as f64;
            let e = (du * du + dv * dv).sqrt();
            sum += e;
            max = max.max(e);
            n += 1;
        }
        (if n > 0 { sum / n as f64 } else { 0.0 }, max, n)
    }

    /// The field scaled by `s` (a time fraction of a linear motion, or a resolution change).
    pub fn scaled(&self, s: f32) -> FlowField {
        FlowField {
            width: self.width,
            height: self.height,
            u: self.u.iter().map(|&a| a * s).collect(),
            v: self.v.iter().map(|&a| a * s).collect(),
        }
    }
}

/// The four sample indices and fractions of a clamped bilinear tap at `(x, y)` in a
/// `width × height` plane: `(i00, i10, i01, i11, fx, fy)`.
#[inline]
pub(crate) fn bilinear_taps(
    width: usize,
    height: usize,
    x: f32,
    y: f32,
) -> (usize, usize, usize, usize, f32, f32) {
    let x = x.clamp(0.0, (width - 1) as f32);
    let y = y.clamp(0.0, (height - 1) as f32);
    let x0 = x as usize; // non-negative after the clamp: truncation is floor
    let y0 = y as usize;
    let x1 = (x0 + 1).min(width - 1);
    let y1 = (y0 + 1).min(height - 1);
    let fx = x - x0 as f32;
    let fy = y - y0 as f32;
    (
        y0 * width + x0,
        y0 * width + x1,
        y1 * width + x0,
        y1 * width + x1,
        fx,
        fy,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sampling_magnitude_and_error() {
        let f = FlowField::from_fn(4, 3, |x, y| (x as f32, -(y as f32)));
        assert_eq!(f.at(3, 2), (3.0, -2.0));
        let (u, v) = f.sample(1.5, 0.5);
        assert!((u - 1.5).abs() < 1e-6 && (v + 0.5).abs() < 1e-6);
        // Clamped outside.
        assert_eq!(f.sample(-3.0, 9.0), (0.0, -2.0));
        assert!((f.max_magnitude() - 13f32.sqrt()).abs() < 1e-6);
        let z = FlowField::zeros(4, 3);
        let (mean, max, n) = z.endpoint_error(&f, None);
        assert_eq!(n, 12);
        assert!((max - 13f64.sqrt()).abs() < 1e-6);
        assert!(mean > 0.0 && mean < max);
        let mask: Vec<bool> = (0..12).map(|i| i == 0).collect();
        assert_eq!(z.endpoint_error(&f, Some(&mask)), (0.0, 0.0, 1));
        assert_eq!(f.scaled(2.0).at(3, 2), (6.0, -4.0));
    }
}
