//! Chunk data: per-frame metadata the camera appends to the image (SFNC `ChunkModeActive`,
//! `ChunkSelector`, `ChunkEnable`), read back with Aravis's chunk parser.
//!
//! The camera's own frame id, exposure-start timestamp and exposure are better than what the
//! transport reports: the transport's id is a 16-bit block counter on GigE and the leader
//! timestamp is not the exposure start on every camera. Chunk settings cannot change while
//! acquiring, so they are set once at open.
use aravis::prelude::*;
use aravis::{Buffer, Camera, ChunkParser};

use super::features::Features;

/// The chunks asked for, in the SFNC names of `ChunkSelector`.
const WANTED: [&str; 3] = ["FrameID", "Timestamp", "ExposureTime"];

/// What one buffer's chunks said.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ChunkValues {
    pub frame_id: Option<u64>,
    pub timestamp_ns: Option<i64>,
    pub exposure_us: Option<f64>,
}

pub(crate) struct Chunks {
    parser: ChunkParser,
    /// The chunks that were enabled.
    pub enabled: Vec<&'static str>,
}

impl Chunks {
    /// Turns chunk mode on with the wanted chunks the camera offers; `None` for a camera
    /// without chunk data (the transport's id and timestamp are used then).
    pub fn enable(cam: &Camera, f: &Features<'_>) -> Option<Self> {
        if !f.available("ChunkModeActive") || !f.chunks_available() {
            return None;
        }
        f.set_boolean("ChunkModeActive", true).ok()?;
        let offered = f.entries("ChunkSelector");
        let mut enabled = Vec::new();
        for chunk in WANTED {
            if offered.iter().any(|o| o == chunk)
                && f.set_string("ChunkSelector", chunk).is_ok()
                && f.set_boolean("ChunkEnable", true).is_ok()
            {
                enabled.push(chunk);
            }
        }
        if enabled.is_empty() {
            let _ = f.set_boolean("ChunkModeActive", false);
            return None;
        }
        let parser = cam.create_chunk_parser()?;
        Some(Self { parser, enabled })
    }

    /// The values in `buffer`'s chunks (all `None` when it carries none).
    pub fn read(&self, buffer: &Buffer) -> ChunkValues {
        if !buffer.has_chunks() {
            return ChunkValues::default();
        }
        let on = |c: &str| self.enabled.contains(&c);
        ChunkValues {
            frame_id: on("FrameID")
                .then(|| self.parser.integer_value(buffer, "ChunkFrameID").ok())
                .flatten()
                .and_then(|v| u64::try_from(v).ok()),
            timestamp_ns: on("Timestamp")
                .then(|| self.parser.integer_value(buffer, "ChunkTimestamp").ok())
                .flatten(),
            exposure_us: on("ExposureTime")
                .then(|| self.parser.float_value(buffer, "ChunkExposureTime").ok())
                .flatten(),
        }
    }
}
