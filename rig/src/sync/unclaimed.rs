//! What the windows that no frame took are: exposures of dropped frames, exposures outside the
//! frames' span, or glitches.
//!
//! A frame dropped in transport was still exposed, so its window is on the line; finding it gives
//! the dropped id a window the caller can use (its events are real) and keeps it from being
//! reported as a glitch. Only windows that land on a missing id between two received frames (within
//! the grid tolerance of its expected time) are taken as dropped frames: before the first or after the last frame nothing says which ids the
//! camera used.
use super::clock_model::ClockModel;
use super::edges::ExposureWindow;
use super::frames::{device_period_us, FrameStamp};
use super::grid::GRID_TOLERANCE;

/// A frame id missing from the frame list although it lies between two received frames.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DroppedFrame {
    /// The missing id.
    pub frame_id: u64,
    /// Its exposure window, when the line recorded one.
    pub window: Option<ExposureWindow>,
}

/// Unclaimed windows, sorted out.
pub(crate) struct Placed {
    /// Every id missing between received frames, with its window where one was found.
    pub dropped: Vec<DroppedFrame>,
    /// Windows that are no dropped frame's, in time order.
    pub left: Vec<ExposureWindow>,
    /// How many of `left` lie before the first or after the last frame.
    pub outside: usize,
}

/// Sort `windows` (unclaimed, in time order) by where the inverse clock model puts them among the
/// frames (validated: strictly increasing ids and device times).
pub(crate) fn place_unclaimed(
    frames: &[FrameStamp],
    model: &ClockModel,
    windows: Vec<ExposureWindow>,
) -> Placed {
    let period = device_period_us(frames);
    let mut dropped: Vec<DroppedFrame> = frames
        .windows(2)
        .flat_map(|p| {
            (p[0].id + 1..p[1].id).map(|frame_id| DroppedFrame {
                frame_id,
                window: None,
            })
        })
        .collect();
    let mut left = Vec::new();
    let mut outside = 0;
    for w in windows {
        let d = model.device_us(w.start);
        let after = frames.partition_point(|f| f.device_t <= d);
        if after == 0 || after == frames.len() {
            outside += 1;
            left.push(w);
            continue;
        }
        let prev = frames[after - 1];
        let x = (d - prev.device_t) as f64 / period;
        let steps = x.round().max(0.0) as u64;
        let on_grid = (x - x.round()).abs() <= GRID_TOLERANCE;
        let id = prev.id.saturating_add(steps);
        let slot = (on_grid && steps >= 1 && id < frames[after].id)
            .then(|| dropped.binary_search_by_key(&id, |x| x.frame_id).ok())
            .flatten()
            .filter(|&k| dropped[k].window.is_none());
        match slot {
            Some(k) => dropped[k].window = Some(w),
            None => left.push(w),
        }
    }
    Placed {
        dropped,
        left,
        outside,
    }
}

#[cfg(test)]
mod tests {
    use super::super::edges::WindowOrigin;
    use super::*;

    fn window(start: i64) -> ExposureWindow {
        ExposureWindow {
            start,
            end: start + 100,
            origin: WindowOrigin::Measured,
        }
    }

    #[test]
    fn windows_land_on_dropped_ids_glitches_or_outside() {
        // Identity clock; frames every 1000 µs with ids 12 and 13 dropped.
        let model = ClockModel {
            device_ref_us: 0,
            event_ref_us: 0,
            intercept_us: 0.0,
            drift: 0.0,
        };
        let frames: Vec<FrameStamp> = [10u64, 11, 14, 15]
            .iter()
            .map(|&id| FrameStamp::from((id, id as i64 * 1_000)))
            .collect();
        let placed = place_unclaimed(
            &frames,
            &model,
            vec![
                window(9_000),
                window(12_001),
                window(13_400),
                window(16_000),
            ],
        );
        assert_eq!(placed.dropped.len(), 2);
        assert_eq!(placed.dropped[0].frame_id, 12);
        assert_eq!(placed.dropped[0].window, Some(window(12_001)));
        // 13_400 is 2.4 periods after id 11: off the grid, a glitch, not id 13's exposure.
        assert_eq!(placed.dropped[1].window, None);
        assert_eq!(placed.outside, 2);
        assert_eq!(
            placed.left,
            vec![window(9_000), window(13_400), window(16_000)]
        );
    }
}
