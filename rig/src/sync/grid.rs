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

/// Grid slot of each of the sorted `times` for a grid of `period` µs.
///
/// The anchor (index 0) is the first time whose next step is a whole number of periods, so a
/// leading glitch does not push every index off the grid; times before the anchor are counted
/// backwards from it. `period` must be > 0.
///
/// Two times within the tolerance of the same index (a glitch a quarter period before the real
/// tick, or a bounce just after it) share it as the one nearer the grid, the other being a
/// [`GridSlot::Repeat`]; and only times near the grid (within half the tolerance) become the
/// reference the next steps are counted from. Otherwise a glitch right at the tolerance would
/// take the next tick's index and move the grid by a quarter period, pushing every later tick
/// off it.
pub(crate) fn index_on_grid(times: &[i64], period: f64) -> Vec<GridSlot> {
    let mut slots = vec![GridSlot::Off; times.len()];
    if times.is_empty() {
        return slots;
    }
    let steps = |from: i64, to: i64| {
        let x = (to - from) as f64 / period;
        (x.round() as i64, (x - x.round()).abs())
    };
    let anchor = (0..times.len() - 1)
        .find(|&j| {
            let (n, dev) = steps(times[j], times[j + 1]);
            n >= 1 && dev <= GRID_TOLERANCE
        })
        .unwrap_or(0);
    slots[anchor] = GridSlot::On(0);
    walk_from_anchor(times, &mut slots, anchor, anchor + 1..times.len(), 1, steps);
    walk_from_anchor(times, &mut slots, anchor, (0..anchor).rev(), -1, steps);
    slots
}

/// Gives the times at `order` (moving away from the anchor in direction `sign`) their slots.
/// `steps(from, to)` is the whole periods from `from` to `to` (time order) and the distance to
/// that whole number, in periods.
fn walk_from_anchor(
    times: &[i64],
    slots: &mut [GridSlot],
    anchor: usize,
    order: impl Iterator<Item = usize>,
    sign: i64,
    steps: impl Fn(i64, i64) -> (i64, f64),
) {
    let between = |from: i64, to: i64| {
        if sign > 0 {
            steps(from, to)
        } else {
            steps(to, from)
        }
    };
    // The reference the steps are counted from (time, index), and the last time given an
    // index: its slot, index, distance to the grid and the reference it was measured from.
    let mut reference = (times[anchor], 0i64);
    let mut last_on = (anchor, 0i64, 0.0f64, reference);
    for j in order {
        let (n, mut dev) = between(reference.0, times[j]);
        if dev > GRID_TOLERANCE {
            continue;
        }
        let index = reference.1 + sign * n;
        if index == last_on.1 {
            // Two times for one index: the one nearer the grid of the reference the first was
            // measured from keeps it. That reference is restored (the first time may have
            // become the reference itself).
            let (_, dev_same_ref) = between(last_on.3 .0, times[j]);
            if dev_same_ref >= last_on.2 {
                slots[j] = GridSlot::Repeat;
                continue;
            }
            slots[last_on.0] = GridSlot::Repeat;
            (reference, dev) = (last_on.3, dev_same_ref);
        }
        slots[j] = GridSlot::On(index);
        last_on = (j, index, dev, reference);
        if dev <= GRID_TOLERANCE / 2.0 {
            reference = (times[j], index);
        }
    }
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
            [Off, On(0), On(1), Repeat, On(2), Off, On(4), On(5)]
        );
    }

    #[test]
    fn a_glitch_at_the_tolerance_does_not_take_the_next_tick_or_move_the_grid() {
        // A glitch exactly a quarter period before tick 2, then ticks 2, 3 and 4 (with the period
        // not a whole number of µs, as at 150.57 fps): the glitch is a repeat of tick 2, not
        // index 2 with every later tick a quarter period off its grid.
        let times = [0, 6_641, 11_623, 13_283, 19_924, 26_566];
        assert_eq!(
            index_on_grid(&times, 6_641.5),
            [On(0), On(1), Repeat, On(2), On(3), On(4)]
        );
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(
            crate::test_support::proptest_cases(64)
        ))]

        /// Ticks with jitter, lost ticks and glitches up to the tolerance beside present ticks:
        /// every tick keeps its own index, and no glitch takes one.
        #[test]
        fn glitches_within_the_tolerance_never_take_a_ticks_index(
            period in 1_000.0f64..10_000.0,
            ticks in 20usize..300,
            seed in proptest::prelude::any::<u64>(),
        ) {
            let mut rng = crate::rng::SplitMix64::new(seed);
            // (time, the tick's index or None for a glitch)
            let mut times: Vec<(i64, Option<i64>)> = Vec::new();
            for k in 0..ticks as i64 {
                // The first two ticks are clean, so the anchor is tick 0.
                if k >= 2 && rng.chance(0.1) {
                    continue;
                }
                let t = k as f64 * period + (rng.next_f64() - 0.5) * 0.04 * period;
                times.push((t.round() as i64, Some(k)));
                if k >= 2 && rng.chance(0.3) {
                    let delta = (0.15 + 0.1 * rng.next_f64()) * period;
                    let side = if rng.chance(0.5) { -1.0 } else { 1.0 };
                    times.push(((t + side * delta).round() as i64, None));
                }
            }
            times.sort_by_key(|&(t, _)| t);
            let slots = index_on_grid(&times.iter().map(|&(t, _)| t).collect::<Vec<_>>(), period);
            for (&(t, truth), slot) in times.iter().zip(&slots) {
                match truth {
                    Some(k) => proptest::prop_assert_eq!(*slot, On(k), "tick {} at {}", k, t),
                    None => proptest::prop_assert!(slot.index().is_none(), "glitch at {} got {:?}", t, slot),
                }
            }
        }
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
