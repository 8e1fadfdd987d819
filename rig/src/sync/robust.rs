//! Small robust statistics shared by the sync steps.
//!
//! Trigger streams are clean almost everywhere and wrong in a few places (a lost edge, a bounce),
//! so every "typical value" in sync is a median: it ignores the few bad samples that a mean would
//! follow.

/// Median of integers; `None` when empty. For an even count it takes the lower middle value, so
/// the result is always one of the samples and stays an exact integer (a period or exposure
/// length in µs).
pub(crate) fn median_i64(values: &[i64]) -> Option<i64> {
    if values.is_empty() {
        return None;
    }
    let mut v = values.to_vec();
    let mid = (v.len() - 1) / 2;
    let (_, m, _) = v.select_nth_unstable(mid);
    Some(*m)
}

/// Median of finite floats; `None` when empty. Even counts average the two middle values.
pub(crate) fn median_f64(values: &[f64]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

/// Scale factor that turns a median absolute deviation into a standard deviation for Gaussian
/// noise, so thresholds can be stated in "sigmas".
pub(crate) const MAD_TO_SIGMA: f64 = 1.482_6;

/// Median absolute deviation of `values` about `center`; `None` when empty.
pub(crate) fn mad(values: &[f64], center: f64) -> Option<f64> {
    let dev: Vec<f64> = values.iter().map(|v| (v - center).abs()).collect();
    median_f64(&dev)
}

/// Root mean square and largest magnitude of `values`; `(0, 0)` when empty.
pub(crate) fn rms_and_max(values: impl IntoIterator<Item = f64>) -> (f64, f64) {
    let (mut sum_sq, mut max, mut n) = (0.0f64, 0.0f64, 0usize);
    for v in values {
        sum_sq += v * v;
        max = max.max(v.abs());
        n += 1;
    }
    if n == 0 {
        (0.0, 0.0)
    } else {
        ((sum_sq / n as f64).sqrt(), max)
    }
}

/// Least-squares line `y = a + b·x` through the points, in f64.
///
/// Callers pass values already made relative to a reference sample (and, for the clock, with the
/// nominal slope removed), so the sums stay small and the f64 result keeps sub-µs precision.
/// Centering on the means before summing avoids the cancellation of the textbook formula. `None`
/// when fewer than two points or all x are equal.
pub(crate) fn line_fit(points: &[(f64, f64)]) -> Option<(f64, f64)> {
    if points.len() < 2 {
        return None;
    }
    let n = points.len() as f64;
    let mx = points.iter().map(|p| p.0).sum::<f64>() / n;
    let my = points.iter().map(|p| p.1).sum::<f64>() / n;
    let (mut sxx, mut sxy) = (0.0f64, 0.0f64);
    for &(x, y) in points {
        let dx = x - mx;
        sxx += dx * dx;
        sxy += dx * (y - my);
    }
    if sxx <= 0.0 || !sxx.is_finite() {
        return None;
    }
    let b = sxy / sxx;
    let a = my - b * mx;
    (a.is_finite() && b.is_finite()).then_some((a, b))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn medians() {
        assert_eq!(median_i64(&[]), None);
        assert_eq!(median_i64(&[5, 1, 3]), Some(3));
        assert_eq!(median_i64(&[4, 1, 3, 2]), Some(2));
        assert_eq!(median_f64(&[4.0, 1.0, 3.0, 2.0]), Some(2.5));
        assert_eq!(mad(&[1.0, 2.0, 3.0, 100.0], 2.5), Some(1.0));
    }

    #[test]
    fn line_fit_exact_and_degenerate() {
        let pts: Vec<(f64, f64)> = (0..10).map(|i| (i as f64, 3.0 + 0.5 * i as f64)).collect();
        let (a, b) = line_fit(&pts).unwrap();
        assert!((a - 3.0).abs() < 1e-12 && (b - 0.5).abs() < 1e-12);
        assert_eq!(line_fit(&[(1.0, 2.0)]), None);
        assert_eq!(line_fit(&[(1.0, 2.0), (1.0, 3.0)]), None);
    }

    #[test]
    fn rms_of_nothing_is_zero() {
        assert_eq!(rms_and_max(std::iter::empty()), (0.0, 0.0));
        let (rms, max) = rms_and_max([3.0, -4.0]);
        assert!((rms - 12.5f64.sqrt()).abs() < 1e-12);
        assert_eq!(max, 4.0);
    }
}
