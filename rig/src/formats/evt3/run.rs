//! What the two block decoders (AVX-512 and SSE2) share: the decoder state a run of blocks starts
//! from, and the columns it appends to.
#![cfg(target_arch = "x86_64")]

use super::word;
use crate::events::EventBuffer;
use crate::formats::common::DecodeStats;

/// The per-word decoder's state when a run of blocks takes over.
#[derive(Clone, Copy, Debug)]
pub(super) struct RunStart {
    pub y: u16,
    pub high: u32,
    pub low: u32,
    pub loops: i64,
    /// The geometry, within the 11-bit address space.
    pub width: u16,
    pub height: u16,
}

impl RunStart {
    /// `loops·2²⁴ + high·2¹² − 0x6000`: added to a whole TIME_LOW word (`0x6000 | low`), the
    /// time. The block decoders keep TIME_LOW words as they are, so the type is not masked off.
    pub fn time_base(&self) -> i64 {
        time_base(self.loops, self.high)
    }
}

/// [`RunStart::time_base`] for a loop count and TIME_HIGH.
#[inline(always)]
pub(super) fn time_base(loops: i64, high: u32) -> i64 {
    (loops << 24) + ((high as i64) << 12) - ((word::TIME_LOW as i64) << 12)
}

/// The columns a run writes to: their data pointers and length, held for the whole run (stores
/// through raw pointers may alias anything, so a length kept in the buffer would be written back
/// after every block). Events are written past the length and count only once it moves.
pub(super) struct RunOutput {
    pub x: *mut u16,
    pub y: *mut u16,
    pub t: *mut i64,
    pub on: *mut bool,
    pub len: usize,
}

impl RunOutput {
    /// # Safety
    /// `events` must not be touched until [`RunOutput::finish`], and its columns must have the
    /// capacity the run writes into.
    #[inline(always)]
    pub unsafe fn new(events: &mut EventBuffer) -> Self {
        Self {
            x: events.x.as_mut_ptr(),
            y: events.y.as_mut_ptr(),
            t: events.t.as_mut_ptr(),
            on: events.on.as_mut_ptr(),
            len: events.len(),
        }
    }

    /// Sets the columns' length and counts the run's CD events in `stats`.
    ///
    /// # Safety
    /// `events` must be the buffer the run started with.
    #[inline(always)]
    pub unsafe fn finish(&self, events: &mut EventBuffer, stats: &mut DecodeStats) {
        stats.cd_events += (self.len - events.len()) as u64;
        events.x.set_len(self.len);
        events.y.set_len(self.len);
        events.t.set_len(self.len);
        events.on.set_len(self.len);
    }
}
