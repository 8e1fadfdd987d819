//! The Aravis backend against Aravis's in-process Fake camera (interface `Fake`, no network:
//! the USB3 Vision and GigE Vision interfaces are switched off before anything is opened),
//! with its GenICam description extended by [`super::fake`]'s Blackfly-S-like I/O and chunks.
//!
//! The Fake camera fills Mono8 frames with a diagonal ramp, `(x + y + raw frame id) mod 255`
//! at 10 ms exposure and zero gain, which makes every streamed pixel checkable.
use std::sync::{Mutex, MutexGuard, OnceLock};
use std::time::Duration;

use aravis::prelude::*;

use super::camera::RegionLimits;
use super::*;
use crate::device::{
    Acquisition, DeviceError, FrameCamera, FrameSettings, FrameTrigger, PixelFormat,
    StrobeSettings, StrobeSource,
};
use crate::pixels::{demosaic_bilinear, BayerPattern, CameraFormat, PackedLayout};
use crate::sync::{sync_frames, FrameStamp, MatchConfig, SyncConfig};
use crate::TriggerEvent;

const SECOND: Duration = Duration::from_secs(2);

/// Fake interface only, the extended XML installed, one test at a time (Aravis state is
/// process-wide).
fn fake_lock() -> MutexGuard<'static, ()> {
    static INIT: OnceLock<()> = OnceLock::new();
    static LOCK: Mutex<()> = Mutex::new(());
    INIT.get_or_init(|| {
        interfaces::fake_only();
        let dir = std::env::temp_dir().join(format!("evshutter-fake-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        fake::install_blackfly_like_xml(&dir.join("fake-bfs.xml")).unwrap();
    });
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

fn open(format: CameraFormat, store: PixelFormat, w: u32, h: u32, buffers: usize) -> AravisCamera {
    AravisCamera::open(&AravisConfig {
        id: Some("Fake_1".into()),
        format,
        store,
        region: Region {
            offset_x: 0,
            offset_y: 0,
            width: Some(w),
            height: Some(h),
        },
        buffers,
        ..AravisConfig::default()
    })
    .unwrap()
}

fn settings(exposure_us: f64, frame_rate_hz: f64, pixel_format: PixelFormat) -> FrameSettings {
    FrameSettings {
        exposure_us,
        frame_rate_hz,
        pixel_format,
    }
}

/// The Fake camera's 16-bit block id of an unwrapped id (65535 → 1).
fn raw_id(id: u64) -> u64 {
    (id - 1) % 65_535 + 1
}

/// The Fake camera's Mono8 ramp at 10 ms exposure.
fn ramp(id: u64, w: u32, h: u32) -> Vec<u8> {
    let r = raw_id(id);
    (0..h as u64)
        .flat_map(|y| (0..w as u64).map(move |x| ((x + y + r) % 255) as u8))
        .collect()
}

#[test]
fn the_fake_camera_is_configured_through_genicam_features() {
    let _g = fake_lock();
    let mut cam = AravisCamera::open(&AravisConfig {
        id: Some("Fake_1".into()),
        region: Region {
            offset_x: 8,
            offset_y: 4,
            width: Some(64),
            height: Some(32),
        },
        ..AravisConfig::default()
    })
    .unwrap();
    assert_eq!(cam.info().model, "Aravis Fake");
    assert_eq!(
        (cam.info().width, cam.info().height),
        (2048, 2048),
        "the sensor"
    );
    assert_eq!(cam.frame_layout().to_string(), "64x32 Mono8", "the region");
    assert_eq!(cam.camera().region().unwrap(), (8, 4, 64, 32));
    cam.configure(&settings(2_000.0, 200.0, PixelFormat::Mono8))
        .unwrap();
    assert_eq!(cam.settings().exposure_us, 2_000.0);
    assert_eq!(cam.settings().frame_rate_hz, 200.0);
    assert_eq!(
        cam.camera().exposure_time().unwrap(),
        2_000.0,
        "ExposureTimeAbs"
    );

    let e = cam
        .configure(&settings(1e9, 200.0, PixelFormat::Mono8))
        .unwrap_err();
    assert!(
        e.to_string()
            .contains("`exposure_us` = 1000000000: the camera accepts 10..="),
        "{e}"
    );
    let e = cam
        .configure(&settings(2_000.0, 200.0, PixelFormat::Rgb8))
        .unwrap_err();
    assert!(e.to_string().contains("opened to store Mono8"), "{e}");

    let e = AravisCamera::open(&AravisConfig {
        id: Some("Fake_1".into()),
        region: Region {
            offset_x: 2000,
            offset_y: 0,
            width: Some(64),
            height: None,
        },
        ..AravisConfig::default()
    })
    .unwrap_err();
    assert!(
        e.to_string().contains("the largest region is 2048x2048"),
        "{e}"
    );
    let e = AravisCamera::open(&AravisConfig {
        id: Some("Fake_1".into()),
        format: CameraFormat::Mono8,
        store: PixelFormat::Rgb8,
        ..AravisConfig::default()
    })
    .unwrap_err();
    assert!(e.to_string().contains("cannot be stored as RGB8"), "{e}");
    // Nothing but the Fake interface is searched: an unknown id is simply not found.
    let e = AravisCamera::open(&AravisConfig {
        id: Some("FLIR-0000".into()),
        ..AravisConfig::default()
    })
    .unwrap_err();
    assert!(matches!(e, DeviceError::Disconnected { .. }), "{e}");
}

#[test]
fn the_strobe_chunks_and_trigger_modes_are_set_per_line() {
    let _g = fake_lock();
    let mut cam = open(CameraFormat::Mono8, PixelFormat::Mono8, 32, 16, 4);
    assert_eq!(
        cam.enabled_chunks(),
        ["FrameID", "Timestamp", "ExposureTime"]
    );
    assert!(cam.camera().boolean("ChunkModeActive").unwrap());
    let strobe = cam.strobe_output().expect("the extended XML has lines");
    assert_eq!(strobe.lines(), ["Line0", "Line1", "Line2", "Line3"]);
    strobe
        .set_strobe(Some(&StrobeSettings {
            line: "Line2".into(),
            source: StrobeSource::ExposureActive,
            inverted: true,
        }))
        .unwrap();
    assert_eq!(
        cam.read_line("Line2").unwrap(),
        ("Output".into(), "ExposureActive".into(), true)
    );
    assert!(
        !cam.camera().boolean("V3_3Enable").unwrap(),
        "Line2 is a GPIO now"
    );
    // Per-line registers: the other lines are untouched.
    assert_eq!(
        cam.read_line("Line1").unwrap(),
        ("Input".into(), "Off".into(), false)
    );
    let strobe = cam.strobe_output().unwrap();
    let e = strobe
        .set_strobe(Some(&StrobeSettings {
            line: "Line9".into(),
            source: StrobeSource::ExposureActive,
            inverted: false,
        }))
        .unwrap_err();
    assert!(
        e.to_string()
            .contains("`LineSelector` = Line9: the camera offers Line0, Line1, Line2, Line3"),
        "{e}"
    );
    let e = strobe
        .set_strobe(Some(&StrobeSettings {
            line: "Line1".into(),
            source: StrobeSource::ExposureStartPulse { width_us: 10 },
            inverted: false,
        }))
        .unwrap_err();
    assert!(matches!(e, DeviceError::Unsupported { .. }), "{e}");
    strobe.set_strobe(None).unwrap();
    assert_eq!(cam.read_line("Line2").unwrap().0, "Input");

    let t = cam
        .frame_trigger_input()
        .expect("the Fake camera has TriggerMode");
    t.set_frame_trigger(&FrameTrigger::Line {
        line: "Line0".into(),
        activation: "RisingEdge".into(),
    })
    .unwrap();
    let c = cam.camera();
    assert_eq!(c.string("TriggerSelector").unwrap(), "FrameStart");
    assert_eq!(c.string("TriggerMode").unwrap(), "On");
    assert_eq!(c.string("TriggerSource").unwrap(), "Line0");
    let t = cam.frame_trigger_input().unwrap();
    let e = t
        .set_frame_trigger(&FrameTrigger::Line {
            line: "Line0".into(),
            activation: "FallingEdge".into(),
        })
        .unwrap_err();
    assert!(
        e.to_string().contains("the camera offers RisingEdge"),
        "{e}"
    );
    t.set_frame_trigger(&FrameTrigger::Software).unwrap();
    assert_eq!(cam.camera().string("TriggerSource").unwrap(), "Software");
    let t = cam.frame_trigger_input().unwrap();
    t.set_frame_trigger(&FrameTrigger::FreeRun).unwrap();
    assert_eq!(cam.camera().string("TriggerMode").unwrap(), "Off");
    assert_eq!(
        cam.frame_trigger_input().unwrap().frame_trigger(),
        FrameTrigger::FreeRun
    );
}

#[test]
fn three_hundred_frames_stream_pixel_exactly_across_the_block_id_wrap() {
    let _g = fake_lock();
    let (w, h) = (48, 24);
    let mut cam = open(CameraFormat::Mono8, PixelFormat::Mono8, w, h, 16);
    cam.configure(&settings(10_000.0, 500.0, PixelFormat::Mono8))
        .unwrap();
    cam.start().unwrap();
    let mut frames = Vec::new();
    let mut lost = 0;
    for _ in 0..300 {
        let f = cam.next_frame(SECOND).unwrap();
        assert!(
            f.pixels[..] == ramp(f.info.id, w, h)[..],
            "frame {} pixels",
            f.info.id
        );
        if let Some((prev_id, prev_ns)) = frames.last().copied() {
            assert_eq!(
                f.info.id,
                prev_id + 1 + f.info.lost_before,
                "ids count every frame"
            );
            assert!(f.info.device_ns > prev_ns);
        }
        lost += f.info.lost_before;
        frames.push((f.info.id, f.info.device_ns));
    }
    cam.stop().unwrap();
    let (first, last) = (frames[0], frames[299]);
    assert_eq!(
        first.0, 65_401,
        "the Fake camera starts near the 16-bit wrap"
    );
    assert!(last.0 > 65_535, "and the ids went on past it: {}", last.0);
    let s = cam.stats();
    assert_eq!((s.frames, s.frames_lost), (300, lost));
    let ss = cam.stream_stats();
    assert!(ss.completed_buffers >= 300, "{ss:?}");
    // 500 fps: 2 ms per frame id on the device clock.
    // 500 fps: at least 2 ms per frame on the device clock (ns); the fake camera is paced by
    // the host's scheduler, so a loaded host stretches it.
    let per_frame = (last.1 - first.1) as f64 / (last.0 - first.0) as f64;
    assert!(
        (1.9e6..10e6).contains(&per_frame),
        "{per_frame} ns per frame"
    );
    assert!(lost <= 3, "{lost} frames lost while reading continuously");
}

#[test]
fn frames_the_host_did_not_collect_in_time_are_counted_as_dropped() {
    let _g = fake_lock();
    let mut cam = open(CameraFormat::Mono8, PixelFormat::Mono8, 16, 8, 4);
    cam.configure(&settings(10_000.0, 500.0, PixelFormat::Mono8))
        .unwrap();
    cam.start().unwrap();
    // 4 stream buffers, and nobody reads for 200 ms (up to 100 frames; fewer on a loaded host).
    std::thread::sleep(Duration::from_millis(200));
    let mut lost = 0;
    let mut ids = Vec::new();
    for _ in 0..20 {
        let f = cam.next_frame(SECOND).unwrap();
        lost += f.info.lost_before;
        ids.push(f.info.id);
    }
    cam.stop().unwrap();
    let ss = cam.stream_stats();
    assert!(ss.underruns >= 20, "{ss:?}");
    assert!(lost >= 20, "{lost} lost");
    assert_eq!(lost, cam.stats().frames_lost);
    assert_eq!(lost, ss.underruns, "every underrun is one lost frame");
    // The fake camera numbers only the frames it fills, so its ids run on without a gap.
    assert_eq!(ids[19] - ids[0], 19);
}

#[test]
fn consumers_that_hold_every_buffer_starve_the_camera() {
    let _g = fake_lock();
    let mut cam = open(CameraFormat::Mono8, PixelFormat::Mono8, 16, 8, 2);
    cam.configure(&settings(10_000.0, 500.0, PixelFormat::Mono8))
        .unwrap();
    cam.start().unwrap();
    let a = cam.next_frame(SECOND).unwrap();
    let b = cam.next_frame(SECOND).unwrap();
    let e = cam.next_frame(Duration::from_millis(50)).unwrap_err();
    assert!(e.is_recoverable(), "{e}");
    let starved = cam.stats().frames_lost_no_buffer;
    assert!(starved >= 10, "{starved} frames had no pool buffer");
    drop((a, b));
    let c = cam.next_frame(SECOND).unwrap();
    assert!(
        c.info.lost_before >= starved,
        "{} < {starved}",
        c.info.lost_before
    );
    cam.stop().unwrap();
}

#[test]
fn bayer_frames_are_demosaiced_or_kept_raw() {
    let _g = fake_lock();
    let (w, h) = (32, 16);
    let rggb = CameraFormat::Bayer8(BayerPattern::Rggb);
    let mut cam = open(rggb, PixelFormat::Rgb8, w, h, 4);
    assert_eq!(cam.camera().pixel_format_as_string().unwrap(), "BayerRG8");
    cam.configure(&settings(10_000.0, 200.0, PixelFormat::Rgb8))
        .unwrap();
    cam.start().unwrap();
    let f = cam.next_frame(SECOND).unwrap();
    assert_eq!(f.info.layout.to_string(), "32x16 RGB8");
    let raw = cam.last_raw.clone();
    assert_eq!(raw.len(), (w * h) as usize);
    assert!(raw.iter().any(|&v| v != raw[0]), "a real mosaic");
    let mut expected = Vec::new();
    demosaic_bilinear(
        &raw,
        PackedLayout::packed(w, h, 1),
        BayerPattern::Rggb,
        &mut expected,
    )
    .unwrap();
    assert!(
        f.pixels[..] == expected[..],
        "the frame is the demosaiced buffer"
    );
    cam.stop().unwrap();
    drop(f);
    drop(cam);
    let mut cam = open(rggb, PixelFormat::Mono8, w, h, 4);
    cam.configure(&settings(10_000.0, 200.0, PixelFormat::Mono8))
        .unwrap();
    cam.start().unwrap();
    let f = cam.next_frame(SECOND).unwrap();
    assert!(
        f.pixels[..] == cam.last_raw[..],
        "the raw mosaic, stored as it came"
    );
    cam.stop().unwrap();
}

/// 50 frames of a free-running camera whose frame-to-frame device time never exceeds 1.5
/// periods (a real GS camera's are regular; the fake camera is paced by the host's scheduler,
/// which a loaded machine stalls now and then, so a stalled run is taken again).
fn regular_run(cam: &mut AravisCamera, period_us: i64) -> Vec<FrameStamp> {
    for _attempt in 0..5 {
        cam.start().unwrap();
        let stamps: Vec<FrameStamp> = (0..50)
            .map(|_| {
                let f = cam.next_frame(SECOND).unwrap();
                FrameStamp {
                    id: f.info.id,
                    device_t: f.info.device_ns.div_euclid(1000),
                }
            })
            .collect();
        cam.stop().unwrap();
        let regular = stamps
            .windows(2)
            .all(|p| p[1].id == p[0].id + 1 && p[1].device_t - p[0].device_t < period_us * 3 / 2);
        if regular {
            return stamps;
        }
    }
    panic!("the host stalled the fake camera in 5 runs of 50 frames");
}

#[test]
fn frames_go_through_the_trait_into_trigger_sync() {
    // As if Line2's ExposureActive strobe were wired to trigger-in channel 0: an edge pair per
    // frame on the event clock (offset from the GS clock by −3.2 s), from the frames' own
    // exposure-start timestamps.
    let _g = fake_lock();
    let mut cam = open(CameraFormat::Mono8, PixelFormat::Mono8, 16, 8, 8);
    cam.configure(&settings(200.0, 100.0, PixelFormat::Mono8))
        .unwrap();
    let strobe = StrobeSettings {
        line: "Line2".into(),
        source: StrobeSource::ExposureActive,
        inverted: false,
    };
    cam.strobe_output()
        .unwrap()
        .set_strobe(Some(&strobe))
        .unwrap();
    let stamps = regular_run(&mut cam, 10_000);
    let offset_us = -3_200_000;
    let triggers: Vec<TriggerEvent> = stamps
        .iter()
        .flat_map(|s| {
            let t = s.device_t + offset_us;
            [
                TriggerEvent {
                    t,
                    channel: 0,
                    rising: true,
                },
                TriggerEvent {
                    t: t + 200,
                    channel: 0,
                    rising: false,
                },
            ]
        })
        .collect();
    // A strictly periodic strobe cannot say which window is the first frame's; the recorder
    // breaks the tie with a coarse offset from host arrival times (ms-accurate), as here.
    let config = SyncConfig {
        matching: MatchConfig {
            offset_hint_us: Some(offset_us + 1_500),
            ..MatchConfig::default()
        },
        ..SyncConfig::default()
    };
    let sync = sync_frames(&triggers, 0, &stamps, &config).unwrap();
    assert_eq!(sync.summary.frames, 50);
    assert_eq!(sync.summary.measured, 50, "{:?}", sync.summary);
    for (f, s) in sync.frames.iter().zip(&stamps) {
        assert_eq!(
            f.window.start,
            s.device_t + offset_us,
            "frame {}",
            f.frame_id
        );
    }
    assert!(sync.clock.max_abs_us <= 1.0, "{:?}", sync.clock);
}

// Issue 19: what a real Blackfly S needs that the Fake camera alone did not show.

#[test]
fn the_trigger_is_set_up_in_the_order_spinnaker_documents() {
    use super::lines::{trigger_plan, FeatureWrite};
    let blackfly = |what: &str| {
        [
            "TriggerSelector=FrameStart",
            "TriggerActivation",
            "TriggerOverlap=ReadOut",
            "AcquisitionFrameRateEnable",
        ]
        .contains(&what)
    };
    let entry = |f: &'static str, v: &str| FeatureWrite::Entry(f, v.into());
    assert_eq!(
        trigger_plan(
            &FrameTrigger::Line {
                line: "Line3".into(),
                activation: "RisingEdge".into()
            },
            &blackfly
        ),
        [
            entry("TriggerMode", "Off"),
            entry("TriggerSelector", "FrameStart"),
            entry("TriggerSource", "Line3"),
            entry("TriggerActivation", "RisingEdge"),
            entry("TriggerOverlap", "ReadOut"),
            FeatureWrite::Boolean("AcquisitionFrameRateEnable", false),
            entry("TriggerMode", "On"),
        ]
    );
    assert_eq!(
        trigger_plan(&FrameTrigger::FreeRun, &blackfly),
        [
            entry("TriggerMode", "Off"),
            entry("TriggerSelector", "FrameStart"),
            FeatureWrite::Boolean("AcquisitionFrameRateEnable", true),
        ]
    );

    // On the Fake camera with the Blackfly-S-like nodes: the values read back.
    let _g = fake_lock();
    let mut cam = open(CameraFormat::Mono8, PixelFormat::Mono8, 64, 32, 4);
    let t = cam.frame_trigger_input().unwrap();
    t.set_frame_trigger(&FrameTrigger::Line {
        line: "Line0".into(),
        activation: "RisingEdge".into(),
    })
    .unwrap();
    let c = cam.camera();
    assert_eq!(c.string("TriggerMode").unwrap(), "On");
    assert_eq!(c.string("TriggerOverlap").unwrap(), "ReadOut");
    assert!(!c.boolean("AcquisitionFrameRateEnable").unwrap());
    // Changing the source while triggering is on: TriggerMode goes Off first, so a camera
    // that refuses source changes in trigger mode (Spinnaker) accepts it.
    let t = cam.frame_trigger_input().unwrap();
    t.set_frame_trigger(&FrameTrigger::Software).unwrap();
    assert_eq!(cam.camera().string("TriggerSource").unwrap(), "Software");
    let t = cam.frame_trigger_input().unwrap();
    t.set_frame_trigger(&FrameTrigger::FreeRun).unwrap();
    assert!(cam.camera().boolean("AcquisitionFrameRateEnable").unwrap());
}

#[test]
fn auto_gain_is_always_off_and_a_gain_outside_the_bounds_is_refused() {
    let _g = fake_lock();
    {
        let cam = open(CameraFormat::Mono8, PixelFormat::Mono8, 64, 32, 4);
        cam.camera()
            .set_gain_auto(aravis::Auto::Continuous)
            .unwrap();
    }
    // Opened without a gain: auto gain is switched off anyway.
    let cam = open(CameraFormat::Mono8, PixelFormat::Mono8, 64, 32, 4);
    assert_eq!(cam.camera().gain_auto().unwrap(), aravis::Auto::Off);
    drop(cam);
    let e = AravisCamera::open(&AravisConfig {
        id: Some("Fake_1".into()),
        gain_db: Some(-3.0),
        ..AravisConfig::default()
    })
    .unwrap_err()
    .to_string();
    assert!(e.contains("`gain_db` = -3"), "{e}");
    assert!(e.contains("the camera accepts"), "{e}");
}

#[test]
fn regions_follow_width_max_and_the_increments() {
    let limits = RegionLimits {
        width_max: 1440,
        height_max: 1080,
        width_inc: 16,
        height_inc: 2,
        x_inc: 4,
        y_inc: 2,
    };
    let r = |x, y, w, h| Region {
        offset_x: x,
        offset_y: y,
        width: w,
        height: h,
    };
    assert_eq!(limits.check(&r(0, 0, None, None)), Ok((1440, 1080)));
    assert_eq!(
        limits.check(&r(8, 0, None, Some(720))),
        Ok((1424, 720)),
        "the rest, rounded down to the increment"
    );
    let e = limits
        .check(&r(0, 0, Some(1000), Some(720)))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("width 1000 is not a multiple of the camera's increment 16 (try 992)"),
        "{e}"
    );
    let e = limits
        .check(&r(2, 0, Some(640), Some(480)))
        .unwrap_err()
        .to_string();
    assert!(e.contains("offset_x 2"), "{e}");
    let e = limits
        .check(&r(0, 0, Some(1456), Some(480)))
        .unwrap_err()
        .to_string();
    assert!(e.contains("1440x1080 (WidthMax x HeightMax)"), "{e}");
}
