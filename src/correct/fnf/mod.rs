//! Filter and Flip (FnF): the event transformation of EvShutter (Erbach et al., CVPR 2023,
//! Sec. 3.2) that turns the events recorded during an RS frame into the events of the change
//! from the global-shutter image at `t_ref` to the RS image.
//!
//! For frame row y with mid-exposure t_y (after mapping event pixels into the frame with the
//! sensor alignment, [`crate::correct::alignment`]):
//! - **filter**: keep only the events of row y with t between t_y and t_ref (half-open, see
//!   [`Side::of`]);
//! - **flip**: events before t_ref get their polarity inverted and their time mirrored,
//!   `t' = 2·t_ref − t`, so every row's transformed stream starts at t_ref (GS time) and ends at
//!   t_ref + |t_y − t_ref| (its RS time).
//!
//! Any t_ref in the frame's window works (first row, middle, last row, a sweep for GS video);
//! one outside is an error ([`FnfError::TrefOutside`]).
//!
//! Consumers either collect the stream ([`FnfFrame::transform`] → [`FnfEvents`], for voxel
//! grids and motion estimation) or visit it ([`FnfFrame::for_each_fnf`], for accumulations that
//! must not allocate per event).
mod error;
mod frame;
mod rows;
mod transform;

pub use error::FnfError;
pub use frame::{FnfFrame, MappedEvent, PassCounts};
pub use rows::RowClock;
pub use transform::{FnfCounts, FnfEvent, FnfEvents, Side};

#[cfg(test)]
mod tests;
