//! Checking a periodic trigger stream that has no frames attached (e.g. a camera's own 1 kHz
//! trigger-out looped into trigger-in).
//!
//! Such a stream is a test of the recording chain itself: every edge should sit on the line
//! `t_k = t0 + k·period`, and any residual, lost pulse or repeat is a fault of the line, the
//! decoder or the file. So this fits that line by plain least squares and reports every residual
//! rather than rejecting outliers: here the outliers are the finding.
//!
//! The fit subtracts an integer period guess first (`e_k = t_k − t_first − k·p`) and fits the
//! small remainders, so an exact stream gives an exact result: period 1000.0 and residuals 0.0,
//! with no floating-point dust.
use crate::events::TriggerEvent;

use super::channel::channel_edges;
use super::grid::{index_on_grid, GridSlot};
use super::robust::{line_fit, median_i64, rms_and_max};
use super::SyncError;

/// Which edge of each pulse marks the period.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Polarity {
    /// Rising edges (value 1).
    Rising,
    /// Falling edges (value 0).
    Falling,
}

/// One edge of a periodic stream with its place on the fitted line.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PeriodicEdge {
    /// Time on the event clock, µs.
    pub t: i64,
    /// Period number, 0 at the first kept edge; gaps are lost pulses.
    pub index: i64,
    /// `t − (t0 + index·period)`, µs.
    pub residual_us: f64,
}

/// The fitted line of a periodic stream and what deviates from it.
#[derive(Clone, Debug, PartialEq)]
pub struct PeriodicFit {
    /// The channel read.
    pub channel: u8,
    /// The polarity whose edges were fitted.
    pub polarity: Polarity,
    /// Fitted period, µs.
    pub period_us: f64,
    /// Fitted time of index 0, µs on the event clock.
    pub t0_us: f64,
    /// The edges kept on the grid, in time order.
    pub edges: Vec<PeriodicEdge>,
    /// Edges on the same period as the previous kept edge (exact or near repeats), dropped.
    pub duplicates: usize,
    /// Edges between grid points (glitches), dropped.
    pub off_grid: usize,
    /// Periods with no edge between the first and the last kept edge.
    pub missing: usize,
    /// Smallest gap between kept edges one period apart, µs (`None` if no such pair).
    pub min_interval_us: Option<i64>,
    /// Largest gap between kept edges one period apart, µs.
    pub max_interval_us: Option<i64>,
    /// Median time from a fitted edge to the next opposite edge (the high time for rising
    /// edges), µs; `None` if no edge is followed by an opposite one.
    pub median_pulse_us: Option<i64>,
    /// RMS residual, µs.
    pub rms_residual_us: f64,
    /// Largest residual magnitude, µs.
    pub max_abs_residual_us: f64,
}

/// Fit `t_k = t0 + k·period` to the `polarity` edges of `channel`.
///
/// The period guess is the median step between consecutive edges, so most consecutive edges must
/// be one period apart (a few lost pulses, repeats and glitches are fine).
///
/// Needs at least two such edges at distinct times; fails on an empty stream, an absent channel
/// or times that go backwards.
pub fn fit_periodic(
    triggers: &[TriggerEvent],
    channel: u8,
    polarity: Polarity,
) -> Result<PeriodicFit, SyncError> {
    let all = channel_edges(triggers, channel)?;
    let wanted = polarity == Polarity::Rising;
    let times: Vec<i64> = all
        .iter()
        .filter(|e| e.rising == wanted)
        .map(|e| e.t)
        .collect();
    let what = match polarity {
        Polarity::Rising => "rising edges",
        Polarity::Falling => "falling edges",
    };
    if times.len() < 2 {
        return Err(SyncError::TooFew {
            what,
            needed: 2,
            got: times.len(),
        });
    }
    let steps: Vec<i64> = times
        .windows(2)
        .map(|p| p[1] - p[0])
        .filter(|&d| d > 0)
        .collect();
    let guess = median_i64(&steps).ok_or(SyncError::DegenerateFit {
        reason: "all periodic edges share one time",
    })?;

    let slots = index_on_grid(&times, guess as f64);
    let (mut duplicates, mut off_grid) = (0, 0);
    let mut kept: Vec<(i64, i64)> = Vec::with_capacity(times.len());
    for (&t, slot) in times.iter().zip(&slots) {
        match slot {
            GridSlot::On(n) => kept.push((t, *n)),
            GridSlot::Repeat => duplicates += 1,
            GridSlot::Off => off_grid += 1,
        }
    }
    // index_on_grid counts the anchor as 0 and may go negative before it; renumber from the first.
    let (t_first, n_first) = kept[0];
    for k in &mut kept {
        k.1 -= n_first;
    }

    let remainders: Vec<(f64, f64)> = kept
        .iter()
        .map(|&(t, n)| (n as f64, ((t - t_first) - n * guess) as f64))
        .collect();
    let (a, b) = line_fit(&remainders).ok_or(SyncError::TooFew {
        what,
        needed: 2,
        got: kept.len(),
    })?;
    let edges: Vec<PeriodicEdge> = kept
        .iter()
        .zip(&remainders)
        .map(|(&(t, index), &(x, e))| PeriodicEdge {
            t,
            index,
            residual_us: e - a - b * x,
        })
        .collect();

    let intervals: Vec<i64> = kept
        .windows(2)
        .filter(|p| p[1].1 - p[0].1 == 1)
        .map(|p| p[1].0 - p[0].0)
        .collect();
    let last_index = kept.last().map_or(0, |k| k.1);
    let missing = ((last_index + 1) as usize).saturating_sub(kept.len());
    let pulses: Vec<i64> = all
        .windows(2)
        .filter(|p| p[0].rising == wanted && p[1].rising != wanted)
        .map(|p| p[1].t - p[0].t)
        .collect();
    let (rms, max) = rms_and_max(edges.iter().map(|e| e.residual_us));
    Ok(PeriodicFit {
        channel,
        polarity,
        period_us: guess as f64 + b,
        t0_us: t_first as f64 + a,
        edges,
        duplicates,
        off_grid,
        missing,
        min_interval_us: intervals.iter().min().copied(),
        max_interval_us: intervals.iter().max().copied(),
        median_pulse_us: median_i64(&pulses),
        rms_residual_us: rms,
        max_abs_residual_us: max,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ev(t: i64, rising: bool) -> TriggerEvent {
        TriggerEvent {
            t,
            channel: 1,
            rising,
        }
    }

    /// A square wave: `n` pulses of `high` µs every `period` µs from `t0`.
    fn square(t0: i64, period: i64, high: i64, n: i64) -> Vec<TriggerEvent> {
        (0..n)
            .flat_map(|k| [ev(t0 + k * period, true), ev(t0 + k * period + high, false)])
            .collect()
    }

    #[test]
    fn exact_1khz_stream_is_exact() {
        let fit = fit_periodic(
            &square(7_654_321_000, 1_000, 500, 5_000),
            1,
            Polarity::Rising,
        )
        .unwrap();
        assert_eq!(fit.period_us, 1_000.0);
        assert_eq!(fit.t0_us, 7_654_321_000.0);
        assert!(fit.edges.iter().all(|e| e.residual_us == 0.0));
        assert_eq!((fit.rms_residual_us, fit.max_abs_residual_us), (0.0, 0.0));
        assert_eq!(
            (fit.min_interval_us, fit.max_interval_us),
            (Some(1_000), Some(1_000))
        );
        assert_eq!(fit.median_pulse_us, Some(500));
        assert_eq!((fit.duplicates, fit.off_grid, fit.missing), (0, 0, 0));
        assert_eq!(fit.edges.len(), 5_000);
        assert_eq!(fit.edges[4_999].index, 4_999);

        let falling = fit_periodic(&square(0, 1_000, 500, 100), 1, Polarity::Falling).unwrap();
        assert_eq!((falling.period_us, falling.t0_us), (1_000.0, 500.0));
        assert_eq!(falling.median_pulse_us, Some(500));
    }

    #[test]
    fn faults_are_counted_and_reported() {
        let mut e: Vec<_> = square(0, 1_000, 500, 100)
            .into_iter()
            .filter(|x| x.t / 1_000 != 10) // pulse 10 lost
            .collect();
        e.push(ev(19_000, true)); // exact repeat of pulse 19's rising edge
        e.push(ev(30_300, true)); // glitch inside pulse 30
        for x in &mut e {
            if x.t == 39_000 {
                x.t += 7; // pulse 39 late by 7 µs
            }
        }
        e.sort_by_key(|x| x.t); // stable: the repeat stays after the original
        let fit = fit_periodic(&e, 1, Polarity::Rising).unwrap();
        assert_eq!((fit.duplicates, fit.off_grid, fit.missing), (1, 1, 1));
        let late = fit.edges.iter().find(|x| x.index == 39).unwrap();
        assert_eq!(late.t, 39_007);
        assert!(late.residual_us > 6.0);
        assert!((fit.period_us - 1_000.0).abs() < 0.01);
        assert_eq!(fit.max_interval_us, Some(1_007));
    }

    #[test]
    fn bad_input_is_an_error() {
        assert_eq!(
            fit_periodic(&[], 1, Polarity::Rising),
            Err(SyncError::NoEdges)
        );
        assert!(matches!(
            fit_periodic(&[ev(5, true)], 1, Polarity::Rising),
            Err(SyncError::TooFew { got: 1, .. })
        ));
        assert!(matches!(
            fit_periodic(&square(0, 1_000, 500, 10), 0, Polarity::Rising),
            Err(SyncError::NoEdgesOnChannel { channel: 0, .. })
        ));
        assert!(matches!(
            fit_periodic(&[ev(2_000, true), ev(1_000, true)], 1, Polarity::Rising),
            Err(SyncError::Unsorted { .. })
        ));
        assert!(matches!(
            fit_periodic(&[ev(5, true), ev(5, true)], 1, Polarity::Rising),
            Err(SyncError::DegenerateFit { .. })
        ));
    }
}
