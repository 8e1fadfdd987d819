//! Hand-computed FnF cases on a 2×3 frame with rows at 100, 110 and 120 µs.
use evshutter_calibration::Homography;
use evshutter_rig::{EventBuffer, Geometry};

use super::*;
use crate::correct::alignment::EventToFrame;
use crate::timing::RowTiming;

fn events() -> EventBuffer {
    let mut b = EventBuffer::new();
    for (x, y, t, on) in [
        (0, 0, 100, true),  // e0
        (1, 2, 102, false), // e1
        (0, 1, 105, true),  // e2
        (1, 0, 108, false), // e3
        (0, 2, 110, true),  // e4
        (1, 1, 110, false), // e5
        (0, 0, 115, true),  // e6
        (1, 2, 119, true),  // e7
        (0, 2, 120, false), // e8
    ] {
        b.push(x, y, t, on);
    }
    b
}

fn timing(exposure: i64) -> RowTiming {
    RowTiming::new(3, 100, 20, exposure).unwrap()
}

fn identity() -> EventToFrame {
    EventToFrame::identity(Geometry::new(2, 3), 2, 3).unwrap()
}

/// (x, y, t', on', side, span) of every kept event.
fn fnf(t_ref: i64) -> Vec<(f32, f32, i64, bool, Side, i64)> {
    let ev = events();
    let align = identity();
    let frame = FnfFrame::new(ev.as_slice(), &timing(0), &align, t_ref).unwrap();
    let out = frame.transform();
    assert_eq!(out.counts.kept, out.len());
    // Visiting and collecting agree.
    let mut visited = Vec::new();
    frame.for_each_fnf(|e| visited.push(e));
    assert_eq!(visited, out.iter().collect::<Vec<_>>());
    out.iter()
        .map(|e| (e.x, e.y, e.t, e.on, e.side, e.span_us))
        .collect()
}

use Side::{After, Before};

#[test]
fn t_ref_at_the_first_row_keeps_later_events_unchanged() {
    // Row 0 (t_y = t_ref) keeps nothing; row 1 keeps [100, 110): e2; row 2 keeps [100, 120):
    // e1, e4, e7 (e8 at 120 is the row's own time: excluded).
    assert_eq!(
        fnf(100),
        vec![
            (1.0, 2.0, 102, false, After, 20),
            (0.0, 1.0, 105, true, After, 10),
            (0.0, 2.0, 110, true, After, 20),
            (1.0, 2.0, 119, true, After, 20),
        ]
    );
}

#[test]
fn t_ref_in_the_middle_flips_the_rows_above() {
    // Row 0 keeps [100, 110): e0 and e3, flipped: t' = 220 − t, polarity inverted.
    // Row 1 is at t_ref: nothing. Row 2 keeps [110, 120): e4 (exactly at t_ref) and e7.
    assert_eq!(
        fnf(110),
        vec![
            (0.0, 0.0, 120, false, Before, 10),
            (1.0, 0.0, 112, true, Before, 10),
            (0.0, 2.0, 110, true, After, 10),
            (1.0, 2.0, 119, true, After, 10),
        ]
    );
}

#[test]
fn t_ref_at_the_last_row_flips_everything() {
    // Row 0 keeps [100, 120): e0, e3, e6; row 1 keeps [110, 120): e5; t' = 240 − t.
    assert_eq!(
        fnf(120),
        vec![
            (0.0, 0.0, 140, false, Before, 20),
            (1.0, 0.0, 132, true, Before, 20),
            (1.0, 1.0, 130, true, Before, 10),
            (0.0, 0.0, 125, false, Before, 20),
        ]
    );
}

#[test]
fn flipped_events_run_from_gs_to_rs_time() {
    let ev = events();
    let align = identity();
    for t_ref in [100, 104, 110, 117, 120] {
        let frame = FnfFrame::new(ev.as_slice(), &timing(0), &align, t_ref).unwrap();
        let out = frame.transform();
        assert_eq!(
            out.max_span_us,
            (100 - t_ref).abs().max((120 - t_ref).abs())
        );
        for e in out.iter() {
            let dt = e.dt_us(t_ref);
            assert!(dt >= 0 && dt <= e.span_us, "{t_ref}: {e:?}");
            // Undoing the flip gives back an input event.
            let t = t_ref + e.offset_us(t_ref);
            let on = e.original_on();
            assert!((0..ev.len()).any(|i| ev.t[i] == t
                && ev.on[i] == on
                && ev.x[i] as f32 == e.x
                && ev.y[i] as f32 == e.y));
        }
    }
}

#[test]
fn t_ref_outside_the_frame_window_is_an_error() {
    let ev = events();
    let align = identity();
    for t_ref in [99, 121, i64::MIN / 2] {
        let e = FnfFrame::new(ev.as_slice(), &timing(0), &align, t_ref).unwrap_err();
        assert!(
            matches!(
                e,
                FnfError::TrefOutside {
                    start: 100,
                    end: 120,
                    ..
                }
            ),
            "{e}"
        );
        assert!(e.to_string().contains(&t_ref.to_string()), "{e}");
    }
    // With a 4 µs exposure the window is [98, 122]: 99 is inside, and row 0 keeps [99, 100).
    let frame = FnfFrame::new(ev.as_slice(), &timing(4), &align, 99).unwrap();
    let out = frame.transform();
    assert_eq!(out.t.first(), Some(&102));
    assert!(frame.with_t_ref(123).is_err());
    assert_eq!(frame.with_t_ref(122).unwrap().t_ref_us(), 122);
}

#[test]
fn bad_event_streams_are_named() {
    let align = identity();
    let t = timing(0);
    let empty = EventBuffer::new();
    assert_eq!(
        FnfFrame::new(empty.as_slice(), &t, &align, 110).unwrap_err(),
        FnfError::NoEvents
    );
    let mut unsorted = events();
    unsorted.t[3] = 101;
    let e = FnfFrame::new(unsorted.as_slice(), &t, &align, 110).unwrap_err();
    assert_eq!(
        e,
        FnfError::Unsorted {
            index: 3,
            t: 101,
            previous: 105
        }
    );
    let mut outside = events();
    outside.y[5] = 3;
    let e = FnfFrame::new(outside.as_slice(), &t, &align, 110).unwrap_err();
    assert!(matches!(
        e,
        FnfError::OutsideGeometry {
            index: 5,
            x: 1,
            y: 3,
            ..
        }
    ));
    assert!(e.to_string().contains("2x3"), "{e}");
    let mut ragged = events();
    ragged.on.pop();
    assert!(matches!(
        FnfFrame::new(ragged.as_slice(), &t, &align, 110).unwrap_err(),
        FnfError::EventColumns { t: 9, on: 8, .. }
    ));
    let mut late = EventBuffer::new();
    late.push(0, 0, 5_000, true);
    let e = FnfFrame::new(late.as_slice(), &t, &align, 110).unwrap_err();
    assert!(matches!(e, FnfError::NoOverlap { first: 5000, .. }), "{e}");
    let tall = RowTiming::new(4, 100, 20, 0).unwrap();
    assert!(matches!(
        FnfFrame::new(events().as_slice(), &tall, &align, 110).unwrap_err(),
        FnfError::HeightMismatch {
            timing: 4,
            frame: 3
        }
    ));
}

#[test]
fn homography_rows_use_the_interpolated_row_time() {
    // A 2×6 event sensor seen at half height: event row 3 lands on frame row 1.5, whose
    // mid-exposure is 115 µs, between rows 1 (110) and 2 (120).
    let align = EventToFrame::homography(
        Geometry::new(2, 6),
        2,
        3,
        Homography::from_row_major([1.0, 0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 1.0]),
    )
    .unwrap();
    let mut ev = EventBuffer::new();
    ev.push(0, 3, 112, true);
    ev.push(1, 3, 114, false);
    ev.push(1, 3, 115, true);
    let frame = FnfFrame::new(ev.as_slice(), &timing(0), &align, 100).unwrap();
    let out = frame.transform();
    assert_eq!(out.t, vec![112, 114]);
    assert_eq!(out.y, vec![1.5, 1.5]);
    assert_eq!(out.span_us, vec![15, 15]);
}
