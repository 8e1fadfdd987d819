//! Rolling-shutter simulation: RS, blurry RS and GS ground truth from global-shutter frames.
pub mod interpolate;
