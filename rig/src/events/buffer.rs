/// Contrast-detection (CD) events in columnar (struct-of-arrays) layout.
///
/// Columns keep the hot loops of decoders and algorithms vectorisable and let a digest or an
/// accumulation touch only the fields it needs. All four columns always have the same length;
/// the fields are public so decoders can fill them without a per-event call, and
/// [`EventBuffer::check_consistent`] guards that invariant where buffers come from outside.
///
/// `t` is absolute microseconds on the event clock. Buffers produced by this crate's decoders are
/// sorted by `t` (non-decreasing), which the time-range slicing relies on.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct EventBuffer {
    pub x: Vec<u16>,
    pub y: Vec<u16>,
    pub t: Vec<i64>,
    /// `true` = ON (brightness increase), `false` = OFF.
    pub on: Vec<bool>,
}

/// An [`EventBuffer`] whose columns differ in length (each column's length).
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("event columns differ in length: t {t}, x {x}, y {y}, on {on}")]
pub struct ColumnLengthError {
    pub t: usize,
    pub x: usize,
    pub y: usize,
    pub on: usize,
}

/// A borrowed, contiguous run of events (same columns as [`EventBuffer`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EventSlice<'a> {
    pub x: &'a [u16],
    pub y: &'a [u16],
    pub t: &'a [i64],
    pub on: &'a [bool],
}

impl EventBuffer {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn with_capacity(n: usize) -> Self {
        Self {
            x: Vec::with_capacity(n),
            y: Vec::with_capacity(n),
            t: Vec::with_capacity(n),
            on: Vec::with_capacity(n),
        }
    }

    #[inline]
    pub fn len(&self) -> usize {
        self.as_slice().len()
    }

    #[inline]
    pub fn is_empty(&self) -> bool {
        self.as_slice().is_empty()
    }

    #[inline(always)]
    pub fn push(&mut self, x: u16, y: u16, t: i64, on: bool) {
        self.x.push(x);
        self.y.push(y);
        self.t.push(t);
        self.on.push(on);
    }

    #[inline]
    pub fn reserve(&mut self, additional: usize) {
        self.x.reserve(additional);
        self.y.reserve(additional);
        self.t.reserve(additional);
        self.on.reserve(additional);
    }

    /// [`Self::reserve`] that gives up (leaving the columns as they are) where the memory is
    /// not available, instead of aborting: for room that is only a guess.
    pub fn try_reserve(&mut self, additional: usize) -> bool {
        self.x.try_reserve(additional).is_ok()
            && self.y.try_reserve(additional).is_ok()
            && self.t.try_reserve(additional).is_ok()
            && self.on.try_reserve(additional).is_ok()
    }

    pub fn clear(&mut self) {
        self.x.clear();
        self.y.clear();
        self.t.clear();
        self.on.clear();
    }

    /// Appends all events of `other`.
    pub fn extend_from_slice(&mut self, other: EventSlice<'_>) {
        self.x.extend_from_slice(other.x);
        self.y.extend_from_slice(other.y);
        self.t.extend_from_slice(other.t);
        self.on.extend_from_slice(other.on);
    }

    /// Removes the first `n` events (used by streaming writers that keep a tail).
    pub fn drain_front(&mut self, n: usize) {
        self.x.drain(..n);
        self.y.drain(..n);
        self.t.drain(..n);
        self.on.drain(..n);
    }

    /// Panics-free invariant check for buffers assembled by hand.
    pub fn check_consistent(&self) -> Result<(), ColumnLengthError> {
        let n = self.t.len();
        if self.x.len() != n || self.y.len() != n || self.on.len() != n {
            return Err(ColumnLengthError {
                t: n,
                x: self.x.len(),
                y: self.y.len(),
                on: self.on.len(),
            });
        }
        Ok(())
    }

    #[inline]
    pub fn as_slice(&self) -> EventSlice<'_> {
        EventSlice {
            x: &self.x,
            y: &self.y,
            t: &self.t,
            on: &self.on,
        }
    }

    /// Events with `t_begin <= t < t_end` (binary search; requires sorted `t`).
    pub fn time_range(&self, t_begin: i64, t_end: i64) -> EventSlice<'_> {
        self.as_slice().time_range(t_begin, t_end)
    }

    /// Copies the events with `y_begin <= y < y_end`, in order.
    pub fn rows(&self, y_begin: u16, y_end: u16) -> EventBuffer {
        self.as_slice().rows(y_begin, y_end)
    }
}

impl<'a> EventSlice<'a> {
    #[inline]
    pub fn len(&self) -> usize {
        self.t.len()
    }

    #[inline]
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// Events `begin..end` by index.
    pub fn range(&self, begin: usize, end: usize) -> EventSlice<'a> {
        EventSlice {
            x: &self.x[begin..end],
            y: &self.y[begin..end],
            t: &self.t[begin..end],
            on: &self.on[begin..end],
        }
    }

    /// Events with `t_begin <= t < t_end`. `t` must be sorted (decoders guarantee it).
    pub fn time_range(&self, t_begin: i64, t_end: i64) -> EventSlice<'a> {
        let begin = self.t.partition_point(|&t| t < t_begin);
        let end = self.t.partition_point(|&t| t < t_end).max(begin);
        self.range(begin, end)
    }

    /// Copies the events with `y_begin <= y < y_end`, in order.
    pub fn rows(&self, y_begin: u16, y_end: u16) -> EventBuffer {
        let mut out = EventBuffer::new();
        for i in 0..self.len() {
            let y = self.y[i];
            if y >= y_begin && y < y_end {
                out.push(self.x[i], y, self.t[i], self.on[i]);
            }
        }
        out
    }

    pub fn to_buffer(&self) -> EventBuffer {
        let mut out = EventBuffer::with_capacity(self.len());
        out.extend_from_slice(*self);
        out
    }

    /// Index of the first event whose time is below its predecessor's, if any.
    pub fn first_unsorted(&self) -> Option<usize> {
        self.t.windows(2).position(|w| w[1] < w[0]).map(|i| i + 1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_reservation_the_memory_cannot_hold_is_refused_not_fatal() {
        let mut b = sample();
        assert!(!b.try_reserve(usize::MAX / 4));
        assert_eq!(b, sample(), "the columns are left as they were");
        assert!(b.try_reserve(1000));
        assert!(b.t.capacity() >= b.len() + 1000);
    }

    fn sample() -> EventBuffer {
        let mut b = EventBuffer::new();
        for (i, t) in [10, 20, 20, 30, 45].into_iter().enumerate() {
            b.push(i as u16, (i * 2) as u16, t, i % 2 == 0);
        }
        b
    }

    #[test]
    fn time_range_is_half_open() {
        let b = sample();
        assert_eq!(b.time_range(20, 30).t, &[20, 20]);
        assert_eq!(b.time_range(0, 100).len(), 5);
        assert_eq!(b.time_range(31, 45).len(), 0);
        assert_eq!(b.time_range(45, 46).x, &[4]);
        assert!(b.time_range(50, 10).is_empty());
    }

    #[test]
    fn rows_filters_by_y() {
        let b = sample();
        let r = b.rows(2, 7);
        assert_eq!(r.y, vec![2, 4, 6]);
        assert_eq!(r.t, vec![20, 20, 30]);
    }

    #[test]
    fn consistency_and_order_checks() {
        let mut b = sample();
        assert!(b.check_consistent().is_ok());
        assert_eq!(b.as_slice().first_unsorted(), None);
        b.t[3] = 5;
        assert_eq!(b.as_slice().first_unsorted(), Some(3));
        b.x.pop();
        let e = b.check_consistent().unwrap_err();
        assert_eq!((e.t, e.x), (b.t.len(), b.t.len() - 1));
        assert!(
            e.to_string().starts_with("event columns differ in length"),
            "{e}"
        );
    }
}
