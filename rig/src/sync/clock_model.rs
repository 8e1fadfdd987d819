//! The linear map from the frame camera's clock to the event clock, and its robust fit.
//!
//! Two free-running oscillators differ by an offset (seconds: each started counting at its own
//! power-up) and a rate error at the ppm level, so `event_t ≈ offset + (1 + drift)·device_t` holds
//! over a recording. The fit works in f64 on values made relative to a reference sample and with
//! the nominal slope 1 removed (it fits `event − device` against `device`), because absolute µs
//! timestamps near 1e12 would leave f64 only a few digits for a drift near 1e-5.
//!
//! The samples come from a first, index-based pairing that can be wrong in a few places (a
//! jittered edge, a glitch taken for a window), so the fit starts from a median-based line and
//! then alternates "reject residuals beyond k·MAD (within fixed bounds)" and "least squares on what
//! is left" until the inlier set stops changing.
//!
//! A limit worth knowing: both clocks quantize to whole µs. Real exposure times carry sub-µs
//! jitter, which dithers the rounding and lets the fit resolve a drift whose whole effect over the
//! recording is well under 1 µs. A perfectly regular stream (integer period on both clocks, drift near 0) gives the
//! same rounding on every frame, and then drift is only known to about 1 µs / recording span.
use super::robust::{line_fit, mad, median_f64, rms_and_max, MAD_TO_SIGMA};
use super::SyncError;

/// `event_t ≈ offset + (1 + drift)·device_t`, stored around a reference sample so that
/// predictions keep sub-µs precision whatever the magnitude of the timestamps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClockModel {
    /// Device time of the reference sample, µs on the frame camera's clock.
    pub device_ref_us: i64,
    /// Event time of the reference sample, µs on the event clock.
    pub event_ref_us: i64,
    /// Fitted `event − event_ref − (device − device_ref)` at `device_ref`, µs.
    pub intercept_us: f64,
    /// Rate error of the device clock against the event clock, as a fraction (1e-6 = 1 ppm).
    pub drift: f64,
}

impl ClockModel {
    /// The model's offset: predicted event time at device time 0, µs.
    ///
    /// This extrapolates to device time 0, so its error grows with the device timestamps' size;
    /// use [`ClockModel::predict_us`] to map times, not this.
    pub fn offset_us(&self) -> f64 {
        (self.event_ref_us - self.device_ref_us) as f64 + self.intercept_us
            - self.drift * self.device_ref_us as f64
    }

    /// Drift in ppm.
    pub fn drift_ppm(&self) -> f64 {
        self.drift * 1e6
    }

    /// Predicted event time of `device_t`, relative to `event_ref_us`, µs.
    fn predict_rel(&self, device_t: i64) -> f64 {
        let x = (device_t - self.device_ref_us) as f64;
        x + self.intercept_us + self.drift * x
    }

    /// Predicted event time of `device_t`, rounded to the µs.
    pub fn predict_us(&self, device_t: i64) -> i64 {
        self.event_ref_us + self.predict_rel(device_t).round() as i64
    }

    /// `event_t` minus the model's prediction for `device_t`, µs.
    pub fn residual_us(&self, device_t: i64, event_t: i64) -> f64 {
        let dx = device_t - self.device_ref_us;
        let du = (event_t - self.event_ref_us) - dx;
        du as f64 - self.intercept_us - self.drift * dx as f64
    }

    /// Device time whose predicted event time is `event_t`, rounded to the µs.
    pub fn device_us(&self, event_t: i64) -> i64 {
        let y = (event_t - self.event_ref_us) as f64 - self.intercept_us;
        self.device_ref_us + (y / (1.0 + self.drift)).round() as i64
    }
}

/// How outliers are rejected in the clock fit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitConfig {
    /// A sample is an outlier beyond this many robust sigmas (1.4826·MAD) of the residuals.
    pub mad_factor: f64,
    /// The rejection threshold never goes below this, µs: with exact integer timestamps the MAD
    /// can be a fraction of a µs, and rounding alone must not make a sample an outlier.
    pub min_threshold_us: f64,
    /// The rejection threshold never goes above this, µs: a residual that large is a mismatch
    /// whatever the spread of the others.
    pub max_threshold_us: f64,
    /// Rounds of reject-and-refit at most.
    pub max_iterations: usize,
}

impl Default for FitConfig {
    fn default() -> Self {
        Self {
            mad_factor: 5.0,
            min_threshold_us: 3.0,
            max_threshold_us: 500.0,
            max_iterations: 20,
        }
    }
}

impl FitConfig {
    fn validate(&self) -> Result<(), SyncError> {
        if !(self.mad_factor.is_finite() && self.mad_factor > 0.0) {
            return Err(SyncError::config(
                "mad_factor",
                self.mad_factor,
                "must be finite and > 0",
            ));
        }
        if !(self.min_threshold_us.is_finite() && self.min_threshold_us >= 0.0) {
            return Err(SyncError::config(
                "min_threshold_us",
                self.min_threshold_us,
                "must be finite and ≥ 0",
            ));
        }
        if !(self.max_threshold_us.is_finite() && self.max_threshold_us >= self.min_threshold_us) {
            return Err(SyncError::config(
                "max_threshold_us",
                self.max_threshold_us,
                "must be finite and ≥ min_threshold_us",
            ));
        }
        if self.max_iterations == 0 {
            return Err(SyncError::config("max_iterations", 0, "must be ≥ 1"));
        }
        Ok(())
    }
}

/// A fitted clock model and how well the samples agree with it.
#[derive(Clone, Debug, PartialEq)]
pub struct ClockFit {
    /// The model.
    pub model: ClockModel,
    /// Per input sample: kept by the fit (`true`) or rejected as an outlier.
    pub inliers: Vec<bool>,
    /// Number of samples kept.
    pub inlier_count: usize,
    /// RMS residual of the kept samples, µs.
    pub rms_us: f64,
    /// Largest residual magnitude among the kept samples, µs.
    pub max_abs_us: f64,
    /// The rejection threshold of the last round, µs.
    pub threshold_us: f64,
}

/// Fit `event_t ≈ offset + (1 + drift)·device_t` to `(device_t, event_t)` samples (µs), rejecting
/// outliers.
///
/// Needs two samples at different device times; fails rather than return a NaN model.
pub fn fit_clock(samples: &[(i64, i64)], config: &FitConfig) -> Result<ClockFit, SyncError> {
    config.validate()?;
    if samples.len() < 2 {
        return Err(SyncError::TooFew {
            what: "clock samples",
            needed: 2,
            got: samples.len(),
        });
    }
    let (device_ref, event_ref) = samples[0];
    // x: device time since the reference; u: how far the event clock ran ahead of the device
    // clock since then. Both are exact integers well inside f64's 53 bits.
    let points: Vec<(f64, f64)> = samples
        .iter()
        .map(|&(d, e)| {
            let dx = d - device_ref;
            (dx as f64, ((e - event_ref) - dx) as f64)
        })
        .collect();

    let (mut a, mut b) = robust_start(&points).ok_or(SyncError::DegenerateFit {
        reason: "all clock samples share one device time",
    })?;
    let mut inliers = vec![true; points.len()];
    let mut threshold = config.max_threshold_us;
    for _ in 0..config.max_iterations {
        let residuals: Vec<f64> = points.iter().map(|&(x, u)| u - a - b * x).collect();
        let center = median_f64(&residuals).unwrap_or(0.0);
        let sigma = MAD_TO_SIGMA * mad(&residuals, center).unwrap_or(0.0);
        threshold =
            (config.mad_factor * sigma).clamp(config.min_threshold_us, config.max_threshold_us);
        let next: Vec<bool> = residuals.iter().map(|r| r.abs() <= threshold).collect();
        let kept: Vec<(f64, f64)> = points
            .iter()
            .zip(&next)
            .filter(|(_, &keep)| keep)
            .map(|(p, _)| *p)
            .collect();
        let (na, nb) = line_fit(&kept).ok_or(SyncError::DegenerateFit {
            reason:
                "fewer than two clock samples at distinct device times survive outlier rejection",
        })?;
        let settled = next == inliers;
        (a, b, inliers) = (na, nb, next);
        if settled {
            break;
        }
    }

    let model = ClockModel {
        device_ref_us: device_ref,
        event_ref_us: event_ref,
        intercept_us: a,
        drift: b,
    };
    let kept_residuals = samples
        .iter()
        .zip(&inliers)
        .filter(|(_, &keep)| keep)
        .map(|(&(d, e), _)| model.residual_us(d, e));
    let (rms_us, max_abs_us) = rms_and_max(kept_residuals);
    Ok(ClockFit {
        model,
        inlier_count: inliers.iter().filter(|&&k| k).count(),
        inliers,
        rms_us,
        max_abs_us,
        threshold_us: threshold,
    })
}

/// A first line that a few wild samples cannot drag: the slope is the median of slopes between
/// sample i and sample i + n/2 (in device-time order, so each baseline spans about half the
/// recording), the intercept the median of what is left. Least squares for fewer than 4 samples.
fn robust_start(points: &[(f64, f64)]) -> Option<(f64, f64)> {
    if points.len() < 4 {
        return line_fit(points);
    }
    let mut sorted = points.to_vec();
    sorted.sort_by(|p, q| p.0.total_cmp(&q.0));
    let half = sorted.len() / 2;
    let slopes: Vec<f64> = (0..half)
        .filter_map(|i| {
            let (p, q) = (sorted[i], sorted[i + half]);
            (q.0 != p.0).then(|| (q.1 - p.1) / (q.0 - p.0))
        })
        .collect();
    let b = median_f64(&slopes)?;
    let rest: Vec<f64> = points.iter().map(|&(x, u)| u - b * x).collect();
    let a = median_f64(&rest)?;
    Some((a, b))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Samples of `event = offset + (1 + drift)·device`, rounded to the µs.
    fn samples(offset: f64, drift_ppm: f64, device0: i64, step: i64, n: i64) -> Vec<(i64, i64)> {
        (0..n)
            .map(|k| {
                let d = device0 + k * step;
                let e = offset + d as f64 + drift_ppm * 1e-6 * d as f64;
                (d, e.round() as i64)
            })
            .collect()
    }

    #[test]
    fn recovers_offset_and_drift() {
        for drift_ppm in [-50.0, -3.3, 0.0, 17.0, 50.0] {
            let s = samples(3_217_654.0, drift_ppm, 12_000_000, 33_333, 1000);
            let fit = fit_clock(&s, &FitConfig::default()).unwrap();
            assert!((fit.model.offset_us() - 3_217_654.0).abs() < 1.0, "{fit:?}");
            assert!((fit.model.drift_ppm() - drift_ppm).abs() < 0.1, "{fit:?}");
            assert_eq!(fit.inlier_count, 1000);
            assert!(fit.max_abs_us <= 1.0);
            for &(d, e) in &s {
                assert!((fit.model.predict_us(d) - e).abs() <= 1);
            }
            let (d, e) = s[500];
            assert!((fit.model.device_us(e) - d).abs() <= 1);
        }
    }

    #[test]
    fn rejects_a_few_mismatches() {
        let mut s = samples(-5_000_000.0, 42.0, 1_000, 6_250, 400);
        for (i, shift) in [
            (3, 6_250),
            (100, -900),
            (101, 40),
            (250, 12_500),
            (399, -30),
        ] {
            s[i].1 += shift;
        }
        let fit = fit_clock(&s, &FitConfig::default()).unwrap();
        assert_eq!(fit.inlier_count, 395);
        for i in [3, 100, 101, 250, 399] {
            assert!(!fit.inliers[i]);
        }
        assert!((fit.model.drift_ppm() - 42.0).abs() < 0.1);
        assert!((fit.model.offset_us() + 5_000_000.0).abs() < 1.0);
    }

    #[test]
    fn degenerate_input_is_an_error() {
        let cfg = FitConfig::default();
        assert!(matches!(
            fit_clock(&[(1, 2)], &cfg),
            Err(SyncError::TooFew { got: 1, .. })
        ));
        assert!(matches!(
            fit_clock(&[(1, 2), (1, 3), (1, 4), (1, 5)], &cfg),
            Err(SyncError::DegenerateFit { .. })
        ));
        let bad = FitConfig {
            mad_factor: f64::NAN,
            ..cfg
        };
        assert!(matches!(
            fit_clock(&[(1, 2), (2, 3)], &bad),
            Err(SyncError::InvalidConfig { .. })
        ));
    }
}
