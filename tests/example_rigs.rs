//! The example rig descriptions in `rigs/` parse, and the mock one runs `capture --mock` end to
//! end on a sequence `evshutter simulate` makes (issue 17 item 8: RGB16 frames, strobe edges on
//! channel 0), every frame matched to its strobe window.
use crate::common;

use std::path::Path;

use evshutter::acquire::rigfile::{FrameBackend, RigDescription};

fn example(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("rigs")
        .join(name)
}

#[test]
fn every_example_rig_parses() {
    let bfs = RigDescription::load(&example("blackfly-evk4.toml")).unwrap();
    assert_eq!(bfs.frame_camera.backend, FrameBackend::Aravis);
    let t = bfs.trigger.expect("the Blackfly S rig has the strobe wire");
    assert_eq!((t.strobe.line.as_str(), t.event_channel), ("Line2", 0));
    let webcam = RigDescription::load(&example("webcam-evk4.toml")).unwrap();
    assert_eq!(webcam.frame_camera.backend, FrameBackend::V4l2);
    assert!(webcam.trigger.is_none());
    let mock = RigDescription::load(&example("mock.toml")).unwrap();
    assert_eq!(mock.frame_camera.backend, FrameBackend::Mock);
    let listed: Vec<_> = std::fs::read_dir(example(""))
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    assert_eq!(
        listed.len(),
        3,
        "a new example needs a line here: {listed:?}"
    );
}

#[test]
fn the_mock_rig_captures_a_simulated_sequence_end_to_end() {
    let dir = tempfile::tempdir().unwrap();
    let seq = dir.path().join("sim");
    common::run_evshutter(&common::calib_board_args("4", "320", seq.to_str().unwrap()));
    let out = dir.path().join("captured");
    let stdout = common::run_evshutter(&[
        "capture",
        "--fast",
        "--rig",
        example("mock.toml").to_str().unwrap(),
        "--mock",
        seq.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(
        stdout.contains("4 frames: 4 matched to strobe windows"),
        "{stdout}"
    );
    assert!(stdout.contains("0 mismatches"), "{stdout}");
    // The capture is a sequence like any other: it reads back with its four RGB16 frames.
    let info = common::run_evshutter(&["info", out.to_str().unwrap()]);
    assert!(info.contains("RGB16"), "{info}");
}
