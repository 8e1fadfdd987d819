//! Dense representations of FnF output ([`crate::correct::fnf::FnfEvents`]) for downstream models and for
//! inspection: voxel grids linear in time (Zhu et al. 2019), per-pixel polarity sums and event
//! counts.
//!
//! Events sit at real frame coordinates once the sensor alignment is applied; every
//! representation either rounds them to the nearest pixel ([`Spatial::Nearest`], exact for the
//! identity alignment) or splats them bilinearly ([`Spatial::Bilinear`], as TimeLens' trilinear
//! voxel grid does).
mod planes;
mod sums;
mod voxel;

pub use planes::{Planes, Spatial};
pub use sums::{event_counts, polarity_sum};
pub use voxel::{voxel_grid, TimeWindow, ValueNorm, VoxelOptions};

/// A representation that cannot be built.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RepresentationError {
    #[error("a voxel grid needs at least one time bin, got {0}")]
    NoBins(usize),
}
