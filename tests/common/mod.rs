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
