//! Time offset and drift between the frame camera's clock and the event clock, for rigs whose
//! GS exposure strobe is **not** wired to the event camera's trigger-in.
//!
//! (A wired rig does not need this: every frame's exposure edges are on the event clock, and
//! `evshutter_rig::sync` fits offset and drift from them to well under a microsecond.)
//!
//! Without wiring, the only link between the clocks is the scene: whenever something moves, the
//! frames change *and* the event rate rises. For each pair of consecutive frames `k, k+1` we
//! know, on the frame clock, the interval between their mid-exposures and how much the image
//! changed (e.g. the mean absolute difference). The events that caused that change lie in the
//! same interval shifted by the unknown offset `d` (event time = frame time + d). So we choose
//! the `d` that maximises the Pearson correlation, over all pairs, between the image change and
//! the number of events in the shifted interval:
//!
//! 1. a coarse scan over `±max_offset_us` in steps of a tenth of the median frame interval,
//! 2. a 1 µs scan around the best coarse value (the correlation is piecewise constant in `d`,
//!    changing only when an event crosses an interval end, so a 1 µs grid finds its maximum
//!    exactly); the centre of the maximal plateau is reported,
//! 3. drift: the same estimate on consecutive segments of the recording, and a least-squares
//!    line through (segment centre, segment offset) whose slope is the drift (its resolution is
//!    the segments' offset noise over the recording's length: use recordings of seconds).
//!
//! The resolution is set by the scene's motion, not by this search: expect tens of microseconds
//! on a textured scene with varying motion, and no answer at all (an error) for a static scene or
//! one moving at perfectly constant speed, where the correlation has no peak.
use crate::error::{CalibError, Result};

/// How much the image changed between two consecutive frames, with both mid-exposure times on
/// the frame camera's clock (µs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameChange {
    /// Mid-exposure of the first frame, frame clock, µs.
    pub from_us: i64,
    /// Mid-exposure of the second frame, frame clock, µs.
    pub to_us: i64,
    /// Any measure of the change that grows with the number of brightness changes, e.g. the
    /// mean absolute difference of the two frames' log intensities.
    pub change: f64,
}

/// Search settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActivityOptions {
    /// The offset is searched in `[-max_offset_us, max_offset_us]`.
    pub max_offset_us: i64,
    /// Segments for the drift estimate (1: no drift estimate).
    pub segments: usize,
    /// Fewest frame pairs an estimate (and each segment) may use.
    pub min_pairs: usize,
}

impl Default for ActivityOptions {
    fn default() -> Self {
        Self {
            max_offset_us: 100_000,
            segments: 4,
            min_pairs: 8,
        }
    }
}

/// The estimate: event time ≈ frame time + `offset_us` + `drift_ppm`·1e-6·(frame time − `reference_us`).
#[derive(Clone, Debug, PartialEq)]
pub struct ActivityOffset {
    /// Offset at `reference_us`, µs.
    pub offset_us: f64,
    /// Clock drift of the event clock relative to the frame clock, parts per million (0 when
    /// only one segment was used).
    pub drift_ppm: f64,
    /// The frame-clock time the offset refers to (centre of the recording).
    pub reference_us: i64,
    /// Pearson correlation at the optimum (1 = perfect); below ~0.5 the estimate is weak.
    pub correlation: f64,
    /// Half-width of the plateau of maximal correlation, µs: the resolution the data allows.
    pub plateau_half_width_us: f64,
    /// Per segment: (centre on the frame clock, offset, correlation).
    pub segments: Vec<(i64, f64, f64)>,
}

/// Estimates the clock offset (and drift) from the events' timestamps and the frames' changes.
///
/// `event_times_us` must be sorted (as decoded streams are).
pub fn estimate_activity_offset(
    event_times_us: &[i64],
    changes: &[FrameChange],
    options: &ActivityOptions,
) -> Result<ActivityOffset> {
    validate(event_times_us, changes, options)?;
    let (best, corr, half) = search(event_times_us, changes, options.max_offset_us)?;
    let reference_us = (changes[0].from_us + changes[changes.len() - 1].to_us) / 2;
    let mut segments = Vec::new();
    let per = changes.len() / options.segments.max(1);
    if options.segments > 1 && per >= options.min_pairs {
        // Each segment searches near the global optimum: drift over one recording is small.
        let window = (4.0 * half).max(1_000.0) as i64;
        for s in 0..options.segments {
            let part = if s + 1 == options.segments {
                &changes[s * per..]
            } else {
                &changes[s * per..(s + 1) * per]
            };
            let centre = (part[0].from_us + part[part.len() - 1].to_us) / 2;
            if let Ok((d, c, _)) = search_around(event_times_us, part, best.round() as i64, window)
            {
                segments.push((centre, d, c));
            }
        }
    }
    // With drift, one offset for all pairs is a compromise smeared over the recording; the
    // segments' line is unbiased at its centre.
    let (offset_us, drift_ppm) = if segments.len() >= 2 {
        fit_line(&segments, reference_us)
    } else {
        (best, 0.0)
    };
    Ok(ActivityOffset {
        offset_us,
        drift_ppm,
        reference_us,
        correlation: corr,
        plateau_half_width_us: half,
        segments,
    })
}

fn validate(events: &[i64], changes: &[FrameChange], options: &ActivityOptions) -> Result<()> {
    if changes.len() < options.min_pairs.max(3) {
        return Err(CalibError::TooFew {
            what: "frame pairs for the time offset",
            needed: options.min_pairs.max(3),
            got: changes.len(),
        });
    }
    if events.is_empty() {
        return Err(CalibError::TooFew {
            what: "events for the time offset",
            needed: 1,
            got: 0,
        });
    }
    if let Some(i) = events.windows(2).position(|w| w[1] < w[0]) {
        return Err(CalibError::Degenerate {
            what: "event times for the time offset",
            reason: format!(
                "not sorted: event {} at {} µs follows {} µs",
                i + 1,
                events[i + 1],
                events[i]
            ),
        });
    }
    for (i, c) in changes.iter().enumerate() {
        if !c.change.is_finite() {
            return Err(CalibError::NonFinite {
                what: "frame changes",
                index: i,
                value: c.change,
            });
        }
        if c.to_us <= c.from_us {
            return Err(CalibError::Degenerate {
                what: "frame changes",
                reason: format!(
                    "pair {i} ends at {} µs, not after its start {} µs",
                    c.to_us, c.from_us
                ),
            });
        }
    }
    if options.max_offset_us <= 0 {
        return Err(CalibError::Degenerate {
            what: "time offset search",
            reason: format!("max_offset_us = {} must be positive", options.max_offset_us),
        });
    }
    Ok(())
}

/// Events in `[a, b)` of a sorted list.
fn count_in(events: &[i64], a: i64, b: i64) -> usize {
    events.partition_point(|&t| t < b) - events.partition_point(|&t| t < a)
}

/// Pearson correlation between the changes and the event counts for offset `d`; `None` when
/// either signal is constant.
fn correlation(events: &[i64], changes: &[FrameChange], d: i64) -> Option<f64> {
    let n = changes.len() as f64;
    let (mut sx, mut sy, mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for c in changes {
        let x = c.change;
        let y = count_in(events, c.from_us + d, c.to_us + d) as f64;
        sx += x;
        sy += y;
        sxx += x * x;
        syy += y * y;
        sxy += x * y;
    }
    let vx = sxx - sx * sx / n;
    let vy = syy - sy * sy / n;
    if vx <= 1e-12 * sxx.max(1e-300) || vy <= 0.0 {
        return None;
    }
    Some((sxy - sx * sy / n) / (vx * vy).sqrt())
}

/// Coarse scan over ±max, then the 1 µs scan around the best coarse value.
fn search(events: &[i64], changes: &[FrameChange], max: i64) -> Result<(f64, f64, f64)> {
    let mut intervals: Vec<i64> = changes.iter().map(|c| c.to_us - c.from_us).collect();
    intervals.sort_unstable();
    let step = (intervals[intervals.len() / 2] / 10).clamp(1, max);
    let mut best: Option<(i64, f64)> = None;
    let mut d = -max;
    while d <= max {
        if let Some(r) = correlation(events, changes, d) {
            if best.is_none_or(|(_, b)| r > b) {
                best = Some((d, r));
            }
        }
        d += step;
    }
    let Some((coarse, _)) = best else {
        return Err(no_peak("the event counts or the frame changes do not vary"));
    };
    search_around(events, changes, coarse, step)
}

/// The 1 µs scan over `[centre − half, centre + half]`: the centre of the maximal plateau, the
/// correlation there, and the plateau's half-width.
fn search_around(
    events: &[i64],
    changes: &[FrameChange],
    centre: i64,
    half: i64,
) -> Result<(f64, f64, f64)> {
    let mut best_r = f64::NEG_INFINITY;
    let mut lo = centre;
    let mut hi = centre;
    for d in centre - half..=centre + half {
        let Some(r) = correlation(events, changes, d) else {
            continue;
        };
        if r > best_r + 1e-12 {
            best_r = r;
            lo = d;
            hi = d;
        } else if (r - best_r).abs() <= 1e-12 && d == hi + 1 {
            hi = d;
        }
    }
    if !best_r.is_finite() {
        return Err(no_peak("the event counts or the frame changes do not vary"));
    }
    if best_r <= 0.0 {
        return Err(no_peak(&format!(
            "the best correlation between image change and event rate is {best_r:.3}: \
             the scene's activity does not link the two clocks"
        )));
    }
    Ok(((lo + hi) as f64 / 2.0, best_r, (hi - lo) as f64 / 2.0))
}

fn no_peak(reason: &str) -> CalibError {
    CalibError::Degenerate {
        what: "time offset from scene activity",
        reason: reason.to_string(),
    }
}

/// Least-squares line through (t, offset): the offset at `reference` and the slope in ppm.
fn fit_line(points: &[(i64, f64, f64)], reference: i64) -> (f64, f64) {
    let n = points.len() as f64;
    let xs: Vec<f64> = points.iter().map(|p| (p.0 - reference) as f64).collect();
    let mx = xs.iter().sum::<f64>() / n;
    let my = points.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = xs.iter().map(|x| (x - mx).powi(2)).sum();
    if sxx <= 0.0 {
        return (my, 0.0);
    }
    let sxy: f64 = xs
        .iter()
        .zip(points)
        .map(|(x, p)| (x - mx) * (p.1 - my))
        .sum();
    let slope = sxy / sxx;
    (my - slope * mx, slope * 1e6)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A scene whose activity varies from frame to frame: bursts of events with a
    /// pseudo-random rate, frames every 6250 µs; event clock = frame clock + offset + drift.
    fn scene(offset_us: i64, drift_ppm: f64, pairs: usize) -> (Vec<i64>, Vec<FrameChange>) {
        let mut rng = crate::rng::SplitMix64::new(0x7157);
        let mut rnd = move || rng.next_f64();
        let period = 6_250i64;
        let mut events = Vec::new();
        let mut changes = Vec::new();
        for k in 0..pairs as i64 {
            let from = 1_000_000 + k * period;
            let rate = (rnd() * 3.0).powi(2); // events per 100 µs, varies strongly
            let n = (rate * period as f64 / 100.0) as usize;
            for _ in 0..n {
                let t_frame = from as f64 + rnd() * period as f64;
                let t_event = t_frame + offset_us as f64 + drift_ppm * 1e-6 * (t_frame - 1e6);
                events.push(t_event.round() as i64);
            }
            changes.push(FrameChange {
                from_us: from,
                to_us: from + period,
                change: n as f64 * (0.9 + 0.2 * rnd()),
            });
        }
        events.sort_unstable();
        (events, changes)
    }

    #[test]
    fn recovers_a_known_offset() {
        for offset in [-23_456i64, 0, 777, 41_000] {
            let (events, changes) = scene(offset, 0.0, 120);
            let est =
                estimate_activity_offset(&events, &changes, &ActivityOptions::default()).unwrap();
            assert!(
                (est.offset_us - offset as f64).abs() <= 30.0,
                "offset {offset}: got {est:?}"
            );
            assert!(est.correlation > 0.9, "{est:?}");
            assert!(est.drift_ppm.abs() < 250.0, "{est:?}");
        }
    }

    #[test]
    fn recovers_drift() {
        // 200 ppm over 3.75 s of recording is 750 µs of change.
        let (events, changes) = scene(5_000, 200.0, 600);
        let est = estimate_activity_offset(&events, &changes, &ActivityOptions::default()).unwrap();
        assert_eq!(est.segments.len(), 4);
        assert!((est.drift_ppm - 200.0).abs() < 40.0, "{est:?}");
        let expected_at_ref = 5_000.0 + 200e-6 * (est.reference_us - 1_000_000) as f64;
        assert!((est.offset_us - expected_at_ref).abs() < 30.0, "{est:?}");
    }

    #[test]
    fn degenerate_input_is_an_error_not_nan() {
        let (events, changes) = scene(0, 0.0, 40);
        let opts = ActivityOptions::default();
        assert!(matches!(
            estimate_activity_offset(&[], &changes, &opts),
            Err(CalibError::TooFew { .. })
        ));
        assert!(matches!(
            estimate_activity_offset(&events, &changes[..2], &opts),
            Err(CalibError::TooFew { .. })
        ));
        // A static scene: nothing changes, so nothing links the clocks.
        let flat: Vec<FrameChange> = changes
            .iter()
            .map(|c| FrameChange { change: 1.0, ..*c })
            .collect();
        let e = estimate_activity_offset(&events, &flat, &opts).unwrap_err();
        assert!(e.to_string().contains("do not vary"), "{e}");
        let mut bad = changes.clone();
        bad[3].change = f64::NAN;
        assert!(matches!(
            estimate_activity_offset(&events, &bad, &opts),
            Err(CalibError::NonFinite { index: 3, .. })
        ));
        let mut unsorted = events.clone();
        unsorted.swap(0, 5);
        if unsorted[0] != unsorted[5] {
            assert!(estimate_activity_offset(&unsorted, &changes, &opts).is_err());
        }
    }
}
