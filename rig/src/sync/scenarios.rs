//! End-to-end sync on synthetic rigs: every fault injected by `synth` must come back counted, and
//! every frame must get the window that really happened.
use proptest::prelude::*;

use super::synth::{generate, Fault, FaultSpec, RigSpec, Synthetic};
use super::*;
use crate::events::TriggerEvent;

/// Frame rate, exposure and drift corners of the spec (30–160 fps, 100–5000 µs, ±50 ppm).
const RIGS: [(f64, i64, f64, f64); 6] = [
    (30.0, 5_000, 3_456_789.25, 50.0),
    (30.0, 100, -2_000_000.0, -50.0),
    (160.0, 100, 7_654_321.5, -50.0),
    (160.0, 5_000, 1_000_000.0, 50.0),
    (60.0, 1_000, 12_345_678.0, 0.0),
    (100.0, 2_500, -4_321_000.75, 17.3),
];

fn run(s: &Synthetic, channel: u8) -> FrameSync {
    sync_frames(&s.triggers, channel, &s.frames, &SyncConfig::default()).unwrap()
}

/// Checks every frame's window against the truth, every count against the faults injected, and
/// the clock against the rig's.
fn check_faulted(rig: &RigSpec, faults: &FaultSpec) {
    let got = check_windows_and_counts(rig, faults);
    // The fit rejects the jittered starts, so faults do not move the clock.
    let m = got.clock.model;
    assert!((m.offset_us() - rig.offset_us).abs() < 1.0, "{rig:?} {m:?}");
    assert!((m.drift_ppm() - rig.drift_ppm).abs() < 0.1, "{rig:?} {m:?}");
}

/// Whether the exposure indices alone fit two pairings equally well: when the dropped frames and
/// the lost windows happen to line up under another shift too, nothing but a coarse offset says
/// which pairing is right. Counted naively over every shift, independently of `alignment`.
fn index_ambiguous(s: &Synthetic) -> bool {
    let n = s.truth.len() as i64;
    let has_frame: Vec<bool> = s
        .truth
        .iter()
        .map(|t| t.fault != Some(Fault::Dropped))
        .collect();
    let has_window: Vec<bool> = s
        .truth
        .iter()
        .map(|t| t.fault != Some(Fault::LostWindow))
        .collect();
    let count = |shift: i64| {
        (0..n)
            .filter(|&k| {
                let w = k + shift;
                (0..n).contains(&w) && has_frame[k as usize] && has_window[w as usize]
            })
            .count()
    };
    let counts: Vec<usize> = (-(n - 1)..n).map(count).collect();
    let best = counts.iter().copied().max().unwrap_or(0);
    counts.iter().filter(|&&c| c == best).count() > 1
}

/// Sync with the default config; where the truth is ambiguous by index, sync must say so, and
/// then gets the coarse offset hint (good to a millisecond, as host arrival times are).
fn run_or_hint(rig: &RigSpec, s: &Synthetic, ctx: &str) -> FrameSync {
    let ambiguous = index_ambiguous(s);
    match sync_frames(&s.triggers, rig.channel, &s.frames, &SyncConfig::default()) {
        Ok(got) => {
            assert!(
                !ambiguous,
                "an index-ambiguous rig was synced without a hint: {ctx}"
            );
            got
        }
        Err(SyncError::AmbiguousAlignment { .. }) if ambiguous => {
            let mut config = SyncConfig::default();
            let drift_at_device0 = rig.device0_us as f64 * rig.drift_ppm * 1e-6;
            config.matching.offset_hint_us =
                Some((rig.offset_us + drift_at_device0) as i64 + 1_000);
            sync_frames(&s.triggers, rig.channel, &s.frames, &config).unwrap()
        }
        Err(e) => panic!("{e} (index-ambiguous: {ambiguous}): {ctx}"),
    }
}

/// Checks every frame's window against the truth, and every count against the faults injected.
fn check_windows_and_counts(rig: &RigSpec, faults: &FaultSpec) -> FrameSync {
    let s = generate(rig, faults);
    let ctx = format!("{rig:?} {faults:?}");
    let got = run_or_hint(rig, &s, &ctx);

    assert_eq!(got.frames.len(), s.frames.len(), "{ctx}");
    let e_expected = got.edges.expected_exposure_us;
    assert!((e_expected - rig.exposure_us).abs() <= 1, "{ctx}");
    let received = s.truth.iter().filter(|t| t.fault != Some(Fault::Dropped));
    for (fe, tr) in got.frames.iter().zip(received) {
        assert_eq!(fe.frame_id, tr.id, "{ctx}");
        let w = fe.window;
        let r = fe.residual_us;
        match tr.fault {
            // Filled and predicted edges come from the median exposure, which is the true
            // exposure on the event clock up to the µs quantization of each edge.
            Some(Fault::LostWindow) => {
                assert_eq!(w.origin, WindowOrigin::Predicted, "{ctx} {tr:?}");
                assert!((w.start - tr.start).abs() <= 1, "{ctx} {tr:?} {w:?}");
                assert!((w.end - tr.end).abs() <= 2, "{ctx} {tr:?} {w:?}");
                assert_eq!(w.len_us(), e_expected);
                assert_eq!(r, None);
            }
            Some(Fault::LostStart) => {
                assert_eq!((w.end, w.origin), (tr.end, WindowOrigin::StartFilled));
                assert!((w.start - tr.start).abs() <= 1, "{ctx} {tr:?} {w:?}");
                assert_eq!(w.len_us(), e_expected);
            }
            Some(Fault::LostEnd) => {
                assert_eq!((w.start, w.origin), (tr.start, WindowOrigin::EndFilled));
                assert!((w.end - tr.end).abs() <= 1, "{ctx} {tr:?} {w:?}");
                assert_eq!(w.len_us(), e_expected);
            }
            Some(Fault::JitterStart(j)) => {
                assert_eq!((w.start, w.end), (tr.start + j, tr.end), "{ctx}");
                assert!((r.unwrap() - j as f64).abs() <= 1.2, "{ctx} {fe:?}");
                assert!(fe.outlier, "{ctx} {fe:?}");
            }
            Some(Fault::JitterEnd(j)) => {
                assert_eq!((w.start, w.end), (tr.start, tr.end + j), "{ctx}");
            }
            _ => {
                assert_eq!(
                    (w.start, w.end, w.origin),
                    (tr.start, tr.end, WindowOrigin::Measured),
                    "{ctx} {tr:?}"
                );
            }
        }
        if !matches!(tr.fault, Some(Fault::JitterStart(_))) {
            assert!(!fe.outlier, "{ctx} {fe:?}");
            if let Some(r) = r {
                // Two roundings to the µs, one per clock (≤ 1 µs together), and the fitted
                // line's own error where it is extrapolated least well, at the ends of the
                // recording (a fit to 1000 starts with that rounding noise: about 0.03 µs
                // standard error there, 0.114 µs seen once in 20000 rigs); a filled start
                // adds the rounding of the median exposure.
                let bound = if w.origin == WindowOrigin::StartFilled {
                    2.25
                } else {
                    1.25
                };
                assert!(r.abs() <= bound, "{ctx} {fe:?}");
            }
        }
    }

    let e = got.edges;
    assert_eq!(e.exact_duplicates, faults.exact_duplicates, "{ctx}");
    assert_eq!(e.duplicate_starts, faults.bounce_starts, "{ctx}");
    assert_eq!(e.duplicate_ends, faults.bounce_ends, "{ctx}");
    assert_eq!(e.filled_starts, faults.lost_starts, "{ctx}");
    assert_eq!(e.filled_ends, faults.lost_ends, "{ctx}");
    assert_eq!(e.unpaired(), 0, "{ctx}");
    assert_eq!(
        e.irregular_windows,
        faults.jittered_starts + faults.jittered_ends + faults.glitches,
        "{ctx}"
    );

    let sm = got.summary;
    assert_eq!(sm.frames, rig.frames - faults.dropped_frames, "{ctx}");
    assert_eq!(
        sm.windows,
        rig.frames - faults.lost_windows + faults.glitches,
        "{ctx}"
    );
    assert_eq!(sm.predicted, faults.lost_windows, "{ctx}");
    assert_eq!(sm.predicted_outside, 0, "{ctx}");
    assert_eq!(sm.filled, faults.lost_starts + faults.lost_ends, "{ctx}");
    assert_eq!(sm.matched, sm.frames - faults.lost_windows, "{ctx}");
    assert_eq!(sm.measured + sm.filled, sm.matched, "{ctx}");
    assert_eq!(sm.dropped_frames, faults.dropped_frames, "{ctx}");
    assert_eq!(sm.dropped_with_window, faults.dropped_frames, "{ctx}");
    assert_eq!(sm.spurious_windows, faults.glitches, "{ctx}");
    assert_eq!(sm.windows_outside_frames, 0, "{ctx}");
    assert_eq!(sm.outliers, faults.jittered_starts, "{ctx}");
    assert_eq!(
        sm.duplicate_edges,
        faults.exact_duplicates + faults.bounce_starts + faults.bounce_ends
    );
    assert_eq!(sm.filled_edges, faults.lost_starts + faults.lost_ends);

    for d in &got.dropped {
        let tr = s.truth.iter().find(|t| t.id == d.frame_id).unwrap();
        assert_eq!(tr.fault, Some(Fault::Dropped), "{ctx}");
        let w = d.window.unwrap();
        assert_eq!((w.start, w.end), (tr.start, tr.end), "{ctx}");
    }
    assert!(got.unclaimed.iter().all(|w| w.len_us() == 3), "{ctx}");
    assert!(sm.rms_residual_us.is_finite() && sm.max_abs_residual_us.is_finite());
    got
}

#[test]
fn fault_free_rigs_are_exact() {
    for (fps, exposure, offset, drift) in RIGS {
        let rig = RigSpec::new(fps, exposure, offset, drift);
        let s = generate(&rig, &FaultSpec::default());
        let got = run(&s, 0);
        let ctx = format!("{rig:?}");
        assert_eq!(got.frames.len(), 1000);
        for (fe, tr) in got.frames.iter().zip(&s.truth) {
            assert_eq!(
                (fe.window.start, fe.window.end, fe.window.origin),
                (tr.start, tr.end, WindowOrigin::Measured),
                "{ctx}"
            );
            assert!(fe.residual_us.unwrap().abs() <= 1.1, "{ctx} {fe:?}");
        }
        let m = got.clock.model;
        assert!((m.offset_us() - offset).abs() < 1.0, "{ctx} {m:?}");
        assert!((m.drift_ppm() - drift).abs() < 0.1, "{ctx} {m:?}");
        assert_eq!(got.clock.inlier_count, 1000, "{ctx}");
        let sm = got.summary;
        assert_eq!(
            (sm.frames, sm.windows, sm.matched, sm.measured),
            (1000, 1000, 1000, 1000)
        );
        assert_eq!(
            (
                sm.filled,
                sm.predicted,
                sm.dropped_frames,
                sm.spurious_windows,
                sm.outliers
            ),
            (0, 0, 0, 0, 0)
        );
        assert_eq!(
            (sm.duplicate_edges, sm.filled_edges, sm.unpaired_edges),
            (0, 0, 0)
        );
        assert!(
            sm.rms_residual_us <= 0.6 && sm.max_abs_residual_us <= 1.1,
            "{sm:?}"
        );
        assert!(got.dropped.is_empty() && got.unclaimed.is_empty());
    }
}

#[test]
fn faulted_rigs_recover_every_window_and_count_every_fault() {
    for (n, (fps, exposure, offset, drift)) in RIGS.into_iter().enumerate() {
        check_faulted(
            &RigSpec::new(fps, exposure, offset, drift),
            &FaultSpec::some(n as u64 + 1),
        );
    }
}

#[test]
fn dropped_frames_lined_up_with_lost_windows_need_the_hint() {
    // At this seed each lost window has a dropped frame three exposures before it, so shifting
    // the pairing by three exposures matches as many frames as the true pairing.
    let rig = RigSpec::new(30.0, 100, 0.0, 0.0);
    let faults = FaultSpec::some(7_640_955_150_910_660_588);
    assert!(index_ambiguous(&generate(&rig, &faults)));
    check_faulted(&rig, &faults);
}

#[test]
fn large_device_timestamps_keep_precision() {
    // A device clock that has run for a day (µs near 1e11): offset at device 0 is an
    // extrapolation, but predictions near the data stay exact.
    let mut rig = RigSpec::new(90.0, 3_000, -86_390_000_000.0, 33.0);
    rig.device0_us = 86_400_000_000;
    let faults = FaultSpec::some(99);
    let got = check_windows_and_counts(&rig, &faults);
    for tr in &generate(&rig, &faults).truth {
        assert!((got.clock.model.predict_us(tr.device_t) - tr.start).abs() <= 1);
    }
    assert!((got.clock.model.drift_ppm() - 33.0).abs() < 0.1);
}

#[test]
fn more_windows_than_frames_needs_a_hint() {
    // The event camera saw 40 exposures before and after the frames the host received, and the
    // stream is perfectly regular: nothing in the data says which 1000 windows are the frames.
    let rig = RigSpec::new(50.0, 2_000, 2_500_000.0, -12.0);
    let mut s = generate(&rig, &FaultSpec::default());
    s.frames = s.frames[40..960].to_vec();
    let err = sync_frames(&s.triggers, 0, &s.frames, &SyncConfig::default()).unwrap_err();
    assert!(
        matches!(
            err,
            SyncError::AmbiguousAlignment {
                matches: 920,
                candidates: 81,
                ..
            }
        ),
        "{err}"
    );

    // Host arrival times put the offset within a few ms: that settles it.
    let mut config = SyncConfig::default();
    config.matching.offset_hint_us =
        Some((rig.offset_us + rig.device0_us as f64 * 12e-6) as i64 + 4_000);
    let got = sync_frames(&s.triggers, 0, &s.frames, &config).unwrap();
    for (fe, tr) in got.frames.iter().zip(&s.truth[40..960]) {
        assert_eq!((fe.window.start, fe.window.end), (tr.start, tr.end));
    }
    assert_eq!(got.summary.windows_outside_frames, 80);
    assert_eq!(got.summary.spurious_windows, 0);
}

#[test]
fn frames_before_the_event_recording_get_predicted_windows() {
    // The event recording started during frame 100's readout: frames 0..100 have no edges.
    let rig = RigSpec::new(120.0, 800, 9_000_000.0, 21.0);
    let mut s = generate(&rig, &FaultSpec::default());
    let first_seen = s.truth[100].start - 500;
    s.triggers.retain(|e| e.t >= first_seen);
    let mut config = SyncConfig::default();
    config.matching.offset_hint_us = Some(s.truth[0].start - s.truth[0].device_t + 2_000);
    let got = sync_frames(&s.triggers, 0, &s.frames, &config).unwrap();
    assert_eq!(got.summary.predicted, 100);
    assert_eq!(got.summary.predicted_outside, 100);
    for (fe, tr) in got.frames.iter().zip(&s.truth) {
        assert!((fe.window.start - tr.start).abs() <= 1);
        assert_eq!(
            fe.window.origin == WindowOrigin::Predicted,
            tr.start < first_seen
        );
    }
}

#[test]
fn bad_input_is_a_clear_error() {
    let s = generate(&RigSpec::new(30.0, 1_000, 1e6, 0.0), &FaultSpec::default());
    let cfg = SyncConfig::default();
    let f = &s.frames;
    assert_eq!(
        sync_frames(&[], 0, f, &cfg).unwrap_err(),
        SyncError::NoEdges
    );
    let one = &s.triggers[..1];
    assert!(matches!(
        sync_frames(one, one[0].channel, f, &cfg),
        Err(SyncError::NoExposurePair { edges: 1, .. })
    ));
    assert!(matches!(
        sync_frames(&s.triggers, 7, f, &cfg),
        Err(SyncError::NoEdgesOnChannel { channel: 7, .. })
    ));
    let mut unsorted = s.triggers.clone();
    let i = unsorted.iter().position(|e| e.channel == 0).unwrap();
    unsorted[i].t += 1_000_000;
    assert!(matches!(
        sync_frames(&unsorted, 0, f, &cfg),
        Err(SyncError::Unsorted { channel: 0, .. })
    ));
    assert!(matches!(
        sync_frames(&s.triggers, 0, &f[..1], &cfg),
        Err(SyncError::TooFew { what: "frames", .. })
    ));
    let mut reversed = f.clone();
    reversed.swap(3, 4);
    assert!(matches!(
        sync_frames(&s.triggers, 0, &reversed, &cfg),
        Err(SyncError::FramesUnordered { index: 4, .. })
    ));
    // One complete pulse: an exposure length, but a single window cannot fix a clock.
    let pulse: Vec<TriggerEvent> = s
        .triggers
        .iter()
        .filter(|e| e.channel == 0)
        .take(2)
        .copied()
        .collect();
    assert!(matches!(
        sync_frames(&pulse, 0, f, &cfg),
        Err(SyncError::TooFew {
            what: "exposure windows",
            got: 1,
            ..
        })
    ));
    // Every error prints as one readable line.
    assert!(SyncError::NoEdges.to_string().contains("no trigger events"));
}

#[test]
fn periodic_1khz_stream_is_exact() {
    let stream: Vec<TriggerEvent> = (0..20_000i64)
        .flat_map(|k| {
            let t = 1_234_567 + k * 1_000;
            [
                TriggerEvent {
                    t,
                    channel: 2,
                    rising: true,
                },
                TriggerEvent {
                    t: t + 500,
                    channel: 2,
                    rising: false,
                },
            ]
        })
        .collect();
    let fit = fit_periodic(&stream, 2, Polarity::Rising).unwrap();
    assert_eq!(fit.period_us, 1_000.0);
    assert_eq!(
        (fit.min_interval_us, fit.max_interval_us),
        (Some(1_000), Some(1_000))
    );
    assert_eq!(fit.max_abs_residual_us, 0.0);
    assert_eq!(fit.median_pulse_us, Some(500));
    assert_eq!((fit.duplicates, fit.off_grid, fit.missing), (0, 0, 0));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(crate::test_support::proptest_cases(24)))]

    /// Any rig in the spec's range, any fault placement: every window and count comes back.
    #[test]
    fn any_rig_any_faults(
        fps in 30.0f64..160.0,
        exposure_frac in 0.0f64..1.0,
        offset in -3e6f64..2e7,
        drift in -50.0f64..50.0,
        seed in any::<u64>(),
    ) {
        // Leave the camera at least 1 ms between exposures, as a real sensor needs for readout.
        let max_exposure = (1e6 / fps - 1_000.0).min(5_000.0);
        let exposure = (100.0 + exposure_frac * (max_exposure - 100.0)) as i64;
        check_faulted(&RigSpec::new(fps, exposure, offset, drift), &FaultSpec::some(seed));
    }
}
