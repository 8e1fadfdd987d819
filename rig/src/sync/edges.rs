//! Edge cleaning: one trigger channel in, exposure windows out.
//!
//! A GS camera's exposure-active strobe wired into trigger-in gives one (start, end) edge pair per
//! exposure on the event clock. Real lines lose an edge now and then, and report some twice
//! (contact bounce, an opto output that rings). This step repairs what it can prove and counts
//! everything, so later steps see one window per exposure and the user sees what was repaired.
//!
//! The repairs rest on one assumption, stated here because it is what makes them safe: the
//! exposure length is constant (ExposureAuto off), so the median length of the clean pairs is the
//! length of every exposure. Two exposures cannot overlap, and that decides every case:
//!
//! - a second start less than one exposure after a start (with no end between) would be an
//!   exposure that overlaps the first, so it is a duplicate: the first is kept;
//! - a second start at least one exposure plus a margin later means the first one's end was lost:
//!   it is filled at start + exposure;
//! - the same, mirrored, for two ends without a start between;
//! - a start→end pair longer than two exposures plus a margin holds two exposures whose inner
//!   edges (end of the first, start of the second) were both lost: both are filled;
//! - anything in between the "duplicate" and "lost" bands is ambiguous and left unpaired, counted.
use crate::events::TriggerEvent;

use super::channel::channel_edges;
use super::robust::median_i64;
use super::SyncError;

/// How a frame's exposure window was obtained.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum WindowOrigin {
    /// Both edges were seen on the trigger line.
    Measured,
    /// The start edge was lost; start = end − expected exposure.
    StartFilled,
    /// The end edge was lost; end = start + expected exposure.
    EndFilled,
    /// No edge was seen; both ends come from the clock model and the expected exposure.
    Predicted,
}

impl WindowOrigin {
    /// One of the two edges was filled in from the expected exposure length.
    pub fn is_filled(self) -> bool {
        matches!(self, Self::StartFilled | Self::EndFilled)
    }

    /// The start edge was seen on the line, so it can anchor the clock fit.
    pub fn start_measured(self) -> bool {
        matches!(self, Self::Measured | Self::EndFilled)
    }
}

/// One exposure on the event clock, in integer µs, with where its edges came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct ExposureWindow {
    /// Exposure start, µs on the event clock.
    pub start: i64,
    /// Exposure end, µs on the event clock.
    pub end: i64,
    /// How the window was obtained.
    pub origin: WindowOrigin,
}

impl ExposureWindow {
    /// Exposure length in µs.
    pub fn len_us(&self) -> i64 {
        self.end - self.start
    }

    /// Mid-exposure time (rounded down), the usual timestamp of a GS frame.
    pub fn mid_t(&self) -> i64 {
        self.start + (self.end - self.start).div_euclid(2)
    }
}

/// How to read the strobe line.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EdgeConfig {
    /// The line is inverted (LineInverter on, or an open-drain output read without inversion):
    /// the exposure starts on a falling edge and ends on a rising one.
    pub active_low: bool,
    /// Propagation delay of the exposure-start edge from the camera to trigger-in, µs; subtracted
    /// from every start (e.g. a BFS opto output delays L→H by about 36 µs).
    pub start_delay_us: i64,
    /// Propagation delay of the exposure-end edge, µs; subtracted from every end.
    pub end_delay_us: i64,
    /// A lost edge is filled only if the filled edge lands at least this far (µs) from the next
    /// seen edge; closer than that, the two readings of the data cannot be told apart.
    pub fill_margin_us: i64,
    /// Measured windows whose length differs from the expected exposure by more than this (µs)
    /// are counted as irregular (a jittered edge, or a real change of exposure).
    pub length_tolerance_us: i64,
}

impl Default for EdgeConfig {
    fn default() -> Self {
        Self {
            active_low: false,
            start_delay_us: 0,
            end_delay_us: 0,
            fill_margin_us: 10,
            length_tolerance_us: 5,
        }
    }
}

impl EdgeConfig {
    fn validate(&self) -> Result<(), SyncError> {
        if self.fill_margin_us < 0 {
            return Err(SyncError::config(
                "fill_margin_us",
                self.fill_margin_us,
                "must be ≥ 0",
            ));
        }
        if self.length_tolerance_us < 0 {
            return Err(SyncError::config(
                "length_tolerance_us",
                self.length_tolerance_us,
                "must be ≥ 0",
            ));
        }
        Ok(())
    }
}

/// What edge cleaning saw and did, edge by edge.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EdgeStats {
    /// Edges on the channel as recorded.
    pub edges: usize,
    /// Edges dropped because the same edge (same time, same polarity) came twice in a row.
    pub exact_duplicates: usize,
    /// Start edges dropped because they came while the previous exposure was still open.
    pub duplicate_starts: usize,
    /// End edges dropped because they came less than one exposure after the previous end.
    pub duplicate_ends: usize,
    /// Start edges filled in from end − expected exposure.
    pub filled_starts: usize,
    /// End edges filled in from start + expected exposure.
    pub filled_ends: usize,
    /// Start edges that paired with nothing and could not be repaired unambiguously.
    pub unpaired_starts: usize,
    /// End edges that paired with nothing and could not be repaired unambiguously.
    pub unpaired_ends: usize,
    /// Measured windows whose length is off the expected exposure by more than the tolerance.
    pub irregular_windows: usize,
    /// Median length of the clean start→end pairs, µs: the expected exposure.
    pub expected_exposure_us: i64,
}

impl EdgeStats {
    /// All dropped duplicates, exact or not.
    pub fn duplicates(&self) -> usize {
        self.exact_duplicates + self.duplicate_starts + self.duplicate_ends
    }

    /// All filled edges.
    pub fn filled(&self) -> usize {
        self.filled_starts + self.filled_ends
    }

    /// All edges left unpaired.
    pub fn unpaired(&self) -> usize {
        self.unpaired_starts + self.unpaired_ends
    }
}

/// The exposure windows of one channel, in time order, with the cleaning counts.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ChannelWindows {
    /// The trigger channel read.
    pub channel: u8,
    /// One window per exposure found, ordered by start.
    pub windows: Vec<ExposureWindow>,
    /// What cleaning saw and did.
    pub stats: EdgeStats,
}

/// One edge with its meaning for the exposure, after the wiring's polarity is applied.
#[derive(Clone, Copy, Debug)]
struct Edge {
    t: i64,
    start: bool,
}

/// Clean the edges of `channel` and pair them into exposure windows.
///
/// Fails on an empty stream, a channel with no edges, times that go backwards, or a channel where
/// no start is directly followed by an end (so the exposure length cannot be measured).
pub fn clean_channel(
    triggers: &[TriggerEvent],
    channel: u8,
    config: &EdgeConfig,
) -> Result<ChannelWindows, SyncError> {
    config.validate()?;
    let raw = channel_edges(triggers, channel)?;
    let mut stats = EdgeStats {
        edges: raw.len(),
        ..EdgeStats::default()
    };

    let mut edges: Vec<Edge> = Vec::with_capacity(raw.len());
    for e in &raw {
        let start = e.rising != config.active_low;
        if let Some(prev) = edges.last() {
            if prev.t == e.t && prev.start == start {
                stats.exact_duplicates += 1;
                continue;
            }
        }
        edges.push(Edge { t: e.t, start });
    }

    let clean_lengths: Vec<i64> = edges
        .windows(2)
        .filter(|p| p[0].start && !p[1].start)
        .map(|p| p[1].t - p[0].t)
        .collect();
    let exposure = median_i64(&clean_lengths).ok_or(SyncError::NoExposurePair {
        channel,
        edges: edges.len(),
    })?;
    stats.expected_exposure_us = exposure;

    let mut pairer = Pairer {
        exposure,
        margin: config.fill_margin_us,
        tolerance: config.length_tolerance_us,
        open_start: None,
        last_end: None,
        windows: Vec::new(),
        stats,
    };
    for e in &edges {
        if e.start {
            pairer.start(e.t);
        } else {
            pairer.end(e.t);
        }
    }
    pairer.finish();

    let mut windows = pairer.windows;
    for w in &mut windows {
        w.start -= config.start_delay_us;
        w.end -= config.end_delay_us;
    }
    Ok(ChannelWindows {
        channel,
        windows,
        stats: pairer.stats,
    })
}

/// The pairing state machine: at most one exposure is open at a time.
struct Pairer {
    exposure: i64,
    margin: i64,
    tolerance: i64,
    /// Start of the exposure now open, if any.
    open_start: Option<i64>,
    /// Time of the last end edge seen (kept, filled from a split, or left unpaired).
    last_end: Option<i64>,
    windows: Vec<ExposureWindow>,
    stats: EdgeStats,
}

impl Pairer {
    fn push(&mut self, start: i64, end: i64, origin: WindowOrigin) {
        self.windows.push(ExposureWindow { start, end, origin });
    }

    fn start(&mut self, t: i64) {
        let Some(open) = self.open_start else {
            self.open_start = Some(t);
            return;
        };
        let gap = t - open;
        if gap < self.exposure {
            self.stats.duplicate_starts += 1;
        } else if gap >= self.exposure + self.margin {
            self.push(open, open + self.exposure, WindowOrigin::EndFilled);
            self.stats.filled_ends += 1;
            self.last_end = Some(open + self.exposure);
            self.open_start = Some(t);
        } else {
            self.stats.unpaired_starts += 1;
            self.open_start = Some(t);
        }
    }

    fn end(&mut self, t: i64) {
        if let Some(open) = self.open_start.take() {
            let len = t - open;
            if len >= 2 * self.exposure + self.margin {
                self.push(open, open + self.exposure, WindowOrigin::EndFilled);
                self.push(t - self.exposure, t, WindowOrigin::StartFilled);
                self.stats.filled_ends += 1;
                self.stats.filled_starts += 1;
            } else {
                if (len - self.exposure).abs() > self.tolerance {
                    self.stats.irregular_windows += 1;
                }
                self.push(open, t, WindowOrigin::Measured);
            }
            self.last_end = Some(t);
            return;
        }
        match self.last_end {
            Some(prev) if t - prev < self.exposure => self.stats.duplicate_ends += 1,
            Some(prev) if t - prev < self.exposure + self.margin => {
                self.stats.unpaired_ends += 1;
                self.last_end = Some(t);
            }
            _ => {
                self.push(t - self.exposure, t, WindowOrigin::StartFilled);
                self.stats.filled_starts += 1;
                self.last_end = Some(t);
            }
        }
    }

    /// An exposure still open when the stream ends lost its end edge (or the recording stopped
    /// during it); with a constant exposure its end is known either way.
    fn finish(&mut self) {
        if let Some(open) = self.open_start.take() {
            self.push(open, open + self.exposure, WindowOrigin::EndFilled);
            self.stats.filled_ends += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ev(t: i64, rising: bool) -> TriggerEvent {
        TriggerEvent {
            t,
            channel: 0,
            rising,
        }
    }

    /// Pulses of `len` µs every `period` µs starting at `t0`.
    fn pulses(t0: i64, period: i64, len: i64, n: i64) -> Vec<TriggerEvent> {
        (0..n)
            .flat_map(|k| [ev(t0 + k * period, true), ev(t0 + k * period + len, false)])
            .collect()
    }

    fn clean(events: &[TriggerEvent]) -> ChannelWindows {
        clean_channel(events, 0, &EdgeConfig::default()).unwrap()
    }

    #[test]
    fn clean_stream_pairs_every_pulse() {
        let got = clean(&pulses(1_000, 10_000, 2_000, 5));
        assert_eq!(got.windows.len(), 5);
        assert!(got
            .windows
            .iter()
            .all(|w| w.origin == WindowOrigin::Measured && w.len_us() == 2_000));
        assert_eq!(got.stats.expected_exposure_us, 2_000);
        assert_eq!(got.stats.duplicates() + got.stats.filled(), 0);
    }

    #[test]
    fn duplicates_are_dropped_keeping_the_first() {
        let mut e = pulses(0, 10_000, 2_000, 4);
        e.insert(1, ev(0, true)); // exact duplicate start
        e.insert(3, ev(2_000, false)); // exact duplicate end
        e.insert(5, ev(10_030, true)); // bounce on a start
        e.insert(7, ev(12_040, false)); // bounce on an end
        let got = clean(&e);
        assert_eq!(got.windows, clean(&pulses(0, 10_000, 2_000, 4)).windows);
        assert_eq!(got.stats.exact_duplicates, 2);
        assert_eq!(got.stats.duplicate_starts, 1);
        assert_eq!(got.stats.duplicate_ends, 1);
    }

    #[test]
    fn lost_edges_are_filled() {
        let full = pulses(0, 10_000, 2_000, 6);
        let mut e = full.clone();
        e.remove(11); // last end
        e.remove(7); // end of pulse 3
        e.remove(4); // start of pulse 2
        e.remove(0); // first start
        let got = clean(&e);
        let truth = clean(&full).windows;
        assert_eq!(got.windows.len(), 6);
        for (g, t) in got.windows.iter().zip(&truth) {
            assert_eq!((g.start, g.end), (t.start, t.end));
        }
        let origins: Vec<_> = got.windows.iter().map(|w| w.origin).collect();
        use WindowOrigin::*;
        assert_eq!(
            origins,
            [
                StartFilled,
                Measured,
                StartFilled,
                EndFilled,
                Measured,
                EndFilled
            ]
        );
        assert_eq!((got.stats.filled_starts, got.stats.filled_ends), (2, 2));
    }

    #[test]
    fn lost_inner_edges_of_two_exposures_are_split() {
        let full = pulses(0, 10_000, 2_000, 3);
        let mut e = full.clone();
        e.drain(3..5); // end of pulse 1, start of pulse 2
        let got = clean(&e);
        assert_eq!(
            got.windows
                .iter()
                .map(|w| (w.start, w.end))
                .collect::<Vec<_>>(),
            [(0, 2_000), (10_000, 12_000), (20_000, 22_000)]
        );
        assert_eq!(got.stats.filled(), 2);
    }

    #[test]
    fn ambiguous_edges_are_left_unpaired() {
        // Exposure 2000, a second start 2005 µs after the first: inside the margin band.
        // The end at 22_000 is lost: start 20_000 is followed by start 22_005.
        let mut e = pulses(0, 10_000, 2_000, 2);
        e.extend([ev(20_000, true), ev(22_005, true), ev(24_005, false)]);
        let got = clean(&e);
        assert_eq!(got.stats.unpaired_starts, 1);
        assert_eq!(got.windows.len(), 3);
        assert_eq!(got.windows[2].start, 22_005);
    }

    #[test]
    fn inverted_line_and_delays() {
        let e: Vec<_> = pulses(100, 10_000, 2_000, 3)
            .into_iter()
            .map(|mut e| {
                e.rising = !e.rising;
                e
            })
            .collect();
        let config = EdgeConfig {
            active_low: true,
            start_delay_us: 36,
            end_delay_us: 18,
            ..EdgeConfig::default()
        };
        let got = clean_channel(&e, 0, &config).unwrap();
        assert_eq!((got.windows[0].start, got.windows[0].end), (64, 2_082));
        assert_eq!(got.windows[0].mid_t(), 1_073);
    }

    #[test]
    fn bad_input_is_an_error() {
        let cfg = EdgeConfig::default();
        assert_eq!(clean_channel(&[], 0, &cfg), Err(SyncError::NoEdges));
        assert_eq!(
            clean_channel(&[ev(5, true)], 0, &cfg),
            Err(SyncError::NoExposurePair {
                channel: 0,
                edges: 1
            })
        );
        assert!(matches!(
            clean_channel(&[ev(5, true), ev(9, false)], 2, &cfg),
            Err(SyncError::NoEdgesOnChannel { channel: 2, .. })
        ));
        assert!(matches!(
            clean_channel(&[ev(5, true), ev(3, false)], 0, &cfg),
            Err(SyncError::Unsorted { .. })
        ));
        // Only ends, or ends before starts: no pair, so no exposure length.
        assert!(matches!(
            clean_channel(&[ev(5, false), ev(9, true)], 0, &cfg),
            Err(SyncError::NoExposurePair { .. })
        ));
        let bad = EdgeConfig {
            fill_margin_us: -1,
            ..cfg
        };
        assert!(matches!(
            clean_channel(&pulses(0, 10, 5, 2), 0, &bad),
            Err(SyncError::InvalidConfig { .. })
        ));
    }
}
