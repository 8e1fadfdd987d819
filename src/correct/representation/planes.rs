//! [`Planes`]: a stack of single-channel f32 images, and how events are placed on them.

/// How a real-valued event position is placed on the pixel grid.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Spatial {
    /// All weight on the nearest pixel.
    #[default]
    Nearest,
    /// Bilinear weights on the four surrounding pixels (positions clamped to the image).
    Bilinear,
}

/// `planes` images of `width × height`, plane-major (plane 0's rows, then plane 1's, …).
#[derive(Clone, Debug, PartialEq)]
pub struct Planes {
    pub width: usize,
    pub height: usize,
    pub planes: usize,
    pub data: Vec<f32>,
}

impl Planes {
    pub fn zeros(width: usize, height: usize, planes: usize) -> Self {
        Self {
            width,
            height,
            planes,
            data: vec![0.0; width * height * planes],
        }
    }

    pub fn plane(&self, p: usize) -> &[f32] {
        let n = self.width * self.height;
        &self.data[p * n..(p + 1) * n]
    }

    #[inline]
    pub fn at(&self, p: usize, x: usize, y: usize) -> f32 {
        self.data[(p * self.height + y) * self.width + x]
    }

    /// Adds `value` at real position (x, y) of plane `p`.
    #[inline]
    pub fn splat(&mut self, p: usize, x: f32, y: f32, value: f32, spatial: Spatial) {
        let base = p * self.width * self.height;
        let xm = (self.width - 1) as f32;
        let ym = (self.height - 1) as f32;
        let (x, y) = (x.clamp(0.0, xm), y.clamp(0.0, ym));
        match spatial {
            Spatial::Nearest => {
                let i = base + y.round() as usize * self.width + x.round() as usize;
                self.data[i] += value;
            }
            Spatial::Bilinear => {
                let (x0, y0) = (x as usize, y as usize);
                let (fx, fy) = (x - x0 as f32, y - y0 as f32);
                let x1 = (x0 + 1).min(self.width - 1);
                let y1 = (y0 + 1).min(self.height - 1);
                let w = self.width;
                self.data[base + y0 * w + x0] += value * (1.0 - fx) * (1.0 - fy);
                self.data[base + y0 * w + x1] += value * fx * (1.0 - fy);
                self.data[base + y1 * w + x0] += value * (1.0 - fx) * fy;
                self.data[base + y1 * w + x1] += value * fx * fy;
            }
        }
    }
}
