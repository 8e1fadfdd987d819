//! [`EventSimConfig`]: contrast thresholds, mismatch, refractory period and noise of a simulated
//! event sensor, with presets and validation.
use evshutter_rig::Geometry;

use super::error::EventSimError;

/// Prophesee Gen4 (IMX636, EVK4) sensor size: 1280 × 720.
pub const GEN4_GEOMETRY: Geometry = Geometry::new(1280, 720);

/// Smallest per-pixel threshold after mismatch (log units), as v2e clamps it: a pixel with a
/// near-zero threshold would fire on rounding noise alone.
pub const MIN_THRESHOLD: f64 = 0.01;

/// Largest shot-noise rate accepted (Hz per pixel): one event per µs is already more than a
/// sensor's bandwidth, and larger rates only make the simulation slow.
pub const MAX_NOISE_HZ: f64 = 1e6;

/// How a simulated event pixel turns log intensity into events.
///
/// Thresholds are in natural-log units of linear intensity (ESIM and v2e use the same units, so
/// their published values carry over). All times are integer µs.
#[derive(Clone, Debug, PartialEq)]
pub struct EventSimConfig {
    /// Nominal ON threshold: an ON event each time log intensity rises this much above the
    /// pixel's reference.
    pub contrast_pos: f64,
    /// Nominal OFF threshold (positive number): an OFF event for each fall of this much.
    pub contrast_neg: f64,
    /// Standard deviation of the per-pixel threshold mismatch (log units, absolute, as v2e's
    /// `sigma_thres`), drawn once per pixel and polarity from `seed` and fixed for the run;
    /// thresholds are clamped to at least [`MIN_THRESHOLD`].
    pub threshold_sigma: f64,
    /// After an event, a pixel emits nothing for this many µs (crossings in that time still
    /// move its reference, as in ESIM, so the change is lost as on a real pixel held in reset).
    pub refractory_us: i64,
    /// Shot-noise rate per pixel (Hz, ON and OFF together, half each): Poisson events at random
    /// times that reset the pixel's reference to the current level, like a spurious comparator
    /// trip. Constant in intensity (v2e scales it with brightness; we do not).
    pub shot_noise_hz: f64,
    /// Leak rate per pixel (Hz): the reference drifts down by `leak_hz · contrast_pos` per
    /// second, so a static pixel emits ON events at about this rate (v2e's leak). The rate is
    /// spread log-normally over pixels (0.1 decades) and each pixel starts at a random phase, so
    /// leak events are not synchronised.
    pub leak_hz: f64,
    /// Log intensity is `ln(I + log_eps)` for linear intensity `I` (negative `I` counts as 0),
    /// which guards black pixels and sets how strongly dark regions are suppressed.
    pub log_eps: f64,
    /// Seed of the per-pixel thresholds, leak rates and noise streams; the same seed and input
    /// give the same events on any machine and any thread count.
    pub seed: u64,
}

impl EventSimConfig {
    /// An ideal sensor: thresholds 0.2 (ESIM's and v2e's common value), no mismatch, no
    /// refractory period, no noise.
    pub fn clean() -> Self {
        Self {
            contrast_pos: 0.2,
            contrast_neg: 0.2,
            threshold_sigma: 0.0,
            refractory_us: 0,
            shot_noise_hz: 0.0,
            leak_hz: 0.0,
            log_eps: 1e-3,
            seed: 0,
        }
    }

    /// A v2e-like real sensor: thresholds 0.2 with mismatch σ 0.03 (v2e's default), the shot
    /// noise (5 Hz) and leak (0.1 Hz) of v2e's `noisy` preset, and ESIM's 100 µs refractory
    /// period.
    pub fn noisy() -> Self {
        Self {
            threshold_sigma: 0.03,
            refractory_us: 100,
            shot_noise_hz: 5.0,
            leak_hz: 0.1,
            ..Self::clean()
        }
    }

    /// The same config with another seed.
    pub fn with_seed(self, seed: u64) -> Self {
        Self { seed, ..self }
    }

    /// Checks every field; the error names the first bad one.
    pub fn validate(&self) -> Result<(), EventSimError> {
        let bad = |field: &'static str, value: String, reason: &'static str| {
            Err(EventSimError::Config {
                field,
                value,
                reason,
            })
        };
        for (field, c) in [
            ("contrast_pos", self.contrast_pos),
            ("contrast_neg", self.contrast_neg),
        ] {
            if !c.is_finite() || c < MIN_THRESHOLD {
                return bad(
                    field,
                    c.to_string(),
                    "must be a finite threshold of at least 0.01 (log units)",
                );
            }
            if c > 10.0 {
                return bad(
                    field,
                    c.to_string(),
                    "must be at most 10 log units (e^10 contrast)",
                );
            }
        }
        if !self.threshold_sigma.is_finite() || !(0.0..=1.0).contains(&self.threshold_sigma) {
            return bad(
                "threshold_sigma",
                self.threshold_sigma.to_string(),
                "must be finite, in 0 ..= 1 (log units)",
            );
        }
        if self.refractory_us < 0 {
            return bad(
                "refractory_us",
                self.refractory_us.to_string(),
                "must not be negative",
            );
        }
        for (field, rate) in [
            ("shot_noise_hz", self.shot_noise_hz),
            ("leak_hz", self.leak_hz),
        ] {
            if !rate.is_finite() || !(0.0..=MAX_NOISE_HZ).contains(&rate) {
                return bad(
                    field,
                    rate.to_string(),
                    "must be finite, in 0 ..= 1e6 Hz per pixel",
                );
            }
        }
        if !self.log_eps.is_finite() || !(1e-30..=1.0).contains(&self.log_eps) {
            return bad(
                "log_eps",
                self.log_eps.to_string(),
                "must be in 1e-30 ..= 1: it guards ln(0) for black pixels",
            );
        }
        Ok(())
    }
}

impl Default for EventSimConfig {
    fn default() -> Self {
        Self::clean()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn field_of(config: &EventSimConfig) -> Option<&'static str> {
        match config.validate() {
            Err(EventSimError::Config { field, .. }) => Some(field),
            Err(other) => panic!("unexpected error {other}"),
            Ok(()) => None,
        }
    }

    #[test]
    fn presets_are_valid() {
        assert_eq!(field_of(&EventSimConfig::clean()), None);
        assert_eq!(field_of(&EventSimConfig::noisy()), None);
        assert_eq!(GEN4_GEOMETRY.pixel_count(), 1280 * 720);
    }

    #[test]
    fn errors_name_the_field() {
        let c = EventSimConfig::clean;
        let cases: Vec<(EventSimConfig, &str)> = vec![
            (
                EventSimConfig {
                    contrast_pos: 0.0,
                    ..c()
                },
                "contrast_pos",
            ),
            (
                EventSimConfig {
                    contrast_neg: f64::NAN,
                    ..c()
                },
                "contrast_neg",
            ),
            (
                EventSimConfig {
                    threshold_sigma: -0.1,
                    ..c()
                },
                "threshold_sigma",
            ),
            (
                EventSimConfig {
                    refractory_us: -1,
                    ..c()
                },
                "refractory_us",
            ),
            (
                EventSimConfig {
                    shot_noise_hz: f64::INFINITY,
                    ..c()
                },
                "shot_noise_hz",
            ),
            (
                EventSimConfig {
                    leak_hz: -1.0,
                    ..c()
                },
                "leak_hz",
            ),
            (
                EventSimConfig {
                    log_eps: 0.0,
                    ..c()
                },
                "log_eps",
            ),
        ];
        for (config, field) in cases {
            assert_eq!(field_of(&config), Some(field));
            let text = config.validate().unwrap_err().to_string();
            assert!(text.contains(field), "{text}");
        }
    }
}
