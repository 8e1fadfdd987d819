//! Captures a few frames from a V4L2 device and prints what the camera layer made of them:
//! `cargo run -p evshutter-rig --features v4l --example v4l2_probe -- /dev/video0 YUYV 640 480 [N]`.
//!
//! A quick check of a webcam before writing its rig description (format, size, stamps, losses).
use std::time::Duration;

use evshutter_rig::device::{Acquisition, FrameCamera, FrameSettings};
use evshutter_rig::pixels::CameraFormat;
use evshutter_rig::v4l2::{V4l2Camera, V4l2Config};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 4 {
        eprintln!(
            "usage: v4l2_probe DEVICE FORMAT WIDTH HEIGHT [FRAMES] (FORMAT: YUYV, MJPEG, GREY)"
        );
        std::process::exit(2);
    }
    let format: CameraFormat = args[1].parse().unwrap_or_else(|e| fail(e));
    let config = V4l2Config {
        path: args[0].clone().into(),
        format,
        store: format.default_store(),
        width: args[2].parse().unwrap_or_else(|e| fail(e)),
        height: args[3].parse().unwrap_or_else(|e| fail(e)),
        readout_us: 0,
        buffers: 4,
    };
    let frames: usize = args
        .get(4)
        .map_or(10, |n| n.parse().unwrap_or_else(|e| fail(e)));
    let mut cam = V4l2Camera::open(&config).unwrap_or_else(|e| fail(e));
    println!("opened {}: {:?}", cam.info().name, cam.negotiated());
    match cam.configure(&FrameSettings {
        exposure_us: 10_000.0,
        frame_rate_hz: 30.0,
        pixel_format: config.store,
    }) {
        Ok(()) => println!("configured: {:?}", cam.settings()),
        Err(e) => println!("configure: {e}"),
    }
    cam.start().unwrap_or_else(|e| fail(e));
    for _ in 0..frames {
        match cam.next_frame(Duration::from_secs(5)) {
            Ok(f) => println!(
                "frame id {} device_ns {} host_ns {} lost_before {} bytes {} first {:?}",
                f.info.id,
                f.info.device_ns,
                f.info.host_ns,
                f.info.lost_before,
                f.pixels.len(),
                &f.pixels[..6.min(f.pixels.len())]
            ),
            Err(e) => println!("next_frame: {e}"),
        }
    }
    cam.stop().unwrap_or_else(|e| fail(e));
    println!("stats {:?} corrupt {}", cam.stats(), cam.corrupt_frames());
}

fn fail(e: impl std::fmt::Display) -> ! {
    eprintln!("error: {e}");
    std::process::exit(1);
}
