//! DSEC-style HDF5 event files (feature `hdf5`, Debian `libhdf5-dev`).
//!
//! The layout is the one DSEC publishes and most Python event-camera code reads with h5py:
//!
//! | path | type | meaning |
//! |---|---|---|
//! | `events/x`, `events/y` | u16 | pixel column, row |
//! | `events/t` | u32 | µs after `t_offset` |
//! | `events/p` | u8 | polarity, 1 = ON, 0 = OFF |
//! | `ms_to_idx` | u64 | `ms_to_idx[m]` = index of the first event with `t >= 1000·m` |
//! | `t_offset` | i64 scalar | absolute event-clock time of `t = 0`, µs |
//!
//! DSEC has no triggers and no geometry; so that nothing is lost in a conversion we add
//! `triggers/{t, channel, rising}` (t like `events/t`, channel and rising as u8) and the root
//! attributes `width` and `height`. Other readers ignore both.
//!
//! Reading accepts any integer dtype (and numpy booleans for `p`) that h5py may have written,
//! checks every value against the range our events allow, and refuses unsorted times; a
//! missing `t_offset` means 0.
mod reader;
mod writer;

use hdf5_metno as h5;

pub use reader::Hdf5Reader;
pub use writer::Hdf5Writer;

/// The group of the event columns.
const EVENTS: &str = "events";
/// The group of the trigger columns (our addition to DSEC).
const TRIGGERS: &str = "triggers";
/// Event times are stored relative to this scalar (µs).
const T_OFFSET: &str = "t_offset";
/// Per-millisecond start indices.
const MS_TO_IDX: &str = "ms_to_idx";
/// Opens files without HDF5's advisory file lock. HDF5 opens files without `O_CLOEXEC`, so
/// a child process started while a file is open (a test running h5py, a pipeline spawning
/// a tool) inherits the descriptor and its lock, and every later open of that file fails
/// with EAGAIN until the child exits. We write each file once, then read it: no concurrent
/// writer needs the lock.
fn builder() -> h5::FileBuilder {
    let mut b = h5::File::with_options();
    b.with_fapl(|p| p.file_locking(false));
    b
}

/// Root attributes naming the sensor size (our addition to DSEC).
const WIDTH: &str = "width";
const HEIGHT: &str = "height";
