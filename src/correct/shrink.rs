//! How much of a one-event pixel's step `integrate` should apply.
//!
//! A pixel that fired once in its FnF window changed by somewhere between 0 and 2 contrast
//! thresholds (the event model: it fires when the change since its last event reaches C, and
//! its state at t_ref is unknown). Integration applies exactly C, which is the expected change
//! only when every change is equally likely. Where motion is slow most changes are small —
//! a pixel whose true change is Δ < C fires with probability Δ/C, and applying C then errs by
//! C − Δ: on average worse than not correcting at all when Δ < C/2.
//!
//! The tile's own events tell how large its changes are: pixels that fired twice or more
//! against pixels that fired once. Modelling a tile's nonzero changes as exponentially
//! distributed with mean `m`, that ratio is a monotonic function of `m / C`; so is the
//! expected change of a pixel that fired once, `E[Δ | one event]`. The tile's one-event
//! pixels apply that instead of C (a factor in (0, 1]); pixels with more events, whose
//! change is known to within ±C of a larger value, keep their full step.
//!
//! Measured with `evshutter bench --defaults-only --per-scene` (320 px): on the slow
//! `rotate` and `translate` scenes, clean events, `integrate` went from −0.55 and −0.51 dB
//! under `none` to +0.24 and +0.31 dB over it; its mean gain over the six scenes from +1.26
//! to +1.74 dB (clean) and +1.06 to +1.29 dB (noisy), no scene worse. Noise events, which are
//! one-event pixels in tiles with few multiple-event pixels, shrink with them.
use std::sync::OnceLock;

/// `m / C` over which the table runs (log-spaced): below, a tile's changes are all tiny;
/// above, changes are spread so widely that one event means C.
const M_RANGE: (f64, f64) = (0.02, 50.0);
const ENTRIES: usize = 256;

/// Table of (multiple/single ratio, factor), ratio increasing.
fn table() -> &'static [(f64, f64)] {
    static TABLE: OnceLock<Vec<(f64, f64)>> = OnceLock::new();
    TABLE.get_or_init(|| {
        (0..ENTRIES)
            .map(|k| {
                let f = k as f64 / (ENTRIES - 1) as f64;
                let m = M_RANGE.0 * (M_RANGE.1 / M_RANGE.0).powf(f);
                moments(m)
            })
            .collect()
    })
}

/// For exponential changes of mean `m` (units of C): (P(≥ 2 events) / P(1 event),
/// E[Δ | 1 event]). P(k events | Δ) is the hat function of width 1 around k, which sums to
/// one over k for every Δ ≥ 0.
fn moments(m: f64) -> (f64, f64) {
    let (mut p1, mut p2, mut e1) = (0.0, 0.0, 0.0);
    let upper = (40.0 * m).max(4.0);
    let steps = 20_000;
    let du = upper / steps as f64;
    for s in 0..steps {
        let u = (s as f64 + 0.5) * du;
        let density = (-u / m).exp() / m * du;
        let hat1 = (1.0 - (u - 1.0).abs()).max(0.0);
        let hat0 = (1.0 - u).max(0.0);
        p1 += hat1 * density;
        e1 += u * hat1 * density;
        p2 += (1.0 - hat0 - hat1).max(0.0) * density;
    }
    (p2 / p1.max(1e-300), (e1 / p1.max(1e-300)).min(1.0))
}

/// The factor for a tile with `single` one-event pixels and `multiple` pixels of two or
/// more events (1 when there are no one-event pixels to scale).
pub(crate) fn single_event_factor(single: u32, multiple: u32) -> f32 {
    if single == 0 {
        return 1.0;
    }
    // Half a pseudo-count: a few one-event pixels and none with more is weak evidence of
    // tiny changes, not proof.
    let ratio = (multiple as f64 + 0.5) / single as f64;
    let t = table();
    let k = t.partition_point(|&(r, _)| r < ratio);
    let factor = if k == 0 {
        t[0].1
    } else if k == t.len() {
        t[t.len() - 1].1
    } else {
        let ((r0, f0), (r1, f1)) = (t[k - 1], t[k]);
        f0 + (f1 - f0) * (ratio - r0) / (r1 - r0)
    };
    factor as f32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_factor_grows_with_the_share_of_multiple_event_pixels() {
        let f: Vec<f32> = [0, 1, 5, 20, 50, 100, 400]
            .iter()
            .map(|&m| single_event_factor(100, m))
            .collect();
        assert!(f.windows(2).all(|w| w[0] <= w[1]), "{f:?}");
        // No multiple-event pixels: changes are tiny, a single event means little.
        assert!(f[0] < 0.4, "{f:?}");
        // Many: changes are large, one event means about C.
        assert!(f[6] > 0.9, "{f:?}");
        assert_eq!(single_event_factor(0, 7), 1.0);
    }

    #[test]
    fn moments_match_the_closed_form_at_m_equal_c() {
        // E[Δ | 1 event] for m = C, integrated by hand: 0.836 C.
        let (_, e) = moments(1.0);
        assert!((e - 0.836).abs() < 0.002, "{e}");
    }
}
