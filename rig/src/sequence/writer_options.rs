//! How a sequence is written: index and checkpoint intervals, durability, digests, PNG
//! compression (read by both halves of the writer through [`super::shared::Shared`]).
use super::durable::Durability;
use super::image_file::PngCompression;

/// How a sequence is written.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WriterOptions {
    /// An index entry at least every this many µs of event time (window reads then cost at most
    /// two such intervals more than the window).
    pub index_interval_us: i64,
    /// … and at least every this many bytes of `events.raw`.
    pub index_interval_bytes: u64,
    /// `events.raw` and `triggers.csv` are synced at least every this many µs of event time.
    pub checkpoint_interval_us: i64,
    pub durability: Durability,
    /// Compute the four SHA3 event digests and store them in the manifest (costs CPU time per
    /// event; off for live recording at full rate).
    pub digests: bool,
    pub png_compression: PngCompression,
}

impl Default for WriterOptions {
    fn default() -> Self {
        Self {
            index_interval_us: 5_000,
            index_interval_bytes: 256 << 10,
            checkpoint_interval_us: 250_000,
            durability: Durability::Fsync,
            digests: false,
            png_compression: PngCompression::Fast,
        }
    }
}
