//! Row times at real-valued frame rows.
use crate::timing::RowTiming;

/// Each frame row's mid-exposure time, tabulated once, and the time at a real-valued row.
///
/// An event mapped through a homography lands between two rows; it is given the mid-exposure
/// time interpolated between them (rounded to the microsecond). At integer rows — always, for
/// the identity alignment — this is exactly [`RowTiming::row_mid_us`], so FnF agrees to the
/// microsecond with the renderer that made the RS image.
#[derive(Clone, Debug, PartialEq)]
pub struct RowClock {
    mids: Vec<i64>,
    exposure_us: i64,
    timing: RowTiming,
}

impl RowClock {
    pub fn new(timing: &RowTiming) -> Self {
        Self {
            mids: (0..timing.height).map(|y| timing.row_mid_us(y)).collect(),
            exposure_us: timing.exposure_us,
            timing: *timing,
        }
    }

    pub fn timing(&self) -> &RowTiming {
        &self.timing
    }

    pub fn height(&self) -> usize {
        self.mids.len()
    }

    /// Mid-exposure of integer row `y`.
    #[inline(always)]
    pub fn mid(&self, y: usize) -> i64 {
        self.mids[y]
    }

    /// Mid-exposure at real row `y` (clamped to the image).
    #[inline(always)]
    pub fn mid_at(&self, y: f32) -> i64 {
        let last = self.mids.len() - 1;
        let y = y.clamp(0.0, last as f32);
        let y0 = y as usize;
        let f = y - y0 as f32;
        if f == 0.0 || y0 == last {
            return self.mids[y0];
        }
        let (a, b) = (self.mids[y0], self.mids[y0 + 1]);
        // b ≥ a (rows are time-ordered): +0.5 and truncation round without a libm call.
        a + ((b - a) as f32 * f + 0.5) as i64
    }

    pub fn exposure_us(&self) -> i64 {
        self.exposure_us
    }

    /// Exposure window `[start, end)` of a row whose mid-exposure is `mid`.
    #[inline(always)]
    pub fn window(&self, mid: i64) -> (i64, i64) {
        let start = mid - self.exposure_us / 2;
        (start, start + self.exposure_us)
    }

    /// The times a reference time may take: from the first row's exposure start to the last
    /// row's exposure end, both included (for a sharp image, the first to the last row's
    /// mid-exposure). Outside it a "GS image of this frame" would be an extrapolation.
    pub fn t_ref_window(&self) -> (i64, i64) {
        let (start, _) = self.window(self.mids[0]);
        let (_, end) = self.window(*self.mids.last().expect("at least one row"));
        (start, end)
    }

    /// Time span `[lo, hi)` holding every event FnF can keep for `t_ref`.
    pub fn fnf_span(&self, t_ref: i64) -> (i64, i64) {
        let first = self.mids[0];
        let last = *self.mids.last().expect("at least one row");
        (first.min(t_ref), last.max(t_ref))
    }

    /// Time span `[lo, hi)` holding every event inside some row's exposure.
    pub fn exposure_span(&self) -> (i64, i64) {
        let (start, _) = self.window(self.mids[0]);
        let (_, end) = self.window(*self.mids.last().expect("at least one row"));
        (start, end)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolates_between_rows() {
        let t = RowTiming::new(4, 1000, 30, 6).unwrap();
        let c = RowClock::new(&t);
        assert_eq!((c.mid(0), c.mid(1), c.mid(3)), (1000, 1010, 1030));
        assert_eq!(c.mid_at(1.0), 1010);
        assert_eq!(c.mid_at(1.25), 1013); // 1010 + 2.5 rounded away from zero
        assert_eq!(c.mid_at(-0.4), 1000);
        assert_eq!(c.mid_at(3.4), 1030);
        assert_eq!(c.window(1010), (1007, 1013));
        assert_eq!(c.t_ref_window(), (997, 1033));
        assert_eq!(c.fnf_span(1020), (1000, 1030));
        assert_eq!(c.fnf_span(1033), (1000, 1033));
    }
}
