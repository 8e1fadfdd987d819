//! `evshutter calibrate` against a simulated beamsplitter rig with a known truth: the built-in
//! `calib-board` scene (a chessboard on a blinking monitor) rendered for a global-shutter frame
//! camera and for an event sensor of its own resolution behind a known event → frame homography
//! (scale, rotation, shift and a little perspective), the frame camera's exposure strobe wired
//! to trigger-in, and the frame camera on its own clock (a fractional offset and a drift).
use crate::common;
use std::path::Path;

use evshutter::acquire::calibrate::{calibrate_sequence, CalibrateOptions, CalibrationFile};
use evshutter::image::io::load;
use evshutter::image::Transfer;
use evshutter::rig::events::Geometry;
use evshutter::rig::sequence::{Durability, WriterOptions};
use evshutter::sim::builtin;
use evshutter::sim::events::{centred_homography, AdaptiveConfig, EventSimConfig};
use evshutter::sim::pipeline::{simulate_scene, EventSensorGrid, RefPoint, SceneSimSettings};
use evshutter::sim::spec::BuildOptions;
use evshutter::sim::strobe::FrameStrobe;
use evshutter::sim::Homography;

const EVENT_W: u16 = 400;
const EVENT_H: u16 = 300;

/// Event pixel → frame pixel: 1.45 frame pixels per event pixel, rotated 3°, shifted, with a
/// slight perspective.
fn true_homography() -> [f64; 9] {
    let m = centred_homography(
        (EVENT_W as usize, EVENT_H as usize),
        (640, 480),
        1.45,
        3f64.to_radians(),
        (5.3, -3.7),
    );
    let mut h = m.to_row_major();
    // A perspective term that leaves the sensor's centre where it was.
    let (p, q) = (1.2e-5, -0.8e-5);
    let (cx, cy) = ((EVENT_W as f64 - 1.0) / 2.0, (EVENT_H as f64 - 1.0) / 2.0);
    let mut out = [0.0; 9];
    // H · P with P = [[1,0,0],[0,1,0],[p,q,1−p·cx−q·cy]].
    let pm = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, p, q, 1.0 - p * cx - q * cy];
    for r in 0..3 {
        for c in 0..3 {
            out[r * 3 + c] = (0..3).map(|k| h[r * 3 + k] * pm[k * 3 + c]).sum();
        }
    }
    let s = out[8];
    for v in &mut out {
        *v /= s;
    }
    h = out;
    h
}

fn invert(m: &[f64; 9]) -> [f64; 9] {
    let n = nalgebra::Matrix3::from_row_slice(m).try_inverse().unwrap();
    let mut out = [0.0; 9];
    for r in 0..3 {
        for c in 0..3 {
            out[r * 3 + c] = n[(r, c)];
        }
    }
    out
}

fn map(h: &[f64; 9], x: f64, y: f64) -> (f64, f64) {
    let w = h[6] * x + h[7] * y + h[8];
    (
        (h[0] * x + h[1] * y + h[2]) / w,
        (h[3] * x + h[4] * y + h[5]) / w,
    )
}

const STROBE: FrameStrobe = FrameStrobe {
    channel: 2,
    exposure_us: 2_000,
    // The frame camera's clock runs 3.4 s ahead of the event clock, plus a fraction of a µs,
    // and 40 ppm fast.
    offset_us: -3_456_789.37,
    drift_ppm: 40.0,
};

fn simulate(dir: &Path) {
    let scene = builtin::scene("calib-board", &BuildOptions::default()).unwrap();
    assert_eq!((scene.width, scene.height), (640, 480));
    let settings = SceneSimSettings {
        frames: 3,
        // The blink (100 Hz) is in the same phase at every frame: every frame sees one image.
        frame_rate_hz: 100.0,
        start_us: 100_000,
        readout_us: 0,
        blurry_exposure_us: STROBE.exposure_us,
        t_refs: vec![RefPoint::Middle],
        events: EventSimConfig {
            // Fine thresholds and a dark floor comparable to the monitor's light make each
            // pixel's count over a blink nearly proportional to how much of it is bright
            // (with ε small, a pixel that barely touches a bright square fires almost as
            // often as a fully bright one, which pulls corners towards pixel centres).
            contrast_pos: 0.05,
            contrast_neg: 0.05,
            log_eps: 1.0,
            ..EventSimConfig::clean()
        },
        adaptive: AdaptiveConfig::default(),
        event_sensor: Some(EventSensorGrid {
            geometry: Geometry::new(EVENT_W, EVENT_H),
            event_to_frame: Homography::from_row_major(true_homography()),
        }),
        scene_name: "calib-board".into(),
        writer: WriterOptions {
            durability: Durability::Flush,
            ..WriterOptions::default()
        },
        strobe: Some(STROBE),
    };
    let t = std::time::Instant::now();
    let report = simulate_scene(&scene, &settings, dir, |_, _| {}).unwrap();
    eprintln!(
        "simulated {} frames, {} events in {:.1} s",
        report.frames,
        report.events,
        t.elapsed().as_secs_f64()
    );
}

#[test]
fn calibrates_a_simulated_beamsplitter_sequence_to_its_truth() {
    let tmp = tempfile::tempdir().unwrap();
    let seq = tmp.path().join("seq");
    simulate(&seq);

    let t = std::time::Instant::now();
    let options = CalibrateOptions {
        // One blink cycle per event image.
        event_window_us: 10_000,
        ..CalibrateOptions::default()
    };
    let report = calibrate_sequence(&seq, &options).unwrap();
    eprintln!("calibrated in {:.1} s", t.elapsed().as_secs_f64());
    for v in &report.views {
        assert!(v.in_frame.is_ok(), "frame {}: {:?}", v.frame, v.in_frame);
        assert!(v.in_events.is_ok(), "events {}: {:?}", v.frame, v.in_events);
    }
    // Each sensor's corners against the board's true corners (the scene's own geometry).
    let scene = builtin::scene("calib-board", &BuildOptions::default()).unwrap();
    let board = scene.objects.iter().find(|o| o.name == "board").unwrap();
    let hb = scene.object_homography(board, 0.0);
    let truth_frame: Vec<(f64, f64)> = (0..6)
        .flat_map(|r| (0..9).map(move |c| (c, r)))
        .map(|(c, r)| {
            hb.apply_in_front((c as f64 - 4.0) * 48.0, (r as f64 - 2.5) * 48.0)
                .unwrap()
        })
        .collect();
    let inv = invert(&true_homography());
    let truth_events: Vec<(f64, f64)> = truth_frame.iter().map(|&(x, y)| map(&inv, x, y)).collect();
    let nearest = |found: &[nalgebra::Point2<f64>], truth: &[(f64, f64)]| {
        let d: Vec<f64> = found
            .iter()
            .map(|p| {
                truth
                    .iter()
                    .map(|t| (p.x - t.0).hypot(p.y - t.1))
                    .fold(f64::INFINITY, f64::min)
            })
            .collect();
        let rms = (d.iter().map(|v| v * v).sum::<f64>() / d.len() as f64).sqrt();
        (rms, d.iter().cloned().fold(0.0, f64::max))
    };
    let v = &report.views[0];
    let (fr, fm) = nearest(&v.in_frame.as_ref().unwrap().corners, &truth_frame);
    let (er, em) = nearest(&v.in_events.as_ref().unwrap().corners, &truth_events);
    eprintln!(
        "corners vs truth: frame rms {fr:.4} max {fm:.4} px; events rms {er:.4} max {em:.4} event px"
    );
    assert!(fr < 0.06 && fm < 0.1, "frame corners: rms {fr}, max {fm}");
    assert!(er < 0.1 && em < 0.2, "event corners: rms {er}, max {em}");
    let cal = report.file.event_to_frame.clone().expect("a homography");
    let truth = true_homography();
    let (mut worst, mut sum, mut n) = (0.0f64, 0.0, 0.0);
    for y in (0..EVENT_H as usize).step_by(10) {
        for x in (0..EVENT_W as usize).step_by(10) {
            let (tx, ty) = map(&truth, x as f64, y as f64);
            let (ex, ey) = cal.map(x as f64, y as f64);
            let d = (tx - ex).hypot(ty - ey);
            worst = worst.max(d);
            sum += d;
            n += 1.0;
        }
    }
    eprintln!(
        "homography vs truth over the event sensor: mean {:.4} px, max {:.4} px; fit rms {:.4} px, max {:.4} px, {} corners",
        sum / n,
        worst,
        cal.rms_px,
        cal.max_px,
        cal.points
    );
    assert!(worst < 0.1, "max error {worst} px (mean {})", sum / n);

    let time = report.time.clone().expect("a clock calibration");
    let true_offset = STROBE.offset_at_us(time.reference_us as f64);
    eprintln!(
        "clock: offset {:.3} µs (truth {:.3}) at frame time {} µs, drift {:.2} ppm (truth {}), residual {:.3} µs",
        time.offset_us, true_offset, time.reference_us, time.drift_ppm, STROBE.drift_ppm, time.residual_rms_us
    );
    assert_eq!(time.method, "triggers");
    assert!(
        (time.offset_us - true_offset).abs() < 1.0,
        "offset {} vs {true_offset}",
        time.offset_us
    );
    // Three frames 10 ms apart say little about a 40 ppm drift (0.4 µs over the run).
    assert!(
        (time.drift_ppm - STROBE.drift_ppm).abs() < 100.0,
        "{time:?}"
    );

    // The command: residuals and the clock from the strobe edges, the file, the overlay.
    let text = common::run_evshutter(&[
        "calibrate",
        seq.to_str().unwrap(),
        "--event-window-us",
        "10000",
    ]);
    eprintln!("{text}");
    assert!(
        text.contains("event → frame homography (162 inlier corners of 162): rms"),
        "{text}"
    );
    assert!(
        text.contains("clock (triggers): event time = frame time -3456646."),
        "{text}"
    );
    let stored = CalibrationFile::load(&seq.join("calibration/calibration.toml")).unwrap();
    assert_eq!(stored.event_to_frame.unwrap().homography, cal.homography);
    assert_eq!(stored.time.unwrap().method, "triggers");
    let overlay = load(&seq.join("calibration/overlay.png"), Transfer::Srgb).unwrap();
    assert_eq!(overlay.dims(), (640, 480, 3));
}
