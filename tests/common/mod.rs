//! Helpers shared by the integration tests.
#![allow(dead_code)]
use std::path::{Path, PathBuf};

/// `../shared/data/<relative>` if it exists; otherwise prints why the test is skipped.
pub fn shared_file(relative: &str) -> Option<PathBuf> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data")
        .join(relative);
    if path.exists() {
        Some(path)
    } else {
        eprintln!(
            "skipping: {} is absent (the shared data set is not part of a fresh clone)",
            path.display()
        );
        None
    }
}

pub const EVT2_GEN3: &str = "events/evt2_gen3_vga_96ms.raw";
pub const EVT3_EVK4: &str = "events/evt3_evk4_imx636_hd_10p8s.raw";
pub const ROS_EVT3: &str = "events/ros_evt3_vga_triggers.evt3";
pub const ROS_CHUNKS: &str = "events/ros_evt3_vga_triggers.chunks.txt";

/// Runs the `evshutter` binary with `args`, fails the test (showing stdout and stderr) unless it
/// succeeds, and returns its stdout.
pub fn run_evshutter(args: &[&str]) -> String {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_evshutter"))
        .args(args)
        .output()
        .expect("running the evshutter binary");
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "evshutter {args:?} failed:\n{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    text
}

/// Do no harm: the most a method may lose against the RS image (`none`) on one frame, dB.
pub const HARM_DB: f64 = 0.5;

/// Methods the do-no-harm rule binds: all but `none` itself and the `linear` baseline (the
/// paper's constant-velocity strawman, kept to show what FnF is worth).
pub fn bound_by_do_no_harm(method: evshutter::correct::Method) -> bool {
    use evshutter::correct::Method;
    !matches!(method, Method::Linear | Method::None)
}

/// Frames (and t_refs) where a bound method is worse than `none` on the same input by more
/// than [`HARM_DB`], described.
pub fn harmful_frames(rows: &[evshutter::bench::evaluate::EvalRow]) -> Vec<String> {
    let none = |r: &evshutter::bench::evaluate::EvalRow| {
        rows.iter()
            .find(|n| {
                n.case.method == evshutter::correct::Method::None
                    && n.case.input == r.case.input
                    && n.frame == r.frame
                    && n.t_ref_us == r.t_ref_us
            })
            .expect("none is evaluated on every input")
            .scores
            .psnr_db
    };
    rows.iter()
        .filter(|r| bound_by_do_no_harm(r.case.method))
        .filter_map(|r| {
            let gain = r.scores.psnr_db - none(r);
            (gain < -HARM_DB).then(|| {
                format!(
                    "frame {} t_ref {} µs {}: {gain:+.2} dB",
                    r.frame,
                    r.t_ref_us,
                    r.case.label()
                )
            })
        })
        .collect()
}

/// A rig description of mock devices (Mono8 frames, strobe on Line2 wired to trigger-in 0)
/// for `capture --mock` and the library's `capture` in tests.
pub const MOCK_RIG: &str = r#"
[rig]
name = "bench"
description = "mock beamsplitter rig"

[event_camera]
device = "mock"

[frame_camera]
backend = "mock"
pixel_format = "Mono8"
exposure_us = 5000
frame_rate_hz = 30

[trigger]
strobe_line = "Line2"
event_channel = 0

[output]
fsync = false
"#;
