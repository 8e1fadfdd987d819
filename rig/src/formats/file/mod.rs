//! One entry point for every event file: open any supported file and stream its events, or
//! write events in any supported format. `inspect`, `convert` and the recorder build on this.
mod detect;
mod reader;
mod writer;

pub use detect::{detect, Detected};
pub use reader::{EventReader, OpenOptions};
pub use writer::EventWriter;
