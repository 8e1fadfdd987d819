//! The GS camera's frame list: what a frame is, and the checks every use of the list relies on.
use super::robust::median_f64;
use super::SyncError;

/// One frame as the GS camera reported it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct FrameStamp {
    /// The camera's frame id (e.g. ChunkFrameID); gaps mean dropped frames.
    pub id: u64,
    /// Exposure start on the camera's own clock, converted to µs by the caller.
    pub device_t: i64,
}

impl From<(u64, i64)> for FrameStamp {
    fn from((id, device_t): (u64, i64)) -> Self {
        Self { id, device_t }
    }
}

/// Frames must be strictly increasing in both id and device time; anything else is a merge or
/// conversion bug upstream and would make index alignment meaningless.
pub(crate) fn validate_frames(frames: &[FrameStamp]) -> Result<(), SyncError> {
    if frames.len() < 2 {
        return Err(SyncError::TooFew {
            what: "frames",
            needed: 2,
            got: frames.len(),
        });
    }
    for (index, p) in frames.windows(2).enumerate() {
        if p[1].id <= p[0].id || p[1].device_t <= p[0].device_t {
            return Err(SyncError::FramesUnordered {
                index: index + 1,
                id: p[1].id,
                device_t: p[1].device_t,
                prev_id: p[0].id,
                prev_device_t: p[0].device_t,
            });
        }
    }
    Ok(())
}

/// Typical device time per frame id, µs: the median over consecutive frames of device gap / id
/// gap, so dropped frames (id gaps) do not inflate it. At least 1 µs, so it can divide.
/// `frames` must be validated.
pub(crate) fn device_period_us(frames: &[FrameStamp]) -> f64 {
    let per_id: Vec<f64> = frames
        .windows(2)
        .map(|p| (p[1].device_t - p[0].device_t) as f64 / (p[1].id - p[0].id) as f64)
        .collect();
    median_f64(&per_id).unwrap_or(1.0).max(1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_must_increase() {
        let ok = [FrameStamp::from((1, 10)), FrameStamp::from((2, 20))];
        assert_eq!(validate_frames(&ok), Ok(()));
        assert!(matches!(
            validate_frames(&ok[..1]),
            Err(SyncError::TooFew { what: "frames", .. })
        ));
        let same_id = [FrameStamp::from((1, 10)), FrameStamp::from((1, 20))];
        assert!(matches!(
            validate_frames(&same_id),
            Err(SyncError::FramesUnordered { index: 1, .. })
        ));
        let back_in_time = [FrameStamp::from((1, 10)), FrameStamp::from((2, 5))];
        assert!(matches!(
            validate_frames(&back_in_time),
            Err(SyncError::FramesUnordered { index: 1, .. })
        ));
    }

    #[test]
    fn device_period_ignores_drops() {
        let f: Vec<FrameStamp> = [(0u64, 0i64), (1, 100), (3, 300), (4, 400)]
            .iter()
            .map(|&p| p.into())
            .collect();
        assert_eq!(device_period_us(&f), 100.0);
    }
}
