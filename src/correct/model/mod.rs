//! The EvShutter network in candle (Erbach et al., CVPR 2023): FnF events and the RS image in,
//! the GS image at t_ref out. One block per file, weights named after the module tree:
//!
//! - [`sample`]: differentiable bilinear sampling (candle has no `grid_sample`);
//! - [`warp`]: backward warping with a validity mask;
//! - [`dcn`]: modulated deformable convolution (DCNv2), zero-initialised offsets and masks;
//! - [`se`][]: squeeze-and-excitation;
//! - [`conv`]: 3×3 convolution as an im2col custom op + one matrix product;
//! - [`layers`]: convolution blocks, activation, upsampling;
//! - [`warping_encoder`]: event flow at three scales and the RS features it warps;
//! - [`synthesis_encoder`]: RS image + events (brightness integration, occlusions);
//! - [`fusion_decoder`]: coarse-to-fine fusion with SE and DCN, RS shortcut;
//! - [`network`]: the whole network, padding and cropping;
//! - [`input`]: the event tensor (FnF voxel grid, or the linearised ablation input);
//! - [`weights`]: safetensors weight files with metadata, checked on load;
//! - [`infer`]: correcting one frame ([`NetCorrector`]) and the built-in weights;
//! - [`evaluate`]: the network against the model-free methods on held-out scenes;
//! - [`bench`]: inference time, memory, FLOPs;
//! - [`train`]: training on scenes the simulator makes on the fly (`evshutter train`).
//!
//! `docs/network.md` has the design, the sizes and the training record.
pub mod conv;
pub mod dcn;
mod error;
pub mod evaluate;
pub mod fusion_decoder;
pub mod infer;
pub mod input;
pub mod layers;
pub mod network;
pub mod sample;
pub mod se;
pub mod synthesis_encoder;
#[cfg(test)]
mod testing;
pub mod train;
pub mod warp;
pub mod warping_encoder;
pub mod weights;

pub use error::ModelError;
pub use infer::{NetCorrector, NetStats};
pub use input::Encoding;
pub use network::EvShutterNet;
