//! Gradient-orthogonality sub-pixel refinement of chessboard corners.
//!
//! At a true X-junction `q`, every image gradient `g(p)` in a small window is orthogonal to the
//! vector `p − q` (gradients sit on the edges that run through `q`). Solving
//! `Σ w·g·gᵀ·(q − p) = 0` for `q` and iterating is the classic refinement behind OpenCV's
//! `cornerSubPix`, which gave the reference result we compare against. ChESS localises by a
//! response centre of mass, which is biased by blur and perspective; this pass removes that bias.
//!
//! The window is chosen per corner from the distance to its nearest grid neighbour, so it never
//! reaches the next corner on small or foreshortened boards.

use nalgebra::{Matrix2, Point2, Vector2};

use crate::gray::GrayImage;

/// Largest half window as a fraction of the distance to the nearest grid neighbour. Beyond
/// about 0.4 the window reaches the next corner's edges or, at the rim of printed boards whose
/// outer squares are cropped thin, the board's own border; on the OpenCV stereo images 0.5
/// already tripled the calibration error.
const SPACING_FRACTION: f64 = 0.4;

/// Where the gradients of the refinement come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SubpixelMethod {
    /// Sobel gradients on the pixel grid, window weights centred on the current estimate.
    /// No interpolation, hence no bias that depends on the corner's sub-pixel phase.
    PixelGradients,
    /// OpenCV's `cornerSubPix` scheme: a window resampled (bilinearly) around the current
    /// estimate, gradients on the resampled window. Kept to reproduce OpenCV-based results.
    InterpolatedWindow,
}

/// Settings of the refinement.
#[derive(Clone, Debug)]
pub struct SubpixelOptions {
    /// Gradient scheme.
    pub method: SubpixelMethod,
    /// Largest half window in pixels.
    pub max_half_window: usize,
    /// Shrink the half window to 40 % of the distance to the nearest grid neighbour, so that it
    /// never takes in other edges than the corner's own. OpenCV does not adapt its window.
    pub adapt_to_spacing: bool,
    /// Smallest half window; a corner whose neighbours are closer than this is left as it is.
    pub min_half_window: usize,
    /// Most iterations per corner.
    pub max_iterations: usize,
    /// Stop when an update moves the corner less than this many pixels.
    pub epsilon: f64,
}

impl Default for SubpixelOptions {
    /// Pixel gradients with a window of up to 19×19 adapted to the square size: on the OpenCV
    /// stereo images this gave the lowest calibration error (0.178 px, against 0.196 for an
    /// 11×11 interpolated window and 0.41 for the 23×23 one of OpenCV's calibration sample).
    fn default() -> Self {
        Self {
            method: SubpixelMethod::PixelGradients,
            max_half_window: 9,
            adapt_to_spacing: true,
            min_half_window: 2,
            max_iterations: 30,
            epsilon: 1e-4,
        }
    }
}

impl SubpixelOptions {
    /// The refinement of OpenCV's `calibration` sample: `cornerSubPix` with half window 11
    /// (a 23×23 window), 30 iterations, ε = 1e-4, whatever the square size.
    pub fn opencv_compatible() -> Self {
        Self {
            method: SubpixelMethod::InterpolatedWindow,
            max_half_window: 11,
            adapt_to_spacing: false,
            min_half_window: 1,
            max_iterations: 30,
            epsilon: 1e-4,
        }
    }
}

/// Refines one corner with half window `hw`. Returns `None` when the system is singular, the
/// result moves farther than `hw` from the start, or leaves the image.
pub(crate) fn refine_corner(
    img: &GrayImage,
    start: Point2<f64>,
    hw: usize,
    options: &SubpixelOptions,
) -> Option<Point2<f64>> {
    match options.method {
        SubpixelMethod::PixelGradients => refine_pixel_gradients(img, start, hw, options),
        SubpixelMethod::InterpolatedWindow => refine_interpolated(img, start, hw, options),
    }
}

/// Solves the 2×2 system, or `None` when the window has no corner structure.
fn solve(a: Matrix2<f64>, b: Vector2<f64>) -> Option<Vector2<f64>> {
    let det = a.determinant().abs();
    if det.is_nan() || det <= 1e-9 * (a[(0, 0)] + a[(1, 1)]).powi(2) {
        return None;
    }
    Some(a.try_inverse()? * b)
}

/// Accumulates one gradient sample at offset `(dx, dy)` from the estimate, weighted.
fn accumulate(a: &mut Matrix2<f64>, b: &mut Vector2<f64>, g: (f64, f64), d: (f64, f64), w: f64) {
    let (gx, gy) = g;
    let (gxx, gxy, gyy) = (gx * gx * w, gx * gy * w, gy * gy * w);
    a[(0, 0)] += gxx;
    a[(0, 1)] += gxy;
    a[(1, 0)] += gxy;
    a[(1, 1)] += gyy;
    b.x += gxx * d.0 + gxy * d.1;
    b.y += gxy * d.0 + gyy * d.1;
}

/// OpenCV's scheme: resample a (2hw+3)² patch at the estimate, gradients on the patch.
fn refine_interpolated(
    img: &GrayImage,
    start: Point2<f64>,
    hw: usize,
    options: &SubpixelOptions,
) -> Option<Point2<f64>> {
    let hw_i = hw as isize;
    let side = 2 * hw + 3;
    let inv = 1.0 / hw as f64;
    let (w, h) = (img.width() as f64, img.height() as f64);
    let mut patch = vec![0.0; side * side];
    let mut q = start;
    for _ in 0..options.max_iterations {
        for (k, v) in patch.iter_mut().enumerate() {
            let dx = (k % side) as f64 - (hw + 1) as f64;
            let dy = (k / side) as f64 - (hw + 1) as f64;
            *v = img.sample(q.x + dx, q.y + dy);
        }
        let mut a = Matrix2::<f64>::zeros();
        let mut b = Vector2::<f64>::zeros();
        for j in -hw_i..=hw_i {
            for i in -hw_i..=hw_i {
                let px = (i + hw_i + 1) as usize;
                let py = (j + hw_i + 1) as usize;
                let gx = 0.5 * (patch[py * side + px + 1] - patch[py * side + px - 1]);
                let gy = 0.5 * (patch[(py + 1) * side + px] - patch[(py - 1) * side + px]);
                let (x, y) = (i as f64 * inv, j as f64 * inv);
                let weight = (-(x * x + y * y)).exp();
                accumulate(&mut a, &mut b, (gx, gy), (i as f64, j as f64), weight);
            }
        }
        let delta = solve(a, b)?;
        q += delta;
        if (q - start).norm() > hw as f64 || !(q.x >= 0.0 && q.y >= 0.0 && q.x < w && q.y < h) {
            return None;
        }
        if delta.norm() < options.epsilon {
            break;
        }
    }
    Some(q)
}

/// Sobel gradient at an interior pixel, scaled to grey levels per pixel. The smoothing across
/// the derivative direction is symmetric, so it lowers noise without moving edges.
fn sobel(img: &GrayImage, x: usize, y: usize) -> (f64, f64) {
    let p = |xx: usize, yy: usize| f64::from(img.at(xx, yy));
    let gx = p(x + 1, y - 1) + 2.0 * p(x + 1, y) + p(x + 1, y + 1)
        - p(x - 1, y - 1)
        - 2.0 * p(x - 1, y)
        - p(x - 1, y + 1);
    let gy = p(x - 1, y + 1) + 2.0 * p(x, y + 1) + p(x + 1, y + 1)
        - p(x - 1, y - 1)
        - 2.0 * p(x, y - 1)
        - p(x + 1, y - 1);
    (gx / 8.0, gy / 8.0)
}

/// Gradients on the pixel grid, weights centred on the estimate.
fn refine_pixel_gradients(
    img: &GrayImage,
    start: Point2<f64>,
    hw: usize,
    options: &SubpixelOptions,
) -> Option<Point2<f64>> {
    let (w, h) = (img.width(), img.height());
    let radius = hw as f64;
    let inv = 1.0 / radius;
    let mut q = start;
    for _ in 0..options.max_iterations {
        // Integer pixels whose centre lies within the square window around q; gradients on the
        // pixel grid itself (interpolating first would blur the edges unevenly and bias the
        // answer by the corner's sub-pixel phase).
        let x_lo = (q.x - radius).ceil().max(1.0) as usize;
        let y_lo = (q.y - radius).ceil().max(1.0) as usize;
        let x_hi = ((q.x + radius).floor() as usize).min(w.saturating_sub(2));
        let y_hi = ((q.y + radius).floor() as usize).min(h.saturating_sub(2));
        if x_lo > x_hi || y_lo > y_hi {
            return None;
        }
        let mut a = Matrix2::<f64>::zeros();
        let mut b = Vector2::<f64>::zeros();
        for y in y_lo..=y_hi {
            for x in x_lo..=x_hi {
                let (gx, gy) = sobel(img, x, y);
                let (dx, dy) = (x as f64 - q.x, y as f64 - q.y);
                let weight = (-(dx * dx + dy * dy) * inv * inv).exp();
                accumulate(&mut a, &mut b, (gx, gy), (dx, dy), weight);
            }
        }
        let delta = solve(a, b)?;
        q += delta;
        if (q - start).norm() > radius
            || !(q.x >= 0.0 && q.y >= 0.0 && q.x < w as f64 && q.y < h as f64)
        {
            return None;
        }
        if delta.norm() < options.epsilon {
            break;
        }
    }
    Some(q)
}

/// Refines every corner of a `cols × rows` row-major grid in place. Corners whose refinement
/// fails keep their input position. Returns, per corner, whether it was refined.
pub fn refine_grid(
    img: &GrayImage,
    corners: &mut [Point2<f64>],
    cols: usize,
    rows: usize,
    options: &SubpixelOptions,
) -> Vec<bool> {
    let original = corners.to_vec();
    let at = |r: usize, c: usize| original[r * cols + c];
    let mut refined = vec![false; corners.len()];
    for r in 0..rows {
        for c in 0..cols {
            let p = at(r, c);
            let mut nearest = f64::INFINITY;
            let neighbours = [
                (r.wrapping_sub(1), c),
                (r + 1, c),
                (r, c.wrapping_sub(1)),
                (r, c + 1),
            ];
            for (nr, nc) in neighbours {
                if nr < rows && nc < cols {
                    nearest = nearest.min((at(nr, nc) - p).norm());
                }
            }
            let hw = if options.adapt_to_spacing {
                ((SPACING_FRACTION * nearest).floor() as usize).min(options.max_half_window)
            } else {
                options.max_half_window
            };
            if hw < options.min_half_window {
                continue;
            }
            if let Some(q) = refine_corner(img, p, hw, options) {
                corners[r * cols + c] = q;
                refined[r * cols + c] = true;
            }
        }
    }
    refined
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Renders an X-junction at `(cx, cy)` blurred by a smooth edge profile. The profile
    /// `tanh(1.2·d)` is symmetric, so the true corner is the only consistent answer; sharp,
    /// aliased edges would bias any gradient-based refiner (OpenCV's included).
    fn junction(cx: f64, cy: f64, size: usize) -> GrayImage {
        let mut data = vec![0u8; size * size];
        for y in 0..size {
            for x in 0..size {
                let sx = (1.2 * (x as f64 - cx)).tanh();
                let sy = (1.2 * (y as f64 - cy)).tanh();
                data[y * size + x] = (125.0 + 95.0 * sx * sy).round() as u8;
            }
        }
        GrayImage::from_u8(size, size, &data, "junction").unwrap()
    }

    #[test]
    fn converges_to_true_corner() {
        let truth = Point2::new(15.37, 16.81);
        let img = junction(truth.x, truth.y, 32);
        let start = Point2::new(16.2, 16.0);
        for hw in [3, 5] {
            let q = refine_corner(&img, start, hw, &SubpixelOptions::default()).unwrap();
            assert!((q - truth).norm() < 0.03, "half window {hw}: {q:?}");
        }
        // OpenCV's interpolated scheme has a phase-dependent bias on sharp edges; still close.
        let q = refine_corner(&img, start, 5, &SubpixelOptions::opencv_compatible()).unwrap();
        assert!((q - truth).norm() < 0.1, "interpolated: {q:?}");
    }

    #[test]
    fn flat_patch_is_not_refined() {
        let img = GrayImage::from_u8(20, 20, &[90; 400], "flat").unwrap();
        assert!(refine_corner(
            &img,
            Point2::new(10.0, 10.0),
            4,
            &SubpixelOptions::default()
        )
        .is_none());
    }
}
