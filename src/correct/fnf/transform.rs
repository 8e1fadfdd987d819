//! Filter and Flip (the paper's Sec. 3.2) on a validated frame.
use super::{FnfFrame, PassCounts};

/// Which side of t_ref a kept event lies on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Side {
    /// `t_ref <= t < t_y`: kept as it is.
    After,
    /// `t_y <= t < t_ref`: polarity inverted, time mirrored around t_ref.
    Before,
}

impl Side {
    /// FnF's filter for one event of a row with mid-exposure `row_mid`.
    ///
    /// Both windows are half-open, `[min, max)`, with the convention the whole crate uses: the
    /// brightness *at* time t includes the events stamped before t, not those stamped at t. So
    /// the change from t_ref to t_y (t_y > t_ref) is the events in `[t_ref, t_y)`, the change
    /// from t_y to t_ref (t_y < t_ref) the events in `[t_y, t_ref)`, and a row exposed exactly
    /// at t_ref keeps nothing.
    #[inline(always)]
    pub fn of(t: i64, row_mid: i64, t_ref: i64) -> Option<Side> {
        if row_mid > t_ref {
            (t >= t_ref && t < row_mid).then_some(Side::After)
        } else {
            (t >= row_mid && t < t_ref).then_some(Side::Before)
        }
    }
}

/// One transformed event: brightness change in the direction GS (t_ref) → RS (t_y).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FnfEvent {
    /// Frame coordinates.
    pub x: f32,
    pub y: f32,
    /// Flipped time: `t` after t_ref, `2·t_ref − t` before it; always in `[t_ref, t_ref + span]`.
    pub t: i64,
    /// Flipped polarity (`true` = brighter towards the RS time).
    pub on: bool,
    pub side: Side,
    /// `|t_y − t_ref|` of the event's row: how long this row's transformed stream runs.
    pub span_us: i64,
}

impl FnfEvent {
    /// Time since t_ref in the transformed stream (≥ 0).
    #[inline]
    pub fn dt_us(&self, t_ref: i64) -> i64 {
        self.t - t_ref
    }
    /// The sensor's polarity before flipping (which threshold, C+ or C−, it crossed).
    #[inline]
    pub fn original_on(&self) -> bool {
        self.on ^ (self.side == Side::Before)
    }
    /// Real time relative to t_ref (negative before it).
    #[inline]
    pub fn offset_us(&self, t_ref: i64) -> i64 {
        match self.side {
            Side::After => self.t - t_ref,
            Side::Before => t_ref - self.t,
        }
    }
}

/// What a transform kept.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FnfCounts {
    pub pass: PassCounts,
    /// Events inside their row's FnF window.
    pub kept: usize,
    pub flipped: usize,
}

/// The transformed stream `E_gs→rs` of a frame, columnar, in the input's order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FnfEvents {
    pub t_ref_us: i64,
    pub frame_width: usize,
    pub frame_height: usize,
    /// The longest row span `max_y |t_y − t_ref|` of the frame (not just of kept events): the
    /// global time window of a voxel grid.
    pub max_span_us: i64,
    pub x: Vec<f32>,
    pub y: Vec<f32>,
    pub t: Vec<i64>,
    pub on: Vec<bool>,
    pub side: Vec<Side>,
    pub span_us: Vec<i64>,
    pub counts: FnfCounts,
}

impl FnfEvents {
    pub fn len(&self) -> usize {
        self.t.len()
    }
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }
    pub fn get(&self, i: usize) -> FnfEvent {
        FnfEvent {
            x: self.x[i],
            y: self.y[i],
            t: self.t[i],
            on: self.on[i],
            side: self.side[i],
            span_us: self.span_us[i],
        }
    }
    pub fn iter(&self) -> impl Iterator<Item = FnfEvent> + '_ {
        (0..self.len()).map(|i| self.get(i))
    }
}

impl FnfFrame<'_> {
    /// Visits the transformed events in input (time) order without collecting them.
    pub fn for_each_fnf(&self, mut f: impl FnMut(FnfEvent)) -> FnfCounts {
        let t_ref = self.t_ref_us();
        let (lo, hi) = self.clock().fnf_span(t_ref);
        let mut kept = 0;
        let mut flipped = 0;
        let pass = self.for_each_mapped(lo, hi, |e| {
            let Some(side) = Side::of(e.t, e.row_mid, t_ref) else {
                return;
            };
            kept += 1;
            let (t, on) = match side {
                Side::After => (e.t, e.on),
                Side::Before => {
                    flipped += 1;
                    (2 * t_ref - e.t, !e.on)
                }
            };
            f(FnfEvent {
                x: e.x,
                y: e.y,
                t,
                on,
                side,
                span_us: (e.row_mid - t_ref).abs(),
            });
        });
        FnfCounts {
            pass,
            kept,
            flipped,
        }
    }

    /// The transformed stream as columns.
    pub fn transform(&self) -> FnfEvents {
        let (w, h) = self.frame_size();
        let clock = self.clock();
        let t_ref = self.t_ref_us();
        let max_span_us = (clock.mid(0) - t_ref)
            .abs()
            .max((clock.mid(h - 1) - t_ref).abs());
        let mut out = FnfEvents {
            t_ref_us: t_ref,
            frame_width: w,
            frame_height: h,
            max_span_us,
            ..Default::default()
        };
        let counts = self.for_each_fnf(|e| {
            out.x.push(e.x);
            out.y.push(e.y);
            out.t.push(e.t);
            out.on.push(e.on);
            out.side.push(e.side);
            out.span_us.push(e.span_us);
        });
        out.counts = counts;
        out
    }
}
