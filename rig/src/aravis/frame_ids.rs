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

/// Frame ids and losses from a stream's buffers.
///
/// A buffer Aravis completes with an error keeps the frame id of its *previous* fill (Aravis
/// 0.8.26 sets the id only when a frame's leader arrives intact), so its id is never read:
/// taking it would look like a restart, and the next good frame would jump by about the pool
/// size — false "dropped frames" after every failed USB transfer. The failed frame is counted
/// once, by the gap it leaves in the good frames' ids.
///
/// Where the camera sends `ChunkFrameID` (its own 64-bit frame counter), gaps are counted in it:
/// it also counts frames the camera dropped before they reached the transport, which the
/// transport's block ids do not see. The frame id handed out stays the unwrapped block id.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FrameAccounting {
    block: FrameIdTracker,
    chunk: FrameIdTracker,
    failed: u64,
}

impl FrameAccounting {
    /// `block_wrap`: the transport's block-id maximum (GigE 16-bit, `None` for USB3 Vision).
    pub fn new(block_wrap: Option<u64>) -> Self {
        Self {
            block: FrameIdTracker::new(block_wrap),
            chunk: FrameIdTracker::new(None),
            failed: 0,
        }
    }

    /// A buffer completed with an error (or without an image): counted, its ids not read.
    pub fn failed(&mut self) {
        self.failed += 1;
    }

    /// Buffers that failed so far.
    pub fn failed_buffers(&self) -> u64 {
        self.failed
    }

    /// A good buffer: its unwrapped id and how many frames are missing before it.
    pub fn good(&mut self, block_id: u64, chunk_frame_id: Option<u64>) -> (u64, u64) {
        let (id, block_gap) = self.block.next(block_id);
        match chunk_frame_id {
            Some(c) => {
                let had_chunk = self.chunk.last.is_some();
                let (_, chunk_gap) = self.chunk.next(c);
                (id, if had_chunk { chunk_gap } else { block_gap })
            }
            None => (id, block_gap),
        }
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

    #[test]
    fn a_failed_buffer_between_good_ones_keeps_the_ids_right() {
        // Recorded pattern (USB3 Vision, pool of 16): frames 100 and 101 arrive, the transfer
        // of frame 102 fails and its buffer still says 86 (its previous fill), 103 arrives.
        let mut a = FrameAccounting::new(None);
        assert_eq!(a.good(100, None), (100, 0));
        assert_eq!(a.good(101, None), (101, 0));
        a.failed();
        assert_eq!(a.good(103, None), (103, 1), "one frame lost, no jump");
        assert_eq!(a.good(104, None), (104, 0));
        assert_eq!(a.failed_buffers(), 1);
        // What taking the failed buffer's id did: a "restart" to 102, then 103 - 86 = 17 steps.
        let mut old = FrameIdTracker::new(None);
        old.next(100);
        old.next(101);
        old.next(86);
        assert_eq!(old.next(103), (119, 16), "the false drop the fix removes");
    }

    #[test]
    fn chunk_frame_ids_count_drops_inside_the_camera() {
        // Block ids are consecutive (the transport lost nothing) but the camera's own counter
        // skipped two frames (dropped inside the camera).
        let mut a = FrameAccounting::new(Some(GVSP_BLOCK_ID_MAX));
        assert_eq!(a.good(7, Some(1_000)), (7, 0));
        assert_eq!(a.good(8, Some(1_001)), (8, 0));
        assert_eq!(a.good(9, Some(1_004)), (9, 2));
        // Without chunks the block ids decide.
        assert_eq!(a.good(11, None), (11, 1));
    }
}
