//! `evshutter calibrate` end to end on real chessboard photos: a beamsplitter sequence whose
//! frames are OpenCV's left stereo views and whose events show the same board blinking, seen by
//! an event sensor of its own resolution through a known homography, with the GS strobe wired
//! to trigger-in at a known clock offset.
use crate::common;

use evshutter::acquire::calibrate::{calibrate_sequence, CalibrateOptions, CalibrationFile};
use evshutter::image::io::{load, to_rig_image};
use evshutter::image::{FloatImage, Transfer};
use evshutter::rig::device::PixelFormat;
use evshutter::rig::events::{EventBuffer, Geometry, TriggerEvent};
use evshutter::rig::sequence::{
    Durability, EventSensor, FrameMeta, FrameSensor, Manifest, SequenceWriter, WriterOptions,
};
use evshutter::rig::sync::{ExposureWindow, WindowOrigin};

/// Event pixel → frame pixel: a scale of 1.3, a slight rotation and perspective, a shift.
const H: [[f64; 3]; 3] = [
    [1.30, 0.012, 4.0],
    [-0.01, 1.31, 5.0],
    [2.0e-5, -1.5e-5, 1.0],
];

fn map(x: f64, y: f64) -> (f64, f64) {
    let w = H[2][0] * x + H[2][1] * y + H[2][2];
    (
        (H[0][0] * x + H[0][1] * y + H[0][2]) / w,
        (H[1][0] * x + H[1][1] * y + H[1][2]) / w,
    )
}

/// Events of the board blinking during one exposure: each event pixel sees the frame through
/// `H` (supersampled 4×4, as a lens would integrate) and fires `round(level · 12)` times.
fn blink_events(frame: &FloatImage, g: Geometry, start: i64, out: &mut EventBuffer) {
    let (w, h) = (g.width as usize, g.height as usize);
    let mut counts = vec![0u32; w * h];
    for y in 0..h {
        for x in 0..w {
            let mut s = 0.0;
            for sy in 0..4 {
                for sx in 0..4 {
                    let (fx, fy) = map(
                        x as f64 + (sx as f64 + 0.5) / 4.0 - 0.5,
                        y as f64 + (sy as f64 + 0.5) / 4.0 - 0.5,
                    );
                    let v =
                        Transfer::Srgb.from_linear(frame.sample_bilinear(fx as f32, fy as f32, 0));
                    s += v as f64;
                }
            }
            counts[y * w + x] = (s / 16.0 * 12.0).round() as u32;
        }
    }
    for k in 0..12u32 {
        let t = start + 200 + k as i64 * 300;
        for y in 0..h {
            for x in 0..w {
                if counts[y * w + x] > k {
                    out.push(x as u16, y as u16, t, k % 2 == 0);
                }
            }
        }
    }
}

/// A sequence writer for `g` events and sRGB Mono8 frames of `(width, height)`, with the frame
/// camera's strobe wired to trigger channel 3.
fn strobed_writer(
    seq: &std::path::Path,
    g: Geometry,
    (width, height): (u32, u32),
) -> SequenceWriter {
    let mut manifest = Manifest::new(
        EventSensor::new(g),
        Some(FrameSensor {
            transfer: Some("srgb".into()),
            ..FrameSensor::new(width, height, PixelFormat::Mono8)
        }),
    );
    manifest.rig.strobe_channel = Some(3);
    let options = WriterOptions {
        durability: Durability::Flush,
        ..WriterOptions::default()
    };
    SequenceWriter::create(seq, &manifest, options).unwrap()
}

#[test]
fn recovers_homography_and_clock_offset_from_real_board_photos() {
    let Some(dir) = common::shared_file("calibration/opencv_stereo_chessboard") else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let seq = tmp.path().join("seq");
    let g = Geometry::new(486, 362);
    let mut writer = strobed_writer(&seq, g, (640, 480));
    // Event clock = frame clock + 1234 µs; one frame every 50 ms, 5 ms exposures.
    let offset = 1234i64;
    for (i, name) in ["left01", "left02", "left03", "left04", "left05", "left06"]
        .iter()
        .enumerate()
    {
        let frame = load(&dir.join(format!("{name}.jpg")), Transfer::Srgb).unwrap();
        let device_us = 1_000_000 + i as i64 * 50_000;
        let start = device_us + offset;
        let end = start + 5_000;
        let mut events = EventBuffer::default();
        blink_events(&frame, g, start, &mut events);
        let triggers = [
            TriggerEvent {
                t: start,
                channel: 3,
                rising: true,
            },
            TriggerEvent {
                t: end,
                channel: 3,
                rising: false,
            },
        ];
        // Events of the exposure come after its start edge and before its end edge.
        writer
            .write_events(events.as_slice(), &triggers[..1])
            .unwrap();
        writer
            .write_events(EventBuffer::default().as_slice(), &triggers[1..])
            .unwrap();
        let meta = FrameMeta {
            frame_id: i as u64,
            device_ns: device_us * 1000,
            host_ns: None,
            exposure: Some(ExposureWindow {
                start,
                end,
                origin: WindowOrigin::Measured,
            }),
        };
        let image = to_rig_image(&frame, PixelFormat::Mono8, Transfer::Srgb);
        writer.write_frame(&meta, image.view()).unwrap();
    }
    writer.finish().unwrap();

    let report = calibrate_sequence(&seq, &CalibrateOptions::default()).unwrap();
    let found_events = report.views.iter().filter(|v| v.in_events.is_ok()).count();
    let found_frames = report.views.iter().filter(|v| v.in_frame.is_ok()).count();
    assert_eq!(
        found_frames,
        6,
        "{:?}",
        report
            .views
            .iter()
            .map(|v| v.in_frame.as_ref().err())
            .collect::<Vec<_>>()
    );
    assert_eq!(
        found_events,
        6,
        "{:?}",
        report
            .views
            .iter()
            .map(|v| v.in_events.as_ref().err())
            .collect::<Vec<_>>()
    );
    let cal = report.file.event_to_frame.clone().expect("a homography");
    assert_eq!(cal.views, 6);
    // The recovered map agrees with the truth over the event sensor.
    let mut worst: f64 = 0.0;
    let mut sum = 0.0;
    let mut n = 0.0;
    for y in (0..362).step_by(15) {
        for x in (0..486).step_by(15) {
            let (tx, ty) = map(x as f64, y as f64);
            let (ex, ey) = cal.map(x as f64, y as f64);
            let d = ((tx - ex).powi(2) + (ty - ey).powi(2)).sqrt();
            worst = worst.max(d);
            sum += d;
            n += 1.0;
        }
    }
    eprintln!(
        "homography vs truth: mean {:.4} px, max {:.4} px; fit rms {:.4} px",
        sum / n,
        worst,
        cal.rms_px
    );
    assert!(sum / n < 0.1, "mean error {} px", sum / n);
    assert!(worst < 0.3, "max error {worst} px");

    let time = report.time.clone().expect("a clock calibration");
    assert_eq!(time.method, "triggers");
    assert!((time.offset_us - offset as f64).abs() < 1.0, "{time:?}");
    assert!(time.drift_ppm.abs() < 1.0, "{time:?}");

    // The command writes the file into the sequence, names it in the manifest, draws the overlay.
    let text = common::run_evshutter(&[
        "calibrate",
        seq.to_str().unwrap(),
        "--board",
        "9x6",
        "--square",
        "25mm",
    ]);
    assert!(
        text.contains("event → frame homography (324 inlier corners"),
        "{text}"
    );
    assert!(
        text.contains("clock (triggers): event time = frame time +1234.000 µs"),
        "{text}"
    );
    let stored = CalibrationFile::load(&seq.join("calibration/calibration.toml")).unwrap();
    assert_eq!(stored.event_to_frame.unwrap().homography, cal.homography);
    let manifest = std::fs::read_to_string(seq.join("sequence.toml")).unwrap();
    assert!(
        manifest.contains("calibration/calibration.toml"),
        "{manifest}"
    );
    let overlay = load(&seq.join("calibration/overlay.png"), Transfer::Srgb).unwrap();
    assert_eq!(overlay.dims(), (640, 480, 3));

    // With the frame camera's own calibration (`calibrate-camera` on the same photos): the
    // intrinsics are stored and the fit on undistorted corners is reported.
    let photos = tmp.path().join("photos");
    std::fs::create_dir(&photos).unwrap();
    for i in [1, 2, 3, 4, 5, 6] {
        let name = format!("left{i:02}.jpg");
        std::fs::copy(dir.join(&name), photos.join(&name)).unwrap();
    }
    let camera = tmp.path().join("camera.toml");
    common::run_evshutter(&[
        "calibrate-camera",
        photos.to_str().unwrap(),
        "--fix-aspect",
        "-o",
        camera.to_str().unwrap(),
    ]);
    let text = common::run_evshutter(&[
        "calibrate",
        seq.to_str().unwrap(),
        "--camera",
        camera.to_str().unwrap(),
    ]);
    assert!(
        text.contains("on undistorted frame corners (--camera): rms"),
        "{text}"
    );
    let stored = CalibrationFile::load(&seq.join("calibration/calibration.toml")).unwrap();
    let fc = stored.frame_camera.expect("the camera file is stored");
    assert_eq!((fc.image_width, fc.image_height), (640, 480));

    // The stored file reads back and names itself.
    let path = tmp.path().join("c.toml");
    report.file.save(&path).unwrap();
    assert_eq!(CalibrationFile::load(&path).unwrap(), report.file);
}

/// A strobe line that shows more exposures than the sequence has frames (the event camera
/// recorded before the first frame arrived and after the last), perfectly regular: the edges
/// alone fit several frame ↔ window pairings equally well. The windows the recorder stored in
/// `frames.csv` (synced with host arrival times) settle it; a sequence without them gets the
/// error that says so.
#[test]
fn stored_windows_settle_a_strobe_with_more_windows_than_frames() {
    let g = Geometry::new(64, 48);
    let offset = 1_234i64;
    let (period, exposure) = (20_000i64, 2_000i64);
    let grey = FloatImage::from_fn(64, 48, 1, |_, _, p| p[0] = 0.5).unwrap();
    let image = to_rig_image(&grey, PixelFormat::Mono8, Transfer::Srgb);
    let write = |seq: &std::path::Path, store_windows: bool| {
        let mut writer = strobed_writer(seq, g, (64, 48));
        // Exposures −5..25 on the line, frames 0..20 received.
        for k in -5i64..25 {
            let device_us = 1_000_000 + k * period;
            let (start, end) = (device_us + offset, device_us + offset + exposure);
            let triggers = common::pulse(3, start, end);
            writer
                .write_events(EventBuffer::default().as_slice(), &triggers)
                .unwrap();
            if (0..20).contains(&k) {
                let meta = FrameMeta {
                    frame_id: k as u64,
                    device_ns: device_us * 1000,
                    host_ns: None,
                    exposure: store_windows.then_some(ExposureWindow {
                        start,
                        end,
                        origin: WindowOrigin::Measured,
                    }),
                };
                writer.write_frame(&meta, image.view()).unwrap();
            }
        }
        writer.finish().unwrap();
    };
    let tmp = tempfile::tempdir().unwrap();

    let with = tmp.path().join("with-windows");
    write(&with, true);
    let report = calibrate_sequence(&with, &CalibrateOptions::default()).unwrap();
    let time = report
        .time
        .clone()
        .unwrap_or_else(|| panic!("{:?}", report.time_error));
    assert_eq!(time.method, "triggers");
    let at_reference = time.offset_us + time.drift_ppm * 1e-6 * time.reference_us as f64;
    assert!((at_reference - offset as f64).abs() < 1.0, "{time:?}");
    assert_eq!(time.samples, 20);

    let without = tmp.path().join("without-windows");
    write(&without, false);
    let report = calibrate_sequence(&without, &CalibrateOptions::default()).unwrap();
    assert!(report.time.is_none());
    let why = report.time_error.unwrap();
    assert!(why.contains("alignments"), "{why}");
}
