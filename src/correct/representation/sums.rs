//! Per-pixel polarity sums and event counts of FnF output.
use super::{Planes, Spatial};
use crate::correct::fnf::FnfEvents;

/// Σ ±1 per pixel over the transformed (flipped) polarities: the net number of threshold
/// crossings from the GS to the RS image. One plane.
pub fn polarity_sum(events: &FnfEvents, spatial: Spatial) -> Planes {
    let mut out = Planes::zeros(events.frame_width, events.frame_height, 1);
    for i in 0..events.len() {
        let v = if events.on[i] { 1.0 } else { -1.0 };
        out.splat(0, events.x[i], events.y[i], v, spatial);
    }
    out
}

/// Event counts per pixel: plane 0 counts ON, plane 1 OFF (flipped polarities), as SelfUnroll
/// feeds its networks.
pub fn event_counts(events: &FnfEvents, spatial: Spatial) -> Planes {
    let mut out = Planes::zeros(events.frame_width, events.frame_height, 2);
    for i in 0..events.len() {
        let p = if events.on[i] { 0 } else { 1 };
        out.splat(p, events.x[i], events.y[i], 1.0, spatial);
    }
    out
}
