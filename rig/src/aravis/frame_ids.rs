//! Frame ids that only ever increase, from counters that wrap.
//!
//! GigE Vision 1.x block ids are 16 bits and skip 0 (…, 65534, 65535, 1, 2, …); Aravis's fake
//! cameras start at 65401 on purpose to exercise exactly that. Trigger sync needs strictly
//! increasing ids, and a gap in them is the count of lost frames, so the raw ids are unwrapped
//! here. Counters without a wrap (USB3 Vision, ChunkFrameID) pass through; one that goes
//! backwards there means acquisition restarted.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FrameIdTracker {
    /// Largest raw id before the counter wraps to 1 (`None`: it does not wrap).
    wrap: Option<u64>,
    last: Option<(u64, u64)>,
}

/// The largest 16-bit GigE Vision block id.
pub const GVSP_BLOCK_ID_MAX: u64 = 65_535;

impl FrameIdTracker {
    pub fn new(wrap: Option<u64>) -> Self {
        Self { wrap, last: None }
    }

    /// The unwrapped id of `raw` and the frames skipped since the previous one.
    pub fn next(&mut self, raw: u64) -> (u64, u64) {
        let (id, lost) = match self.last {
            None => (raw, 0),
            Some((last_raw, last_id)) => {
                let step = if raw > last_raw {
                    raw - last_raw
                } else {
                    match self.wrap {
                        // Wrapped past the maximum back to 1 (0 is never used).
                        Some(max) if raw >= 1 && last_raw > max / 2 => (max - last_raw) + raw,
                        // A restart (or a repeated id): continue without inventing losses.
                        _ => 1,
                    }
                };
                (last_id + step, step - 1)
            }
        };
        self.last = Some((raw, id));
        (id, lost)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gige_block_ids_unwrap_past_65535() {
        let mut t = FrameIdTracker::new(Some(GVSP_BLOCK_ID_MAX));
        assert_eq!(t.next(65_534), (65_534, 0));
        assert_eq!(t.next(65_535), (65_535, 0));
        assert_eq!(t.next(1), (65_536, 0), "65535 → 1 is one step");
        assert_eq!(t.next(4), (65_539, 2));
        let mut t = FrameIdTracker::new(Some(GVSP_BLOCK_ID_MAX));
        t.next(65_530);
        assert_eq!(t.next(2), (65_537, 6), "65531..65535 and 1 were lost");
    }

    #[test]
    fn plain_counters_pass_through_and_restarts_lose_nothing() {
        let mut t = FrameIdTracker::new(None);
        assert_eq!(t.next(100), (100, 0));
        assert_eq!(t.next(103), (103, 2));
        assert_eq!(t.next(0), (104, 0), "acquisition restarted");
        assert_eq!(t.next(1), (105, 0));
    }
}
