//! Textured image pairs with exact optical flow, for the flow tests, the interpolation tests and
//! `bench-flow`: a textured plane under a known similarity motion (optionally with a
//! rectangle translating in front of it), rendered analytically (no resampling), so the true
//! flow is exact and the endpoint error measures the estimator alone.
use super::FlowField;
use crate::image::{FloatImage, Transfer};

/// A smooth, aperiodic grey texture: a sum of plane waves with random orientations and
/// periods from 6 to 120 px (low frequencies guide the coarse levels, high ones give detail).
#[derive(Clone, Debug)]
pub struct WaveTexture {
    waves: Vec<[f32; 4]>, // kx, ky, phase, amplitude
}

impl WaveTexture {
    /// `count` waves drawn deterministically from `seed`.
    pub fn new(seed: u64, count: usize) -> Self {
        let mut s = seed.wrapping_mul(evshutter_rig::rng::GOLDEN_GAMMA) | 1;
        let mut next = move || {
            // xorshift64*: deterministic across platforms, no dependency.
            s ^= s >> 12;
            s ^= s << 25;
            s ^= s >> 27;
            (s.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 40) as f32 / (1u64 << 24) as f32
        };
        let waves = (0..count)
            .map(|_| {
                let angle = next() * std::f32::consts::TAU;
                // Log-uniform period in [6, 120] px.
                let period = 6.0 * 20f32.powf(next());
                let k = std::f32::consts::TAU / period;
                // Amplitude falls gently with frequency, like natural images.
                let amp = 0.18 * (period / 120.0).powf(0.35);
                [
                    k * angle.cos(),
                    k * angle.sin(),
                    next() * std::f32::consts::TAU,
                    amp,
                ]
            })
            .collect();
        Self { waves }
    }

    /// Encoded (sRGB-like) value at a real position, clamped to 0.02..0.98.
    pub fn eval(&self, x: f32, y: f32) -> f32 {
        let mut s = 0.5;
        for w in &self.waves {
            s += w[3] * (w[0] * x + w[1] * y + w[2]).sin();
        }
        s.clamp(0.02, 0.98)
    }
}

/// A similarity motion about the image centre: rotation `angle` (radians), scale, then
/// translation (px). Frame 1 shows the texture point `A⁻¹(y)` at pixel y, so F_0→1(x) = A(x) − x.
#[derive(Clone, Copy, Debug)]
pub struct Similarity {
    pub angle: f32,
    pub scale: f32,
    pub tx: f32,
    pub ty: f32,
}

impl Similarity {
    fn apply(&self, cx: f32, cy: f32, x: f32, y: f32) -> (f32, f32) {
        let (s, c) = self.angle.sin_cos();
        let (dx, dy) = (x - cx, y - cy);
        (
            cx + self.scale * (c * dx - s * dy) + self.tx,
            cy + self.scale * (s * dx + c * dy) + self.ty,
        )
    }

    fn invert(&self, cx: f32, cy: f32, x: f32, y: f32) -> (f32, f32) {
        let (s, c) = self.angle.sin_cos();
        let (dx, dy) = (
            (x - self.tx - cx) / self.scale,
            (y - self.ty - cy) / self.scale,
        );
        (cx + c * dx + s * dy, cy - s * dx + c * dy)
    }
}

/// Frames 0 and 1 (linear light, grey), the true F_0→1, and a mask of the pixels whose
/// destination stays at least 2 px inside frame 1 (the only ones with a defined answer).
pub fn similarity_pair(
    texture: &WaveTexture,
    width: usize,
    height: usize,
    motion: Similarity,
) -> (FloatImage, FloatImage, FlowField, Vec<bool>) {
    let (cx, cy) = ((width - 1) as f32 / 2.0, (height - 1) as f32 / 2.0);
    let render = |f: &dyn Fn(f32, f32) -> (f32, f32)| {
        FloatImage::from_fn(width, height, 1, |x, y, p| {
            let (sx, sy) = f(x as f32, y as f32);
            p[0] = Transfer::Srgb.to_linear(texture.eval(sx, sy));
        })
        .expect("non-empty size")
    };
    let i0 = render(&|x, y| (x, y));
    let i1 = render(&|x, y| motion.invert(cx, cy, x, y));
    let truth = FlowField::from_fn(width, height, |x, y| {
        let (ax, ay) = motion.apply(cx, cy, x as f32, y as f32);
        (ax - x as f32, ay - y as f32)
    });
    let mask = (0..width * height)
        .map(|i| {
            let (x, y) = ((i % width) as f32, (i / width) as f32);
            let (ax, ay) = motion.apply(cx, cy, x, y);
            ax >= 2.0 && ay >= 2.0 && ax <= width as f32 - 3.0 && ay <= height as f32 - 3.0
        })
        .collect();
    (i0, i1, truth, mask)
}

/// A two-layer scene: the background under `background` motion and, in front of it, an
/// axis-aligned rectangle `[x0, x1) × [y0, y1)` (frame-0 position) with its own texture
/// translated by `(fx, fy)`. Returns frames 0 and 1, the true F_0→1 and the mask of frame-0
/// pixels that stay visible and inside frame 1 (background pixels the rectangle covers in
/// frame 1 have no answer).
#[allow(clippy::too_many_arguments)]
pub fn layered_pair(
    back: &WaveTexture,
    front: &WaveTexture,
    width: usize,
    height: usize,
    background: Similarity,
    rect: (f32, f32, f32, f32),
    fx: f32,
    fy: f32,
) -> (FloatImage, FloatImage, FlowField, Vec<bool>) {
    let (cx, cy) = ((width - 1) as f32 / 2.0, (height - 1) as f32 / 2.0);
    let (x0, y0, x1, y1) = rect;
    let in_rect = |x: f32, y: f32, dx: f32, dy: f32| {
        x >= x0 + dx && x < x1 + dx && y >= y0 + dy && y < y1 + dy
    };
    let render = |t: f32| {
        FloatImage::from_fn(width, height, 1, |x, y, p| {
            let (x, y) = (x as f32, y as f32);
            let v = if in_rect(x, y, t * fx, t * fy) {
                front.eval(x - t * fx, y - t * fy)
            } else if t == 0.0 {
                back.eval(x, y)
            } else {
                let (sx, sy) = background.invert(cx, cy, x, y);
                back.eval(sx, sy)
            };
            p[0] = Transfer::Srgb.to_linear(v);
        })
        .expect("non-empty size")
    };
    let (i0, i1) = (render(0.0), render(1.0));
    let mut truth = FlowField::zeros(width, height);
    let mut mask = vec![false; width * height];
    for y in 0..height {
        for x in 0..width {
            let (xf, yf) = (x as f32, y as f32);
            let i = y * width + x;
            let (ax, ay, visible) = if in_rect(xf, yf, 0.0, 0.0) {
                (xf + fx, yf + fy, true)
            } else {
                let (ax, ay) = background.apply(cx, cy, xf, yf);
                (ax, ay, !in_rect(ax, ay, fx, fy))
            };
            truth.u[i] = ax - xf;
            truth.v[i] = ay - yf;
            mask[i] = visible
                && ax >= 2.0
                && ay >= 2.0
                && ax <= width as f32 - 3.0
                && ay <= height as f32 - 3.0;
        }
    }
    (i0, i1, truth, mask)
}
