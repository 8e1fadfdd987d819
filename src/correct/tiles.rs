//! The tile grid that skipping and motion estimation work on.

/// Square tiles of `size` pixels over a `width × height` frame (the last row/column of tiles
/// may be smaller).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Tiling {
    pub width: usize,
    pub height: usize,
    pub size: usize,
    pub cols: usize,
    pub rows: usize,
    /// log2 of `size` when it is a power of two: tile lookups in per-event loops then shift
    /// instead of dividing.
    shift: Option<u32>,
}

impl Tiling {
    pub fn new(width: usize, height: usize, size: usize) -> Self {
        let size = size.max(1);
        Self {
            width,
            height,
            size,
            cols: width.div_ceil(size),
            rows: height.div_ceil(size),
            shift: size.is_power_of_two().then(|| size.trailing_zeros()),
        }
    }

    pub fn count(&self) -> usize {
        self.cols * self.rows
    }

    /// Tile of integer pixel (x, y).
    #[inline(always)]
    pub fn of(&self, x: usize, y: usize) -> usize {
        match self.shift {
            Some(s) => (y >> s) * self.cols + (x >> s),
            None => (y / self.size) * self.cols + x / self.size,
        }
    }

    /// Pixel ranges `(x0..x1, y0..y1)` of tile `i`.
    pub fn bounds(&self, i: usize) -> (std::ops::Range<usize>, std::ops::Range<usize>) {
        let (tx, ty) = (i % self.cols, i / self.cols);
        let x0 = tx * self.size;
        let y0 = ty * self.size;
        (
            x0..(x0 + self.size).min(self.width),
            y0..(y0 + self.size).min(self.height),
        )
    }

    /// Centre of tile `(tx, ty)` in pixel coordinates.
    pub fn centre(&self, tx: usize, ty: usize) -> (f32, f32) {
        let (xs, ys) = self.bounds(ty * self.cols + tx);
        (
            (xs.start + xs.end - 1) as f32 / 2.0,
            (ys.start + ys.end - 1) as f32 / 2.0,
        )
    }
}
