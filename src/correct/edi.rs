//! `edi`: the event-based double integral per row (Pan et al. 2019, method.md §4), deblurring
//! and RS correction in one photometric step.
//!
//! Row y was exposed over `[s_y, s_y + T)`; its blurry value is `B = (1/T)∫ L(t) dt` with
//! `L(t) + ε = (L(t_ref) + ε)·exp(E(t_ref → t))`. Hence
//! `L(t_ref) + ε = (B + ε) / ((1/T)∫ exp(E(t_ref → t)) dt)`. Splitting `E(t_ref → t)` at the
//! row's mid-exposure t_y gives `(B + ε)·exp(−Δ) / M`, where Δ is the FnF sum of `integrate`
//! and `M = (1/T)∫ exp(E(t_y → t)) dt` depends only on the events inside the exposure: the
//! deblurred RS image at t_y, moved to t_ref by integration. `E` is piecewise constant, so the
//! integral is an exact sum over the pixel's events (one pass over the events, in time order).
//!
//! Deblurring runs only where it changes something: not at all for a zero exposure, and only in
//! tiles with events inside their rows' exposure windows (elsewhere M = 1 exactly).
//!
//! The pass and the rendering are `integrate`'s ([`super::integrate::correct`]), with the
//! exposure integrals on.
use super::CorrectionInput;

/// Whether `edi` deblurs `input` at all: not for a zero exposure.
pub(crate) fn deblurs(input: &CorrectionInput<'_>) -> bool {
    input.timing.exposure_us > 0
}
