//! One RS frame's events, validated, and the single pass over them that every consumer shares.
use evshutter_rig::events::EventSlice;
use rayon::prelude::*;

use super::{FnfError, RowClock};
use crate::correct::alignment::{ClippedHomography, EventToFrame, Identity, MapPoint, Mapping};
use crate::timing::RowTiming;

/// An event in frame coordinates, with the mid-exposure time of the frame row it landed on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MappedEvent {
    /// Frame coordinates (pixel centres at integers; integers under the identity).
    pub x: f32,
    pub y: f32,
    /// Absolute time, µs.
    pub t: i64,
    pub on: bool,
    /// Mid-exposure of the event's frame row, µs (interpolated between rows when `y` is real).
    pub row_mid: i64,
    /// The frame pixel when the position is one exactly (the identity alignment), so
    /// accumulations need no float-to-index work; `None` for sub-pixel positions.
    pub pixel: Option<(u16, u16)>,
}

/// What one pass saw.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PassCounts {
    /// Events in the pass's time span.
    pub in_span: usize,
    /// Of those, events the alignment maps outside the frame (dropped).
    pub outside_frame: usize,
}

/// The events of one RS frame with its row timing, alignment and reference time, checked once
/// so that passes need no per-event error handling.
#[derive(Clone, Debug)]
pub struct FnfFrame<'a> {
    events: EventSlice<'a>,
    alignment: &'a EventToFrame,
    clock: RowClock,
    t_ref_us: i64,
}

impl<'a> FnfFrame<'a> {
    /// Checks the events (equal column lengths, not empty, sorted by time, inside the event
    /// sensor, some inside the frame's time span), that the timing's height is the alignment's
    /// frame height, and that `t_ref_us` lies in the frame's window ([`RowClock::t_ref_window`]).
    pub fn new(
        events: EventSlice<'a>,
        timing: &RowTiming,
        alignment: &'a EventToFrame,
        t_ref_us: i64,
    ) -> Result<Self, FnfError> {
        let (_, frame_height) = alignment.frame_size();
        if timing.height as usize != frame_height {
            return Err(FnfError::HeightMismatch {
                timing: timing.height,
                frame: frame_height,
            });
        }
        check_events(events, alignment)?;
        let clock = RowClock::new(timing);
        let (start, end) = clock.exposure_span();
        let first = events.t[0];
        let last = events.t[events.len() - 1];
        let begin = events.t.partition_point(|&t| t < start);
        if begin == events.len() || events.t[begin] > end {
            return Err(FnfError::NoOverlap {
                first,
                last,
                start,
                end,
            });
        }
        let frame = Self {
            events,
            alignment,
            clock,
            t_ref_us,
        };
        frame.check_t_ref(t_ref_us)?;
        Ok(frame)
    }

    /// The same frame at another reference time.
    pub fn with_t_ref(&self, t_ref_us: i64) -> Result<Self, FnfError> {
        self.check_t_ref(t_ref_us)?;
        Ok(Self {
            t_ref_us,
            ..self.clone()
        })
    }

    pub fn check_t_ref(&self, t_ref: i64) -> Result<(), FnfError> {
        let (start, end) = self.clock.t_ref_window();
        if t_ref < start || t_ref > end {
            return Err(FnfError::TrefOutside { t_ref, start, end });
        }
        Ok(())
    }

    pub fn events(&self) -> EventSlice<'a> {
        self.events
    }
    pub fn alignment(&self) -> &'a EventToFrame {
        self.alignment
    }
    pub fn clock(&self) -> &RowClock {
        &self.clock
    }
    pub fn t_ref_us(&self) -> i64 {
        self.t_ref_us
    }
    /// Frame (width, height).
    pub fn frame_size(&self) -> (usize, usize) {
        self.alignment.frame_size()
    }

    /// Calls `f` for every event with `lo <= t < hi` that lands in the frame, in time order:
    /// one pass, no allocation. The loop is compiled once per mapping kind. `integer_rows`
    /// says the mapping is the identity (event pixel = frame pixel).
    pub fn for_each_mapped(&self, lo: i64, hi: i64, f: impl FnMut(MappedEvent)) -> PassCounts {
        let slice = self.events.time_range(lo, hi);
        let outside_frame = match self.alignment.mapping() {
            Mapping::Identity => run(&Identity, true, slice, &self.clock, f),
            Mapping::Homography(h) => run::<ClippedHomography, _>(h, false, slice, &self.clock, f),
        };
        PassCounts {
            in_span: slice.len(),
            outside_frame,
        }
    }
}

impl FnfFrame<'_> {
    /// The counts a pass over `[lo, hi)` would report, without visiting the events under the
    /// identity alignment (nothing maps outside the frame; the count is a binary search).
    pub fn count_span(&self, lo: i64, hi: i64) -> PassCounts {
        let slice = self.events.time_range(lo, hi);
        let outside_frame = match self.alignment.mapping() {
            Mapping::Identity => 0,
            Mapping::Homography(h) => slice
                .x
                .iter()
                .zip(slice.y)
                .filter(|(&x, &y)| h.map(x, y).is_none())
                .count(),
        };
        PassCounts {
            in_span: slice.len(),
            outside_frame,
        }
    }
}

#[inline(always)]
fn run<M: MapPoint, F: FnMut(MappedEvent)>(
    map: &M,
    integer_rows: bool,
    events: EventSlice<'_>,
    clock: &RowClock,
    mut f: F,
) -> usize {
    let mut outside = 0;
    let columns = events
        .x
        .iter()
        .zip(events.y)
        .zip(events.t.iter().zip(events.on));
    for ((&ex, &ey), (&t, &on)) in columns {
        let Some((x, y)) = map.map(ex, ey) else {
            outside += 1;
            continue;
        };
        let (row_mid, pixel) = if integer_rows {
            (clock.mid(ey as usize), Some((ex, ey)))
        } else {
            (clock.mid_at(y), None)
        };
        f(MappedEvent {
            x,
            y,
            t,
            on,
            row_mid,
            pixel,
        });
    }
    outside
}

/// Equal columns, not empty, sorted, inside the event sensor.
fn check_events(events: EventSlice<'_>, alignment: &EventToFrame) -> Result<(), FnfError> {
    let n = events.t.len();
    if events.x.len() != n || events.y.len() != n || events.on.len() != n {
        return Err(FnfError::EventColumns {
            t: n,
            x: events.x.len(),
            y: events.y.len(),
            on: events.on.len(),
        });
    }
    if n == 0 {
        return Err(FnfError::NoEvents);
    }
    // Chunks in parallel, each compared across its start too; no early exit inside a chunk,
    // so the comparisons vectorise.
    let sorted = events.t.par_chunks(1 << 14).enumerate().all(|(k, chunk)| {
        let prev = if k == 0 {
            chunk[0]
        } else {
            events.t[k * (1 << 14) - 1]
        };
        prev <= chunk[0] && chunk.windows(2).fold(true, |ok, w| ok & (w[0] <= w[1]))
    });
    if !sorted {
        let index = events.first_unsorted().expect("an unsorted pair");
        return Err(FnfError::Unsorted {
            index,
            t: events.t[index],
            previous: events.t[index - 1],
        });
    }
    let geometry = alignment.event_geometry();
    // Column maxima vectorise; the offending index is searched only when there is one.
    let (max_x, max_y) = rayon::join(
        || {
            events
                .x
                .par_chunks(1 << 15)
                .map(|c| c.iter().copied().max().unwrap_or(0))
                .max()
        },
        || {
            events
                .y
                .par_chunks(1 << 15)
                .map(|c| c.iter().copied().max().unwrap_or(0))
                .max()
        },
    );
    let (max_x, max_y) = (max_x.unwrap_or(0), max_y.unwrap_or(0));
    if max_x >= geometry.width || max_y >= geometry.height {
        let index = (0..n)
            .find(|&i| !geometry.contains(events.x[i], events.y[i]))
            .expect("a coordinate is out of range");
        return Err(FnfError::OutsideGeometry {
            index,
            x: events.x[index],
            y: events.y[index],
            geometry,
        });
    }
    Ok(())
}
