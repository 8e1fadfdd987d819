//! The event data model: what a decoder produces and every algorithm consumes.
mod buffer;
mod digest;
mod geometry;
mod summary;
mod trigger;

pub use buffer::{ColumnLengthError, EventBuffer, EventSlice};
pub use digest::{DigestHex, FieldDigests};
pub use geometry::{Geometry, GeometryError};
pub use summary::{StreamSummary, TriggerSummary};
pub use trigger::TriggerEvent;
