//! Float images: the working representation of every algorithm in this crate.
//!
//! Pixels are `f32`, interleaved, row by row, in **linear light** (proportional to irradiance)
//! unless a function says otherwise. Cameras and files usually hold gamma-encoded values; the
//! [`Transfer`] of a source says how to get from one to the other, and conversion happens once,
//! at the file/sensor boundary ([`io`]), so no algorithm has to guess.
mod float_image;
pub mod io;
pub mod save;
mod transfer;

pub use float_image::{FloatImage, ImageSizeError};
pub use transfer::{linear_to_srgb, srgb_to_linear, Transfer};

/// Rec. 709 / sRGB luminance weights of linear R, G, B.
pub const LUMA_WEIGHTS: [f32; 3] = [0.2126, 0.7152, 0.0722];
