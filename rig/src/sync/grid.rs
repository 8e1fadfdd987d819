//! Putting event times on a periodic grid: which exposure (or trigger pulse) number each time is.
//!
//! Both window matching and the periodic-stream check need this. The index of a time is counted
//! step by step from the last time that was on the grid, not as (t − t_first)/period, so a period
//! estimate off by a fraction of a µs cannot accumulate into a wrong index over a long recording,
//! and one bad time does not shift the ones after it.

/// A time further than this fraction of a period from the grid of the last on-grid time is off
/// the grid (a glitch pulse, not a period tick).
pub(crate) const GRID_TOLERANCE: f64 = 0.25;

/// Where one time falls on the grid.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum GridSlot {
    /// On the grid, with its index (0 at the anchor time; negative before it).
    On(i64),
    /// On the grid but on the same index as the previous on-grid time: a repeat.
    Repeat,
    /// Between grid points.
    Off,
}

impl GridSlot {
    /// The index, for on-grid times.
    pub(crate) fn index(self) -> Option<i64> {
        match self {
            Self::On(n) => Some(n),
            _ => None,
        }
    }
}

/// Whole periods from `from` to `to`, if `to` is on the grid of `from`; 0 for a repeat.
fn steps(from: i64, to: i64, period: f64) -> Option<i64> {
    let x = (to - from) as f64 / period;
    let n = x.round();
    ((x - n).abs() <= GRID_TOLERANCE).then_some(n as i64)
}

/// Grid slot of each of the sorted `times` for a grid of `period` µs.
///
/// The anchor (index 0) is the first time whose next step is a whole number of periods, so a
/// leading glitch does not push every index off the grid; times before the anchor are counted
/// backwards from it. `period` must be > 0.
pub(crate) fn index_on_grid(times: &[i64], period: f64) -> Vec<GridSlot> {
    let mut slots = vec![GridSlot::Off; times.len()];
    if times.is_empty() {
        return slots;
    }
    let anchor = (0..times.len() - 1)
        .find(|&j| steps(times[j], times[j + 1], period).is_some_and(|n| n >= 1))
        .unwrap_or(0);
    slots[anchor] = GridSlot::On(0);
    let (mut t_ref, mut n_ref) = (times[anchor], 0i64);
    for j in anchor + 1..times.len() {
        slots[j] = match steps(t_ref, times[j], period) {
            Some(0) => GridSlot::Repeat,
            Some(n) => {
                (t_ref, n_ref) = (times[j], n_ref + n);
                GridSlot::On(n_ref)
            }
            None => GridSlot::Off,
        };
    }
    let (mut t_ref, mut n_ref) = (times[anchor], 0i64);
    for j in (0..anchor).rev() {
        slots[j] = match steps(times[j], t_ref, period) {
            Some(0) => GridSlot::Repeat,
            Some(n) => {
                (t_ref, n_ref) = (times[j], n_ref - n);
                GridSlot::On(n_ref)
            }
            None => GridSlot::Off,
        };
    }
    slots
}

#[cfg(test)]
mod tests {
    use super::GridSlot::*;
    use super::*;

    #[test]
    fn skips_glitches_counts_gaps_and_repeats() {
        let times = [500, 1_000, 2_000, 2_990, 3_000, 3_400, 5_005, 6_000];
        assert_eq!(
            index_on_grid(&times, 1_000.0),
            [Off, On(0), On(1), On(2), Repeat, Off, On(4), On(5)]
        );
    }

    #[test]
    fn counts_backwards_before_the_anchor() {
        // The first two steps are off the grid, so the anchor is 2_000; counted back from it, the
        // glitch at 1_400 stays off and 0 is two periods earlier.
        let times = [0, 1_400, 2_000, 3_000];
        assert_eq!(index_on_grid(&times, 1_000.0), [On(-2), Off, On(0), On(1)]);
        assert_eq!(index_on_grid(&[], 1_000.0), []);
        assert_eq!(index_on_grid(&[7], 1_000.0), [On(0)]);
    }
}
