//! Helpers shared by the integration tests: locating the shared data, a seeded generator, and
//! a synthetic chessboard renderer.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use evshutter_calibration::{Camera, CameraMatrix, Distortion, GrayImage, Homography};
use nalgebra::{Matrix3, Point2, Rotation3, Vector3};

/// `../../shared/data` from this crate, or `None` (with a message) when it is absent, so that
/// the golden tests skip instead of failing on machines without the data.
pub fn data_dir(test: &str) -> Option<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data");
    if dir.is_dir() {
        Some(dir)
    } else {
        println!("SKIP {test}: shared data not found at {}", dir.display());
        None
    }
}

/// The crate's own generator (`src/rng.rs`, private to the library), included here.
#[path = "../../src/rng.rs"]
mod rng;

/// The crate's SplitMix64 with Box–Muller normals: deterministic noise for tests.
pub struct Rng(rng::SplitMix64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Self(rng::SplitMix64::new(seed))
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0.next_u64()
    }

    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        self.0.next_f64()
    }

    /// Standard normal.
    pub fn normal(&mut self) -> f64 {
        let u1 = self.unit().max(1e-300);
        let u2 = self.unit();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// A synthetic board: `cols × rows` inner corners, squares of `square_px` board units, one
/// extra row/column of squares all round and a white margin; mapped into the image by
/// `board_to_image` (board units → pixels).
pub struct BoardScene {
    pub cols: usize,
    pub rows: usize,
    pub board_to_image: Homography,
    pub width: usize,
    pub height: usize,
    pub dark: f64,
    pub light: f64,
    pub background: f64,
    pub blur_sigma: f64,
    pub noise_sigma: f64,
}

impl BoardScene {
    /// Board-unit coordinates of inner corner (r, c), with one board unit per square.
    pub fn corner(&self, r: usize, c: usize) -> Point2<f64> {
        Point2::new(c as f64 + 1.0, r as f64 + 1.0)
    }

    /// True pixel positions of the inner corners, row-major.
    pub fn true_corners(&self) -> Vec<Point2<f64>> {
        (0..self.rows)
            .flat_map(|r| (0..self.cols).map(move |c| (r, c)))
            .map(|(r, c)| self.board_to_image.map(self.corner(r, c)).unwrap())
            .collect()
    }

    /// Grey value of the scene at a board-plane point. Square (0, 0), the outer one at the
    /// top-left, is dark.
    pub fn shade(&self, p: Point2<f64>) -> f64 {
        let (sq_w, sq_h) = ((self.cols + 1) as f64, (self.rows + 1) as f64);
        if p.x < 0.0 || p.y < 0.0 || p.x >= sq_w || p.y >= sq_h {
            let margin = 0.6;
            if p.x >= -margin && p.y >= -margin && p.x < sq_w + margin && p.y < sq_h + margin {
                return self.light;
            }
            return self.background;
        }
        let parity = (p.x.floor() as i64 + p.y.floor() as i64) % 2;
        if parity == 0 {
            self.dark
        } else {
            self.light
        }
    }

    /// Renders with 4×4 supersampling, a Gaussian blur and Gaussian noise.
    pub fn render(&self, seed: u64) -> GrayImage {
        self.render_through(seed, 4, Some)
    }

    /// Renders as seen through a lens: each of `samples`² sub-pixel positions per pixel goes
    /// through `to_pinhole` (the lens's undistortion; `None`: off the lens) to its ideal-pinhole
    /// position and is looked up on the board; then a Gaussian blur and Gaussian noise.
    pub fn render_through(
        &self,
        seed: u64,
        samples: usize,
        to_pinhole: impl Fn(Point2<f64>) -> Option<Point2<f64>>,
    ) -> GrayImage {
        let (w, h) = (self.width, self.height);
        let inv = self
            .board_to_image
            .inverse()
            .expect("an invertible board map");
        let n = samples as f64;
        let mut img = vec![0.0f64; w * h];
        for y in 0..h {
            for x in 0..w {
                let mut acc = 0.0;
                for sy in 0..samples {
                    for sx in 0..samples {
                        let px = x as f64 + (sx as f64 + 0.5) / n - 0.5;
                        let py = y as f64 + (sy as f64 + 0.5) / n - 0.5;
                        acc += match to_pinhole(Point2::new(px, py)).map(|p| inv.map(p)) {
                            Some(Ok(b)) => self.shade(b),
                            _ => self.background,
                        };
                    }
                }
                img[y * w + x] = acc / (n * n);
            }
        }
        let img = blur(&img, w, h, self.blur_sigma);
        let mut rng = Rng::new(seed);
        let bytes: Vec<u8> = img
            .iter()
            .map(|&v| {
                (v + self.noise_sigma * rng.normal())
                    .round()
                    .clamp(0.0, 255.0) as u8
            })
            .collect();
        GrayImage::from_u8(w, h, &bytes, format!("synthetic {w}×{h} (seed {seed})")).unwrap()
    }
}

/// Separable Gaussian blur with clamped borders.
pub fn blur(img: &[f64], w: usize, h: usize, sigma: f64) -> Vec<f64> {
    if sigma <= 0.0 {
        return img.to_vec();
    }
    let radius = (3.0 * sigma).ceil() as isize;
    let kernel: Vec<f64> = (-radius..=radius)
        .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp())
        .collect();
    let norm: f64 = kernel.iter().sum();
    let pass = |src: &[f64], horizontal: bool| {
        let mut out = vec![0.0; w * h];
        for y in 0..h {
            for x in 0..w {
                let mut acc = 0.0;
                for (k, wk) in kernel.iter().enumerate() {
                    let o = k as isize - radius;
                    let (xx, yy) = if horizontal {
                        ((x as isize + o).clamp(0, w as isize - 1) as usize, y)
                    } else {
                        (x, (y as isize + o).clamp(0, h as isize - 1) as usize)
                    };
                    acc += wk * src[yy * w + xx];
                }
                out[y * w + x] = acc / norm;
            }
        }
        out
    };
    pass(&pass(img, true), false)
}

/// Eight poses of a 9×6 board (rotation angles in rad, translation in squares), centred on the
/// optical axis 12–14 squares away and tilted up to 0.4 rad, so it reaches where a lens bends
/// it; `extra` adds more.
pub const BOARD_POSES: [(f64, f64, f64, f64, f64, f64); 8] = [
    (0.35, 0.0, 0.0, 0.0, 0.0, 13.0),
    (-0.35, 0.1, 0.05, 0.5, 0.3, 13.0),
    (0.0, 0.4, 0.0, -0.5, 0.0, 13.5),
    (0.1, -0.4, -0.1, 0.3, -0.4, 13.0),
    (0.3, 0.3, 0.1, 0.0, 0.0, 14.0),
    (-0.3, -0.3, 0.0, 0.0, 0.2, 14.0),
    (0.2, -0.2, 0.3, 0.0, 0.0, 12.5),
    (-0.2, 0.25, -0.2, 0.2, 0.2, 13.0),
];

/// The board-unit (one square) to ideal-pinhole homography `K [r1 r2 t]` of each pose, for a
/// camera matrix `k`; the board's corners at 1..=9 × 1..=6 centred on the axis.
pub fn posed_boards(k: Matrix3<f64>, poses: &[(f64, f64, f64, f64, f64, f64)]) -> Vec<Homography> {
    let centre = Matrix3::new(1.0, 0.0, -5.0, 0.0, 1.0, -3.5, 0.0, 0.0, 1.0);
    poses
        .iter()
        .map(|&(rx, ry, rz, tx, ty, tz)| {
            let m = *Rotation3::from_euler_angles(rx, ry, rz).matrix();
            let rt = Matrix3::from_columns(&[
                m.column(0).into_owned(),
                m.column(1).into_owned(),
                Vector3::new(tx, ty, tz),
            ]);
            Homography::from_matrix(k * rt * centre).unwrap()
        })
        .collect()
}

/// A lens with square pixels (fx = fy) and radial distortion `k1` alone.
pub fn radial_lens(f: f64, cx: f64, cy: f64, k1: f64) -> Camera {
    Camera {
        matrix: CameraMatrix {
            fx: f,
            fy: f,
            cx,
            cy,
        },
        distortion: Distortion::from_array([k1, 0.0, 0.0, 0.0, 0.0]),
    }
}

/// The 9×6 board at `board_to_image` in a `width`×`height` image, dark 35 on light 215 over a
/// 120 background, blurred by `blur_sigma`, with noise of σ 2.
pub fn board_9x6(
    board_to_image: Homography,
    width: usize,
    height: usize,
    blur_sigma: f64,
) -> BoardScene {
    BoardScene {
        cols: 9,
        rows: 6,
        board_to_image,
        width,
        height,
        dark: 35.0,
        light: 215.0,
        background: 120.0,
        blur_sigma,
        noise_sigma: 2.0,
    }
}

/// Where `lens` puts the scene's inner corners (the true pinhole corners, distorted).
pub fn corners_through(scene: &BoardScene, lens: &Camera) -> Vec<Point2<f64>> {
    scene
        .true_corners()
        .into_iter()
        .map(|p| lens.distort_pixel(p))
        .collect()
}
