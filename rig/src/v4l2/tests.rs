//! The V4L2 camera over recorded buffers: conversion, frame ids, losses and exposure times
//! exactly as a live device would deliver them.
use std::time::Duration;

use super::timestamps::{
    BUF_FLAG_ERROR, TIMESTAMP_COPY, TIMESTAMP_MONOTONIC, TSTAMP_SRC_EOF, TSTAMP_SRC_SOE,
};
use super::*;
use crate::device::{Acquisition, DeviceError, FrameCamera, FrameSettings, PixelFormat};
use crate::pixels::CameraFormat;

const EOF: u32 = TIMESTAMP_MONOTONIC | TSTAMP_SRC_EOF;
const SOE: u32 = TIMESTAMP_MONOTONIC | TSTAMP_SRC_SOE;
const T: Duration = Duration::from_millis(10);

fn meta(sequence: u32, timestamp_us: i64, flags: u32) -> BufferMeta {
    BufferMeta {
        sequence,
        timestamp_us,
        flags,
    }
}

fn started<S: BufferSource>(
    source: S,
    store: PixelFormat,
    readout_us: i64,
    buffers: usize,
) -> V4l2Camera<S> {
    let mut cam = V4l2Camera::new(source, store, readout_us, buffers).unwrap();
    cam.configure(&FrameSettings {
        exposure_us: 10_000.0,
        frame_rate_hz: 30.0,
        pixel_format: store,
    })
    .unwrap();
    cam.start().unwrap();
    cam
}

/// The colour-bar YUYV frame of the pixel tests: 4x2, stride 12.
#[rustfmt::skip]
const BARS: [u8; 20] = [
    180, 128, 180, 128,   162, 44, 162, 142,   0xEE, 0xEE, 0xEE, 0xEE,
    65, 100, 65, 212,     16, 128, 235, 128,
];

#[test]
fn yuyv_frames_with_end_of_frame_stamps() {
    let fmt = NegotiatedFormat {
        format: CameraFormat::Yuyv,
        width: 4,
        height: 2,
        stride: 12,
    };
    let mut rec = RecordedBuffers::new("webcam", fmt, 10_000.0, 30.0);
    for (seq, ts) in [(5, 1_038_000), (6, 1_071_333), (9, 1_171_333)] {
        rec.push(meta(seq, ts, EOF), BARS.to_vec());
    }
    let mut cam = started(rec, PixelFormat::Rgb8, 28_000, 4);
    assert_eq!(
        cam.settings().exposure_us,
        10_000.0,
        "a recording keeps its exposure"
    );
    let a = cam.next_frame(T).unwrap();
    // End of frame = last row read out: row 0 started exposure + readout earlier.
    assert_eq!((a.info.id, a.info.device_ns), (5, 1_000_000_000));
    assert_eq!(a.info.lost_before, 0);
    assert_eq!(a.info.layout.to_string(), "4x2 RGB8");
    #[rustfmt::skip]
    let rgb: [u8; 24] = [
        191, 191, 191,   191, 191, 191,   192, 192, 1,   192, 192, 1,
        191, 0, 1,       191, 0, 1,       0, 0, 0,       255, 255, 255,
    ];
    assert_eq!(&a.pixels[..], &rgb[..], "pixel-exact");
    let b = cam.next_frame(T).unwrap();
    assert_eq!((b.info.id, b.info.device_ns), (6, 1_033_333_000));
    let c = cam.next_frame(T).unwrap();
    assert_eq!(
        (c.info.id, c.info.lost_before),
        (9, 2),
        "sequences 7 and 8 were dropped"
    );
    assert_eq!(c.info.device_ns, 1_133_333_000);
    // host_ns is the frame's end on the host's realtime clock.
    let offset = super::timestamps::realtime_minus_monotonic_ns();
    assert!((c.info.host_ns - (1_171_333_000 + offset)).abs() < 50_000_000);
    let s = cam.stats();
    assert_eq!((s.frames, s.frames_lost, s.bytes), (3, 2, 72));
    assert!(matches!(
        cam.next_frame(T),
        Err(DeviceError::EndOfStream { .. })
    ));
}

fn jpeg(grey: &[u8], w: u32, h: u32) -> Vec<u8> {
    let mut out = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 100)
        .encode(grey, w, h, image::ExtendedColorType::L8)
        .unwrap();
    out
}

#[test]
fn mjpeg_frames_with_start_of_exposure_stamps_and_damaged_buffers() {
    let (w, h) = (32u32, 16u32);
    let grey: Vec<u8> = (0..w * h)
        .map(|i| if (i % w) < 16 { 40 } else { 200 })
        .collect();
    let good = jpeg(&grey, w, h);
    let fmt = NegotiatedFormat {
        format: CameraFormat::Mjpeg,
        width: w,
        height: h,
        stride: 0,
    };
    let mut rec = RecordedBuffers::new("/dev/video0", fmt, 10_000.0, 30.0);
    rec.push(meta(0, 2_000_000, SOE), good.clone());
    // The driver flagged this one as damaged.
    rec.push(meta(1, 2_033_333, SOE | BUF_FLAG_ERROR), good.clone());
    // A frame cut short on the USB link: not a JPEG any more.
    rec.push(meta(2, 2_066_666, SOE), good[..good.len() / 3].to_vec());
    // A frame of another size (the camera changed mode).
    rec.push(meta(3, 2_099_999, SOE), jpeg(&grey[..16 * 16], 16, 16));
    rec.push(meta(4, 2_133_332, SOE), good.clone());
    let mut cam = started(rec, PixelFormat::Mono8, 28_000, 4);
    let a = cam.next_frame(T).unwrap();
    assert_eq!(
        (a.info.id, a.info.device_ns),
        (0, 2_000_000_000),
        "SOE is row 0's start"
    );
    assert!(a.pixels[..] == grey[..], "decoded pixel-exactly");
    let b = cam.next_frame(T).unwrap();
    assert_eq!((b.info.id, b.info.lost_before), (4, 3));
    assert_eq!(b.info.device_ns, 2_133_332_000);
    assert_eq!(cam.corrupt_frames(), 3);
    assert_eq!(cam.stats().frames_lost, 3);
}

#[test]
fn grey_frames_starve_when_the_consumer_holds_every_buffer() {
    let fmt = NegotiatedFormat {
        format: CameraFormat::Mono8,
        width: 3,
        height: 2,
        stride: 4,
    };
    let mut rec = RecordedBuffers::new("grey", fmt, 1_000.0, 100.0);
    for seq in 0..4 {
        rec.push(
            meta(seq, 10_000 * i64::from(seq + 1), EOF),
            vec![1, 2, 3, 0, 4, 5, 6],
        );
    }
    let mut cam = started(rec, PixelFormat::Mono8, 0, 2);
    let a = cam.next_frame(T).unwrap();
    let b = cam.next_frame(T).unwrap();
    assert_eq!(&a.pixels[..], &[1, 2, 3, 4, 5, 6], "row padding removed");
    // Both pool buffers are held: frame 2 has nowhere to go.
    let end = cam.next_frame(T);
    assert!(
        matches!(end, Err(DeviceError::EndOfStream { .. })),
        "{end:?}"
    );
    assert_eq!(
        cam.stats().frames_lost_no_buffer,
        2,
        "frames 2 and 3 dropped"
    );
    drop((a, b));
}

#[test]
fn timestamps_not_on_the_monotonic_clock_are_refused() {
    let fmt = NegotiatedFormat {
        format: CameraFormat::Mono8,
        width: 2,
        height: 1,
        stride: 2,
    };
    let mut rec = RecordedBuffers::new("copy", fmt, 1_000.0, 100.0);
    rec.push(meta(0, 5, TIMESTAMP_COPY), vec![1, 2]);
    let mut cam = started(rec, PixelFormat::Mono8, 0, 2);
    let e = cam.next_frame(T).unwrap_err();
    assert!(e.to_string().contains("not CLOCK_MONOTONIC"), "{e}");
}

#[test]
fn settings_must_fit_the_opened_format() {
    let fmt = NegotiatedFormat {
        format: CameraFormat::Mono8,
        width: 2,
        height: 1,
        stride: 2,
    };
    let e = V4l2Camera::new(
        RecordedBuffers::new("g", fmt, 1.0, 1.0),
        PixelFormat::Rgb8,
        0,
        2,
    )
    .unwrap_err();
    assert_eq!(
        e.to_string(),
        "g: setting `store` = RGB8: Mono8 frames cannot be stored as RGB8"
    );
    let mut cam = V4l2Camera::new(
        RecordedBuffers::new("g", fmt, 1.0, 1.0),
        PixelFormat::Mono8,
        0,
        2,
    )
    .unwrap();
    let e = cam
        .configure(&FrameSettings {
            exposure_us: 1.0,
            frame_rate_hz: 1.0,
            pixel_format: PixelFormat::Mono16,
        })
        .unwrap_err();
    assert!(e.to_string().contains("`pixel_format` = Mono16"), "{e}");
    assert!(matches!(
        cam.next_frame(T),
        Err(DeviceError::InvalidState { .. })
    ));
}

#[test]
fn recorded_dumps_load_from_files() {
    let dir = tempfile::tempdir().unwrap();
    let (dump, index) = (dir.path().join("cam.yuyv"), dir.path().join("cam.csv"));
    let mut data = BARS.to_vec();
    data.extend_from_slice(&BARS);
    std::fs::write(&dump, &data).unwrap();
    std::fs::write(
        &index,
        "sequence,timestamp_us,flags,bytes\n# two frames\n0,38000,0x2000,20\n1,71333,8192,20\n",
    )
    .unwrap();
    let fmt = NegotiatedFormat {
        format: CameraFormat::Yuyv,
        width: 4,
        height: 2,
        stride: 12,
    };
    let rec = RecordedBuffers::load(&dump, &index, fmt, 10_000.0, 30.0).unwrap();
    assert_eq!(rec.remaining(), 2);
    let mut cam = started(rec, PixelFormat::Mono8, 28_000, 4);
    let f = cam.next_frame(T).unwrap();
    assert_eq!((f.info.id, f.info.device_ns), (0, 0));
    assert_eq!(&f.pixels[..], &[180, 180, 162, 162, 65, 65, 16, 235]);
    assert_eq!(cam.next_frame(T).unwrap().info.device_ns, 33_333_000);

    std::fs::write(&index, "0,38000,0x2000,20\n1,x,0,20\n").unwrap();
    let e = RecordedBuffers::load(&dump, &index, fmt, 1.0, 1.0)
        .err()
        .unwrap();
    assert!(e.to_string().contains("line 2 timestamp_us"), "{e}");
    std::fs::write(&index, "0,38000,0x2000,30\n").unwrap();
    let e = RecordedBuffers::load(&dump, &index, fmt, 1.0, 1.0)
        .err()
        .unwrap();
    assert!(e.to_string().contains("index accounts for 30 bytes"), "{e}");
}
