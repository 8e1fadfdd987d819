//! V4L2 buffer timestamps → a frame's row-0 exposure start and completion time.
//!
//! A driver stamps a buffer on CLOCK_MONOTONIC (`V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC`) at one of
//! two moments, which `V4L2_BUF_FLAG_TSTAMP_SRC_*` names: the start of exposure (`SOE`, what UVC
//! reports) or the end of the frame (`EOF`, the default: the last row has been read out). With
//! the rolling shutter's timing (row `y` exposed over `[start + y·readout/(H−1), +exposure)`,
//! `readout` = first to last row mid-exposure), the last row's exposure ends
//! `exposure + readout` after row 0's starts. The sequence stores row 0's exposure start as the
//! frame's device time, so both stamps land on the same instant of the frame.

/// `V4L2_BUF_FLAG_TIMESTAMP_MASK` and its clock values.
pub const TIMESTAMP_MASK: u32 = 0xE000;
pub const TIMESTAMP_UNKNOWN: u32 = 0x0000;
pub const TIMESTAMP_MONOTONIC: u32 = 0x2000;
pub const TIMESTAMP_COPY: u32 = 0x4000;
/// `V4L2_BUF_FLAG_TSTAMP_SRC_MASK` and its sources.
pub const TSTAMP_SRC_MASK: u32 = 0x7_0000;
pub const TSTAMP_SRC_EOF: u32 = 0x0_0000;
pub const TSTAMP_SRC_SOE: u32 = 0x1_0000;
/// `V4L2_BUF_FLAG_ERROR`: the driver delivered the buffer but its data is damaged.
pub const BUF_FLAG_ERROR: u32 = 0x40;

/// Which moment of the frame a timestamp marks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StampPoint {
    /// Row 0 starts exposing.
    StartOfExposure,
    /// The last row has been read out.
    EndOfFrame,
}

impl StampPoint {
    pub fn from_flags(flags: u32) -> Self {
        if flags & TSTAMP_SRC_MASK == TSTAMP_SRC_SOE {
            Self::StartOfExposure
        } else {
            Self::EndOfFrame
        }
    }
}

/// Whether the timestamp is on CLOCK_MONOTONIC (the only clock this crate can relate to the
/// host's): `COPY` timestamps come from whoever queued the buffer, `UNKNOWN` from nobody knows.
pub fn is_monotonic(flags: u32) -> bool {
    flags & TIMESTAMP_MASK == TIMESTAMP_MONOTONIC
}

/// Row-0 exposure start and frame end (last row read out) of a buffer, µs on its clock.
pub fn frame_times_us(
    timestamp_us: i64,
    flags: u32,
    exposure_us: f64,
    readout_us: i64,
) -> (i64, i64) {
    let span = exposure_us.round() as i64 + readout_us;
    match StampPoint::from_flags(flags) {
        StampPoint::StartOfExposure => (timestamp_us, timestamp_us + span),
        StampPoint::EndOfFrame => (timestamp_us - span, timestamp_us),
    }
}

/// Unwraps the driver's 32-bit sequence counter into a frame id, and counts the frames it
/// skipped.
#[derive(Clone, Copy, Debug, Default)]
pub struct SequenceTracker {
    last: Option<u64>,
}

impl SequenceTracker {
    /// The frame id of `sequence` and how many frames were skipped since the previous one.
    /// A counter that goes backwards (the driver restarted streaming) starts a new run after the
    /// previous id, counting nothing lost.
    pub fn next(&mut self, sequence: u32) -> (u64, u64) {
        let (id, lost) = match self.last {
            None => (u64::from(sequence), 0),
            Some(last) => {
                let low = last as u32;
                let step = sequence.wrapping_sub(low);
                if step == 0 || step > u32::MAX / 2 {
                    (last + 1, 0)
                } else {
                    (last + u64::from(step), u64::from(step) - 1)
                }
            }
        };
        self.last = Some(id);
        (id, lost)
    }
}

/// Host realtime minus CLOCK_MONOTONIC, ns, sampled now (to put monotonic stamps on the host
/// clock that `host_ns` fields use).
#[cfg(unix)]
pub fn realtime_minus_monotonic_ns() -> i64 {
    let mono = monotonic_now_ns();
    let real = crate::device::host_now_ns();
    let mono2 = monotonic_now_ns();
    real - (mono + (mono2 - mono) / 2)
}

/// CLOCK_MONOTONIC now, ns (std's `Instant` reads the same clock on Linux but does not expose
/// its value).
#[cfg(unix)]
pub fn monotonic_now_ns() -> i64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec into memory we own.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec * 1_000_000_000 + ts.tv_nsec
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_of_either_kind_give_the_same_exposure_start() {
        // 10 ms exposure, 28 ms readout: the frame spans 38 ms from row 0's start.
        let soe = TIMESTAMP_MONOTONIC | TSTAMP_SRC_SOE;
        let eof = TIMESTAMP_MONOTONIC | TSTAMP_SRC_EOF;
        assert_eq!(
            frame_times_us(1_000_000, soe, 10_000.0, 28_000),
            (1_000_000, 1_038_000)
        );
        assert_eq!(
            frame_times_us(1_038_000, eof, 10_000.0, 28_000),
            (1_000_000, 1_038_000)
        );
        // A global shutter: readout 0.
        assert_eq!(frame_times_us(5_000, eof, 2_000.4, 0), (3_000, 5_000));
        assert!(is_monotonic(soe) && !is_monotonic(TIMESTAMP_COPY | TSTAMP_SRC_SOE));
        assert_eq!(StampPoint::from_flags(0), StampPoint::EndOfFrame);
    }

    #[test]
    fn sequences_unwrap_and_count_gaps() {
        let mut t = SequenceTracker::default();
        assert_eq!(t.next(10), (10, 0));
        assert_eq!(t.next(11), (11, 0));
        assert_eq!(t.next(14), (14, 2), "12 and 13 were dropped");
        let mut t = SequenceTracker::default();
        assert_eq!(t.next(u32::MAX - 1), (u64::from(u32::MAX) - 1, 0));
        assert_eq!(t.next(u32::MAX), (u64::from(u32::MAX), 0));
        assert_eq!(
            t.next(1),
            (u64::from(u32::MAX) + 2, 1),
            "wrapped past 0, which was lost"
        );
        // A restart (counter back to 0) continues the ids without inventing losses.
        assert_eq!(t.next(0), (u64::from(u32::MAX) + 3, 0));
        assert_eq!(t.next(1), (u64::from(u32::MAX) + 4, 0));
    }

    #[test]
    fn the_monotonic_clock_is_behind_realtime() {
        let a = monotonic_now_ns();
        let b = monotonic_now_ns();
        assert!(b >= a && a > 0);
        // Realtime is 50+ years past the epoch; monotonic counts from boot.
        assert!(realtime_minus_monotonic_ns() > 1_500_000_000_000_000_000);
    }
}
