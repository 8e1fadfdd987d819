//! `evshutter bench`: run time against error of every correction method and its settings on
//! simulated benchmark scenes.
pub mod simulate;

pub use simulate::{simulate, Recording};
