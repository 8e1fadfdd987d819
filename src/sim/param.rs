//! Scalar motion parameters as functions of time: the building block of every camera path,
//! object path and illumination change.
//!
//! Times are `f64` seconds relative to the scene origin ([`super::Scene::origin_us`]), so a
//! scene placed 2^40 µs into an event stream evaluates exactly as one placed at 0. Every profile
//! is evaluated in O(1) at any time (no stepping from the origin), so an hours-long sequence
//! costs the same per frame as a short one.

/// How a parameter moves away from its start value.
#[derive(Clone, Debug, PartialEq)]
pub enum Profile {
    /// `p(t) = start + velocity·t`.
    Constant { velocity: f64 },
    /// `p(t) = start + velocity·t + acceleration·t²/2`.
    Accelerating { velocity: f64, acceleration: f64 },
    /// `p(t) = start + amplitude·sin(2π·freq_hz·t + phase)`: vibration, hand shake.
    Oscillating {
        amplitude: f64,
        freq_hz: f64,
        phase: f64,
    },
    /// `p(t) = start + velocity·t + amplitude·r(t)`, where `r` interpolates linearly between
    /// knots every `segment_s` seconds holding values in [−1, 1] drawn from `seed`: the velocity
    /// jumps at every knot (a jerky hand-held camera). Knot values come from a hash of the knot
    /// number, so any time is evaluated in O(1) and equal seeds give equal paths.
    Jerky {
        velocity: f64,
        amplitude: f64,
        segment_s: f64,
        seed: u64,
    },
}

/// One scalar parameter of a path: a start value and a [`Profile`].
#[derive(Clone, Debug, PartialEq)]
pub struct Param {
    pub start: f64,
    pub profile: Profile,
}

impl Default for Param {
    fn default() -> Self {
        Self::fixed(0.0)
    }
}

impl Param {
    /// A parameter that never changes.
    pub fn fixed(value: f64) -> Self {
        Self {
            start: value,
            profile: Profile::Constant { velocity: 0.0 },
        }
    }

    /// `start + velocity·t`.
    pub fn linear(start: f64, velocity: f64) -> Self {
        Self {
            start,
            profile: Profile::Constant { velocity },
        }
    }

    /// True when the parameter has the same value at every time.
    pub fn is_fixed(&self) -> bool {
        match self.profile {
            Profile::Constant { velocity } => velocity == 0.0,
            Profile::Accelerating {
                velocity,
                acceleration,
            } => velocity == 0.0 && acceleration == 0.0,
            Profile::Oscillating {
                amplitude, freq_hz, ..
            } => amplitude == 0.0 || freq_hz == 0.0,
            Profile::Jerky {
                velocity,
                amplitude,
                ..
            } => velocity == 0.0 && amplitude == 0.0,
        }
    }

    /// The value at `t` seconds after the scene origin.
    #[inline]
    pub fn value(&self, t: f64) -> f64 {
        self.start
            + match self.profile {
                Profile::Constant { velocity } => velocity * t,
                Profile::Accelerating {
                    velocity,
                    acceleration,
                } => velocity * t + 0.5 * acceleration * t * t,
                Profile::Oscillating {
                    amplitude,
                    freq_hz,
                    phase,
                } => amplitude * (std::f64::consts::TAU * freq_hz * t + phase).sin(),
                Profile::Jerky {
                    velocity,
                    amplitude,
                    segment_s,
                    seed,
                } => velocity * t + amplitude * jerky_offset(t, segment_s, seed),
            }
    }

    /// An upper bound of |dp/dt| over `[t0, t1]` (seconds).
    pub fn speed_bound(&self, t0: f64, t1: f64) -> f64 {
        match self.profile {
            Profile::Constant { velocity } => velocity.abs(),
            Profile::Accelerating {
                velocity,
                acceleration,
            } => (velocity + acceleration * t0)
                .abs()
                .max((velocity + acceleration * t1).abs()),
            Profile::Oscillating {
                amplitude, freq_hz, ..
            } => (amplitude * std::f64::consts::TAU * freq_hz).abs(),
            Profile::Jerky {
                velocity,
                amplitude,
                segment_s,
                ..
            } => velocity.abs() + 2.0 * amplitude.abs() / segment_s,
        }
    }

    /// The longest time step (seconds) over `[t0, t1]` in which this parameter changes by at
    /// most `max_change` and its curvature is resolved (an oscillation gets 32 steps per period,
    /// a jerky segment 16), so that the straight chord between two steps is close to the path.
    /// `f64::INFINITY` when the parameter needs no subdivision.
    pub fn max_step(&self, t0: f64, t1: f64, max_change: f64) -> f64 {
        if self.is_fixed() {
            return f64::INFINITY;
        }
        let speed = self.speed_bound(t0, t1);
        let mut step = if speed > 0.0 && max_change.is_finite() {
            max_change / speed
        } else {
            f64::INFINITY
        };
        match self.profile {
            Profile::Oscillating { freq_hz, .. } if freq_hz != 0.0 => {
                step = step.min(1.0 / (32.0 * freq_hz.abs()));
            }
            Profile::Jerky { segment_s, .. } => step = step.min(segment_s / 16.0),
            _ => {}
        }
        step
    }
}

/// The piecewise-linear noise of [`Profile::Jerky`], in [−1, 1].
fn jerky_offset(t: f64, segment_s: f64, seed: u64) -> f64 {
    let s = t / segment_s;
    let k = s.floor();
    let f = s - k;
    // Knot numbers far beyond i64 cannot occur for finite scenes; saturate rather than wrap.
    let k = k.clamp(-9.0e18, 9.0e18) as i64;
    let a = knot_value(seed, k);
    let b = knot_value(seed, k.wrapping_add(1));
    a + (b - a) * f
}

fn knot_value(seed: u64, k: i64) -> f64 {
    let h = splitmix64(seed ^ splitmix64(k as u64));
    // 53 random bits → [0, 1) → [−1, 1).
    (h >> 11) as f64 * (2.0 / (1u64 << 53) as f64) - 1.0
}

/// SplitMix64 as a hash (the workspace's one generator, `evshutter_rig::rng`): every seeded
/// choice in the simulator (textures, jerky knots) goes through it, so equal seeds give
/// byte-identical scenes on every platform.
pub use evshutter_rig::rng::splitmix64;

/// Folds `p` into `[−limit, limit]` as a triangle wave (identity inside the range). Parameters
/// whose range is bounded by geometry — zoom, tilt, illumination — are folded so that an
/// hours-long constant-velocity or accelerating profile stays a valid camera instead of
/// degenerating (a zoom of 2^1000, a plane seen edge-on); the speed is unchanged by folding.
#[inline]
pub fn fold(p: f64, limit: f64) -> f64 {
    if p.abs() <= limit {
        return p;
    }
    let period = 4.0 * limit;
    let r = (p + limit).rem_euclid(period);
    let r = if r > 2.0 * limit { period - r } else { r };
    r - limit
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn profiles_evaluate() {
        let p = Param::linear(2.0, 3.0);
        assert_eq!(p.value(0.5), 3.5);
        let a = Param {
            start: 1.0,
            profile: Profile::Accelerating {
                velocity: 2.0,
                acceleration: 4.0,
            },
        };
        assert_eq!(a.value(1.0), 1.0 + 2.0 + 2.0);
        assert_eq!(a.speed_bound(0.0, 1.0), 6.0);
        let o = Param {
            start: 0.0,
            profile: Profile::Oscillating {
                amplitude: 2.0,
                freq_hz: 0.25,
                phase: 0.0,
            },
        };
        assert!((o.value(1.0) - 2.0).abs() < 1e-12);
        assert!((o.max_step(0.0, 1.0, f64::INFINITY) - 1.0 / 8.0).abs() < 1e-12);
    }

    #[test]
    fn jerky_is_continuous_bounded_and_seeded() {
        let j = |seed| Param {
            start: 0.0,
            profile: Profile::Jerky {
                velocity: 0.0,
                amplitude: 1.0,
                segment_s: 0.1,
                seed,
            },
        };
        let p = j(7);
        let mut prev = p.value(0.0);
        let mut slopes = Vec::new();
        for i in 1..=2000 {
            let t = i as f64 * 1e-3;
            let v = p.value(t);
            assert!(v.abs() <= 1.0);
            // Continuous: at most 2/segment per ms.
            assert!((v - prev).abs() <= 2.0 / 0.1 * 1e-3 + 1e-12);
            slopes.push(v - prev);
            prev = v;
        }
        // The velocity really changes (it is jerky, not linear).
        let distinct = slopes
            .windows(2)
            .filter(|w| (w[0] - w[1]).abs() > 1e-6)
            .count();
        assert!(distinct >= 10, "{distinct}");
        assert_eq!(j(7).value(0.1234), p.value(0.1234));
        assert_ne!(j(8).value(0.1234), p.value(0.1234));
        // Far times are O(1) and finite.
        assert!(p.value(1.1e6).is_finite());
    }

    #[test]
    fn fold_is_a_triangle_wave() {
        assert_eq!(fold(0.3, 1.0), 0.3);
        assert!((fold(1.5, 1.0) - 0.5).abs() < 1e-12);
        assert!((fold(3.5, 1.0) + 0.5).abs() < 1e-12);
        assert!((fold(-1.25, 1.0) + 0.75).abs() < 1e-12);
        assert!(fold(1e300, 2.0).abs() <= 2.0);
    }
}
