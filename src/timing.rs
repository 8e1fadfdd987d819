//! Rolling-shutter row timing on the event clock.
//!
//! Conventions (the paper's Sec. 3.1, with integer microseconds):
//! - row `y` of an RS image is exposed over `[start_y, start_y + exposure_us)`, with its
//!   mid-exposure time `t_y` = `row_mid_us(y)`;
//! - `t_0` = `first_row_mid_us`, and `t_{H-1}` = `t_0 + readout_us`: the *readout* is the time
//!   between the mid-exposures of the first and the last row (the paper's t_H);
//! - row times are rounded to whole microseconds (`t_0 + round(y·readout/(H−1))`), so events,
//!   rows and renderers agree exactly on which microsecond a row belongs to.
//!
//! A global-shutter image is the special case `readout_us = 0`.

/// Row timing that cannot describe an image.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TimingError {
    #[error("height {0}: an image has at least one row")]
    NoRows(u32),
    #[error("readout_us {0}: the readout cannot be negative")]
    NegativeReadout(i64),
    #[error("exposure_us {0}: the exposure cannot be negative")]
    NegativeExposure(i64),
    #[error("first_row_mid_us {0}: beyond ±2^60 µs")]
    TimeRange(i64),
}

/// When each row of one RS (or GS) image was exposed, on the event clock.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct RowTiming {
    /// Rows in the image.
    pub height: u32,
    /// Mid-exposure of row 0, µs.
    pub first_row_mid_us: i64,
    /// Mid-exposure of the last row minus that of row 0, µs (0 for a global shutter).
    pub readout_us: i64,
    /// Exposure time of every row, µs (0 for an instantaneous, sharp image).
    pub exposure_us: i64,
}

impl RowTiming {
    pub fn new(
        height: u32,
        first_row_mid_us: i64,
        readout_us: i64,
        exposure_us: i64,
    ) -> Result<Self, TimingError> {
        if height == 0 {
            return Err(TimingError::NoRows(height));
        }
        if readout_us < 0 {
            return Err(TimingError::NegativeReadout(readout_us));
        }
        if exposure_us < 0 {
            return Err(TimingError::NegativeExposure(exposure_us));
        }
        if first_row_mid_us.unsigned_abs() > 1 << 60 || readout_us > 1 << 60 {
            return Err(TimingError::TimeRange(first_row_mid_us));
        }
        Ok(Self {
            height,
            first_row_mid_us,
            readout_us,
            exposure_us,
        })
    }

    /// Global shutter: every row at `mid_us`.
    pub fn global(height: u32, mid_us: i64, exposure_us: i64) -> Result<Self, TimingError> {
        Self::new(height, mid_us, 0, exposure_us)
    }

    /// Mid-exposure time of row `y`, µs (`t_y`).
    #[inline]
    pub fn row_mid_us(&self, y: u32) -> i64 {
        if self.height <= 1 || self.readout_us == 0 {
            return self.first_row_mid_us;
        }
        let den = (self.height - 1) as i128;
        let num = y as i128 * self.readout_us as i128;
        self.first_row_mid_us + ((2 * num + den) / (2 * den)) as i64
    }

    /// Exposure window `[start, end)` of row `y`, µs; `start = t_y − ⌊exposure/2⌋`.
    #[inline]
    pub fn row_window_us(&self, y: u32) -> (i64, i64) {
        let start = self.row_mid_us(y) - self.exposure_us / 2;
        (start, start + self.exposure_us)
    }

    /// Mid-exposure of the last row.
    pub fn last_row_mid_us(&self) -> i64 {
        self.first_row_mid_us + self.readout_us
    }

    /// Mid-exposure of the central row — the paper's usual t_ref (t_H / 2).
    pub fn middle_mid_us(&self) -> i64 {
        self.row_mid_us((self.height - 1) / 2)
    }

    /// The span of event time any row's exposure covers: `[first start, last end)`.
    pub fn span_us(&self) -> (i64, i64) {
        let (s, _) = self.row_window_us(0);
        let (_, e) = self.row_window_us(self.height - 1);
        (s, e)
    }

    /// The row whose mid-exposure is closest to `t_us` (clamped to the image).
    pub fn row_at(&self, t_us: i64) -> u32 {
        if self.readout_us == 0 || self.height <= 1 {
            return 0;
        }
        let rel = (t_us - self.first_row_mid_us) as f64 / self.readout_us as f64;
        (rel * (self.height - 1) as f64)
            .round()
            .clamp(0.0, (self.height - 1) as f64) as u32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_span_the_readout_exactly() {
        let t = RowTiming::new(625, 1_000_000, 6_000, 2_000).unwrap();
        assert_eq!(t.row_mid_us(0), 1_000_000);
        assert_eq!(t.row_mid_us(624), 1_006_000);
        assert_eq!(t.row_mid_us(312), 1_003_000);
        // y·6000/624 = 9.615… µs per row, rounded.
        assert_eq!(t.row_mid_us(1), 1_000_010);
        assert_eq!(t.row_window_us(0), (999_000, 1_001_000));
        assert_eq!(t.span_us(), (999_000, 1_007_000));
        assert_eq!(t.row_at(1_003_001), 312);
        assert_eq!(t.row_at(0), 0);
        assert_eq!(t.row_at(i64::MAX / 4), 624);
        for y in 1..625 {
            assert!(t.row_mid_us(y) >= t.row_mid_us(y - 1));
        }
    }

    #[test]
    fn bad_timing_is_rejected() {
        assert!(RowTiming::new(0, 0, 0, 0).is_err());
        assert!(RowTiming::new(10, 0, -1, 0).is_err());
        assert!(RowTiming::new(10, 0, 1, -1).is_err());
        let far = RowTiming::new(10, 1 << 40, 9_000, 0).unwrap();
        assert_eq!(far.row_mid_us(9), (1 << 40) + 9_000);
        let g = RowTiming::global(5, 77, 3).unwrap();
        assert_eq!(g.row_mid_us(4), 77);
    }
}
