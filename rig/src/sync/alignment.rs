//! The first pairing of frames with windows, by exposure index, to seed the clock fit.
//!
//! The two clocks differ by seconds, so times alone cannot say which window is which frame. What
//! both sides do share is the exposure sequence: frame ids count exposures (a gap is a dropped
//! frame), and window starts step by one period (a double step is a lost window). So each side
//! gets an integer exposure index, and the pairing is the index shift `c` (window index − frame
//! index) under which the most frames find a window.
//!
//! The shift is only decided by irregularities: lost windows, dropped frames, and where each
//! sequence begins and ends. A perfectly regular stream with more windows than frames, or whose
//! first and last frames were both dropped, fits several shifts equally well; then a coarse offset
//! hint (host arrival times are good to a few ms) chooses among them, or the caller gets
//! [`SyncError::AmbiguousAlignment`] — never a silent guess.
use super::edges::ExposureWindow;
use super::frames::{device_period_us, FrameStamp};
use super::grid::{index_on_grid, GridSlot};
use super::robust::median_i64;
use super::SyncError;

/// The result of index alignment.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Bootstrap {
    /// (frame index, window index) pairs in the input slices.
    pub pairs: Vec<(usize, usize)>,
    /// Median period between exposures on the event clock, µs.
    pub event_period_us: f64,
}

/// Pair frames with windows by exposure index. `frames` must be validated (strictly increasing
/// ids and device times) and `windows` sorted by start.
pub(crate) fn bootstrap_pairs(
    frames: &[FrameStamp],
    windows: &[ExposureWindow],
    offset_hint_us: Option<i64>,
) -> Result<Bootstrap, SyncError> {
    if windows.len() < 2 {
        return Err(SyncError::TooFew {
            what: "exposure windows",
            needed: 2,
            got: windows.len(),
        });
    }
    let starts: Vec<i64> = windows.iter().map(|w| w.start).collect();
    let period = event_period(&starts).ok_or(SyncError::DegenerateFit {
        reason: "all exposure windows start at the same time",
    })?;
    let window_index: Vec<Option<i64>> = index_on_grid(&starts, period)
        .into_iter()
        .map(GridSlot::index)
        .collect();
    let frame_index = frame_indices(frames)?;
    check_span("frame ids", frame_index.last().copied().unwrap_or(0))?;
    let (lo, hi) = window_index
        .iter()
        .flatten()
        .fold((i64::MAX, i64::MIN), |(lo, hi), &n| (lo.min(n), hi.max(n)));
    check_span("window starts", hi.saturating_sub(lo))?;

    let shifts = best_shifts(&frame_index, &window_index);
    let best = shifts.first().map_or(0, |s| s.1);
    if best < 2 {
        return Err(SyncError::TooFew {
            what: "frames matched to windows by index",
            needed: 2,
            got: best,
        });
    }
    let tied: Vec<i64> = shifts.iter().filter(|s| s.1 == best).map(|s| s.0).collect();
    let by_offset: Vec<(i64, i64)> = tied
        .iter()
        .map(|&c| {
            let pairs = pairs_for_shift(&frame_index, &window_index, c);
            (c, implied_offset(frames, windows, &pairs))
        })
        .collect();
    let shift = match (by_offset.len(), offset_hint_us) {
        (1, _) => by_offset[0].0,
        (_, Some(hint)) => by_offset
            .iter()
            .min_by_key(|(_, off)| off.abs_diff(hint))
            .map_or(by_offset[0].0, |&(c, _)| c),
        (n, None) => {
            return Err(SyncError::AmbiguousAlignment {
                matches: best,
                candidates: n,
                offsets_us: by_offset.iter().take(8).map(|&(_, o)| o).collect(),
            })
        }
    };
    Ok(Bootstrap {
        pairs: pairs_for_shift(&frame_index, &window_index, shift),
        event_period_us: period,
    })
}

/// Most exposures one alignment may span (2^22: over 7 hours at 160 fps). Index alignment uses
/// bitsets over the span, so a span beyond any real recording (a corrupt id counter, glitches a
/// µs apart) must be refused rather than allocated.
const MAX_INDEX_SPAN: i64 = 1 << 22;

fn check_span(what: &'static str, span: i64) -> Result<(), SyncError> {
    if span > MAX_INDEX_SPAN {
        return Err(SyncError::IndexSpanTooLarge {
            what,
            span,
            limit: MAX_INDEX_SPAN,
        });
    }
    Ok(())
}

/// The typical step between consecutive window starts, µs: the median of the positive steps, so
/// a few lost windows (double steps) and glitches (short steps) do not move it.
fn event_period(starts: &[i64]) -> Option<f64> {
    let steps: Vec<i64> = starts
        .windows(2)
        .map(|p| p[1] - p[0])
        .filter(|&d| d > 0)
        .collect();
    median_i64(&steps).map(|p| p as f64)
}

/// Exposure index of each frame: its id relative to the first frame.
///
/// Ids must agree roughly with device times: a jump in ids far beyond what the device time gap
/// allows is a corrupt counter, and trusting it would both mis-pair frames and size the index
/// space by the jump.
fn frame_indices(frames: &[FrameStamp]) -> Result<Vec<i64>, SyncError> {
    let device_period = device_period_us(frames);
    let mut index = Vec::with_capacity(frames.len());
    for (i, f) in frames.iter().enumerate() {
        if i > 0 {
            let prev = frames[i - 1];
            let ids = f.id - prev.id;
            let allowed = 4.0 * (f.device_t - prev.device_t) as f64 / device_period + 16.0;
            if ids as f64 > allowed {
                return Err(SyncError::FrameIdJump {
                    index: i,
                    prev_id: prev.id,
                    id: f.id,
                    device_gap_us: f.device_t - prev.device_t,
                    device_period_us: device_period,
                });
            }
        }
        index.push((f.id - frames[0].id) as i64);
    }
    Ok(index)
}

/// A set of non-negative indices as bits, for fast overlap counts.
struct Bits {
    words: Vec<u64>,
}

impl Bits {
    fn new(indices: impl Iterator<Item = usize>, len: usize) -> Self {
        let mut words = vec![0u64; len.div_ceil(64) + 1];
        for i in indices {
            words[i / 64] |= 1 << (i % 64);
        }
        Self { words }
    }

    /// The word of bits `64·w + shift ..`, i.e. this set shifted down by `shift`.
    fn word_shifted(&self, w: usize, shift: usize) -> u64 {
        let (q, r) = (w + shift / 64, shift % 64);
        let lo = self.words.get(q).copied().unwrap_or(0);
        if r == 0 {
            return lo;
        }
        let hi = self.words.get(q + 1).copied().unwrap_or(0);
        (lo >> r) | (hi << (64 - r))
    }

    /// How many i are in `self` with i + shift in `other`.
    fn overlap(&self, other: &Bits, shift: usize) -> usize {
        self.words
            .iter()
            .enumerate()
            .map(|(w, &a)| (a & other.word_shifted(w, shift)).count_ones() as usize)
            .sum()
    }
}

/// Every shift (window index − frame index) that could be best, with its match count, best
/// first; ties keep ascending shift order.
///
/// A shift's count cannot exceed the number of frames whose shifted index falls inside the window
/// index range, nor the windows inside the shifted frame range; shifts are tried in order of that
/// bound and the search stops once the bound drops below the best count, so a typical recording
/// costs a few bitset passes instead of one per possible shift.
fn best_shifts(frame_index: &[i64], window_index: &[Option<i64>]) -> Vec<(i64, usize)> {
    let windows: Vec<i64> = window_index.iter().flatten().copied().collect();
    let (Some(&w_min), Some(&k_max)) = (windows.iter().min(), frame_index.last()) else {
        return Vec::new();
    };
    let w_len = (windows.iter().max().copied().unwrap_or(w_min) - w_min + 1) as usize;
    let k_len = (k_max + 1) as usize;
    let w_bits = Bits::new(windows.iter().map(|&n| (n - w_min) as usize), w_len);
    let k_bits = Bits::new(frame_index.iter().map(|&k| k as usize), k_len);

    let prefix = |len: usize, idx: &mut dyn Iterator<Item = usize>| -> Vec<usize> {
        let mut count = vec![0usize; len + 1];
        for i in idx {
            count[i + 1] += 1;
        }
        for i in 0..len {
            count[i + 1] += count[i];
        }
        count
    };
    let w_prefix = prefix(w_len, &mut windows.iter().map(|&n| (n - w_min) as usize));
    let k_prefix = prefix(k_len, &mut frame_index.iter().map(|&k| k as usize));
    let in_range = |p: &[usize], lo: i64, hi: i64| -> usize {
        let len = (p.len() - 1) as i64;
        let (lo, hi) = (lo.clamp(0, len), (hi + 1).clamp(0, len));
        if hi <= lo {
            0
        } else {
            p[hi as usize] - p[lo as usize]
        }
    };

    // s = (window index − w_min) − frame index.
    let count_at = |s: i64| -> usize {
        if s >= 0 {
            k_bits.overlap(&w_bits, s as usize)
        } else {
            w_bits.overlap(&k_bits, s.unsigned_abs() as usize)
        }
    };
    let bound_at = |s: i64| -> usize {
        let frames_in = in_range(&k_prefix, -s, w_len as i64 - 1 - s);
        let windows_in = in_range(&w_prefix, s, s + k_len as i64 - 1);
        frames_in.min(windows_in)
    };
    // The two natural alignments (first frame on first window, last on last) give a count that
    // the best must reach, so only shifts whose bound reaches it are kept as candidates.
    let floor = count_at(0)
        .max(count_at(w_len as i64 - k_len as i64))
        .max(1);
    let mut candidates: Vec<(i64, usize)> = (-(k_len as i64 - 1)..=(w_len as i64 - 1))
        .filter_map(|s| {
            let bound = bound_at(s);
            (bound >= floor).then_some((s, bound))
        })
        .collect();
    candidates.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));

    let mut scored: Vec<(i64, usize)> = Vec::new();
    let mut best = 0usize;
    for (s, bound) in candidates {
        if bound < best {
            break;
        }
        let count = count_at(s);
        best = best.max(count);
        scored.push((s + w_min, count));
    }
    scored.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    scored
}

/// (frame, window) pairs whose indices differ by `shift`.
fn pairs_for_shift(
    frame_index: &[i64],
    window_index: &[Option<i64>],
    shift: i64,
) -> Vec<(usize, usize)> {
    let mut by_index: Vec<(i64, usize)> = window_index
        .iter()
        .enumerate()
        .filter_map(|(j, n)| n.map(|n| (n, j)))
        .collect();
    by_index.sort_unstable();
    frame_index
        .iter()
        .enumerate()
        .filter_map(|(i, &k)| {
            by_index
                .binary_search_by_key(&(k + shift), |&(n, _)| n)
                .ok()
                .map(|pos| (i, by_index[pos].1))
        })
        .collect()
}

/// The coarse offset event − device that a pairing implies: the median over its first pairs (the
/// start of the recording, where drift has not yet moved it).
fn implied_offset(
    frames: &[FrameStamp],
    windows: &[ExposureWindow],
    pairs: &[(usize, usize)],
) -> i64 {
    let diffs: Vec<i64> = pairs
        .iter()
        .take(31)
        .map(|&(i, j)| windows[j].start - frames[i].device_t)
        .collect();
    median_i64(&diffs).unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::super::edges::WindowOrigin;
    use super::*;

    fn windows(starts: &[i64]) -> Vec<ExposureWindow> {
        starts
            .iter()
            .map(|&s| ExposureWindow {
                start: s,
                end: s + 100,
                origin: WindowOrigin::Measured,
            })
            .collect()
    }

    fn frames(ids: &[u64], device0: i64, period: i64) -> Vec<FrameStamp> {
        ids.iter()
            .map(|&id| FrameStamp {
                id,
                device_t: device0 + id as i64 * period,
            })
            .collect()
    }

    #[test]
    fn bits_overlap_matches_naive_count() {
        let a: Vec<usize> = (0..300).filter(|i| i % 3 != 0).collect();
        let b: Vec<usize> = (0..400).filter(|i| i % 7 != 2).collect();
        let (ba, bb) = (
            Bits::new(a.iter().copied(), 300),
            Bits::new(b.iter().copied(), 400),
        );
        for shift in [0usize, 1, 5, 63, 64, 65, 130, 399, 500] {
            let naive = a.iter().filter(|&&i| b.contains(&(i + shift))).count();
            assert_eq!(ba.overlap(&bb, shift), naive, "shift {shift}");
        }
    }

    #[test]
    fn lost_windows_decide_the_shift() {
        // Windows for exposures 0..20 except 7 and 13; frames 0..20 with 4 dropped.
        let starts: Vec<i64> = (0..20)
            .filter(|k| *k != 7 && *k != 13)
            .map(|k| 9_000_000 + k * 10_000)
            .collect();
        let w = windows(&starts);
        let ids: Vec<u64> = (100..120).filter(|&id| id != 104).collect();
        let f = frames(&ids, 0, 10_000);
        let b = bootstrap_pairs(&f, &w, None).unwrap();
        for &(i, j) in &b.pairs {
            assert_eq!(w[j].start - f[i].device_t, 9_000_000 - 1_000_000);
        }
        assert_eq!(b.pairs.len(), 17);
        assert_eq!(b.event_period_us, 10_000.0);
    }

    #[test]
    fn regular_stream_with_extra_windows_needs_a_hint() {
        let starts: Vec<i64> = (0..30).map(|k| 5_000_000 + k * 10_000).collect();
        let w = windows(&starts);
        let ids: Vec<u64> = (0..20).collect();
        let f = frames(&ids, 0, 10_000);
        let err = bootstrap_pairs(&f, &w, None).unwrap_err();
        assert!(matches!(
            err,
            SyncError::AmbiguousAlignment {
                matches: 20,
                candidates: 11,
                ..
            }
        ));
        let b = bootstrap_pairs(&f, &w, Some(5_031_000)).unwrap();
        let (i, j) = b.pairs[0];
        assert_eq!(w[j].start - f[i].device_t, 5_030_000);
    }

    #[test]
    fn absurd_index_span_is_refused_not_allocated() {
        // Two frames 2^23 ids apart: consistent with their device times, but far beyond any
        // recording the bitsets are meant for.
        let f = vec![
            FrameStamp { id: 0, device_t: 0 },
            FrameStamp {
                id: 1 << 23,
                device_t: 1 << 40,
            },
        ];
        let w = windows(&[0, 10_000, 20_000]);
        assert!(matches!(
            bootstrap_pairs(&f, &w, None),
            Err(SyncError::IndexSpanTooLarge {
                what: "frame ids",
                ..
            })
        ));
    }

    #[test]
    fn absurd_id_jump_is_an_error() {
        let f = vec![
            FrameStamp { id: 0, device_t: 0 },
            FrameStamp {
                id: 1,
                device_t: 10_000,
            },
            FrameStamp {
                id: 1_000_000_000,
                device_t: 20_000,
            },
        ];
        let w = windows(&[0, 10_000, 20_000]);
        assert!(matches!(
            bootstrap_pairs(&f, &w, None),
            Err(SyncError::FrameIdJump { index: 2, .. })
        ));
    }
}
