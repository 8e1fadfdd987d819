//! Test helpers that need only `evshutter-rig`, shared by the integration tests of the root
//! crate (through `tests/common/mod.rs`), of `evshutter-rig` and of `evshutter-mock` (each
//! includes this file with `#[path]`).
#![allow(dead_code)]
use std::path::{Path, PathBuf};

use evshutter_rig::device::Image;
use evshutter_rig::events::{EventBuffer, TriggerEvent};
use evshutter_rig::sequence::{Durability, FrameMeta, Manifest, SequenceWriter, WriterOptions};

/// The cases of a property test: `default` in a normal run, `PROPTEST_CASES` where it is set
/// (a stress run; proptest reads that variable only for tests without a config of their own).
pub fn proptest_cases(default: u32) -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

pub const EVT2_GEN3: &str = "events/evt2_gen3_vga_96ms.raw";
pub const EVT3_EVK4: &str = "events/evt3_evk4_imx636_hd_10p8s.raw";
pub const ROS_EVT3: &str = "events/ros_evt3_vga_triggers.evt3";
pub const ROS_CHUNKS: &str = "events/ros_evt3_vga_triggers.chunks.txt";

/// `shared/data/<relative>` beside the workspace if it exists; otherwise prints why the test is
/// skipped.
pub fn shared_file(relative: &str) -> Option<PathBuf> {
    let crate_dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    // The workspace root is the crate's first folder that holds the lock file.
    let workspace = crate_dir
        .ancestors()
        .find(|d| d.join("Cargo.lock").exists())
        .unwrap_or(crate_dir);
    let path = workspace.join("../shared/data").join(relative);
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

/// The recorded ROS stream and its `.chunks.txt` (its USB packet boundaries), or `None` (with a
/// message) where the shared data set is absent.
pub fn ros_stream_files() -> Option<(PathBuf, PathBuf)> {
    Some((shared_file(ROS_EVT3)?, shared_file(ROS_CHUNKS)?))
}

/// A seeded xorshift64 generator: test inputs that reproduce from their seed.
pub struct Rng(pub u64);

impl Rng {
    pub fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }

    /// A number in `0..n` (0 for `n == 0`).
    pub fn below(&mut self, n: u64) -> u64 {
        self.next() % n.max(1)
    }
}

/// The rising and the falling edge on `channel` of a pulse high from `start` to `end` µs.
pub fn pulse(channel: u8, start: i64, end: i64) -> [TriggerEvent; 2] {
    [
        TriggerEvent {
            t: start,
            channel,
            rising: true,
        },
        TriggerEvent {
            t: end,
            channel,
            rising: false,
        },
    ]
}

/// Writer options for tests: every commit flushed (not synced to disk), with digests.
pub fn flush_options() -> WriterOptions {
    WriterOptions {
        durability: Durability::Flush,
        digests: true,
        ..WriterOptions::default()
    }
}

/// Writes a sequence into `dir` as a recorder would: before each of `frames`, the events and
/// triggers up to its exposure end; after the last, the rest; then finishes it.
pub fn write_interleaved(
    dir: &Path,
    manifest: &Manifest,
    options: WriterOptions,
    events: &EventBuffer,
    triggers: &[TriggerEvent],
    frames: &[(FrameMeta, Image)],
) {
    let mut w = SequenceWriter::create(dir, manifest, options).unwrap();
    let (mut i, mut k) = (0, 0);
    for (meta, img) in frames {
        let until = meta.exposure.unwrap().end + 1;
        let j = events.t.partition_point(|&t| t < until);
        let kk = triggers.partition_point(|t| t.t < until);
        w.write_events(events.as_slice().range(i, j), &triggers[k..kk])
            .unwrap();
        w.write_frame(meta, img.view()).unwrap();
        (i, k) = (j, kk);
    }
    w.write_events(events.as_slice().range(i, events.len()), &triggers[k..])
        .unwrap();
    w.finish().unwrap();
}
