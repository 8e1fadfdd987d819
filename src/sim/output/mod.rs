//! Simulated sequences on disk (`docs/format.md` §9): a normal sequence folder whose `frames/`
//! hold the sharp RS images, plus, per RS image, its blurry version and GS ground truth.
//!
//! ```text
//! SEQ/
//!   sequence.toml   [frame_sensor] shutter = "rolling", readout_us, transfer; [simulation]
//!   events.raw …    events as given by the caller (SequenceWriter)
//!   frames.csv      sharp RS images: exposure window of row 0 = [t_0, t_0]
//!   frames/         000000.png …
//!   sim/blurry.csv  same columns as frames.csv; row i is frame i with the blurry exposure
//!   sim/blurry/     000000.png …
//!   sim/gt.csv      frame,t_ref_us,file,file_bytes: GS ground truth of frame `frame` at t_ref
//!   sim/gt/         000000_00.png … (frame ordinal, then the t_ref's number)
//! ```
//!
//! [`SimSequenceWriter`] writes one, [`SimSequence`] reads it back with every frame's row
//! timings; [`render_frame`] makes the images of one frame from a scene.
mod info;
mod reader;
mod table;
mod writer;

pub use info::{SimulationInfo, SourceFrames};
pub use reader::{GtRecord, SimFrameRecord, SimSequence};
pub use writer::{render_frame, FramePlan, RenderedFrame, SimSequenceOptions, SimSequenceWriter};

/// The folder of simulator-only files.
pub const SIM_DIR: &str = "sim";
pub const BLURRY_FILE: &str = "sim/blurry.csv";
pub const BLURRY_DIR: &str = "sim/blurry";
pub const GT_FILE: &str = "sim/gt.csv";
pub const GT_DIR: &str = "sim/gt";
/// The columns of `sim/gt.csv`.
pub const GT_COLUMNS: [&str; 4] = ["frame", "t_ref_us", "file", "file_bytes"];
