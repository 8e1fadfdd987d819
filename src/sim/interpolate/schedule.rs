//! How many frames to insert per pair, and how much each latent frame contributes to an RS row.
//!
//! Latent video: within a pair `[t_p, t_q]` split into N equal steps, the latent frames sit at
//! `τ_i = t_p + i·(t_q − t_p)/N`, i = 0..=N (i = 0 and N are the GS frames themselves), and
//! the latent video between two latent frames is their **linear blend in time**
//! (piecewise-linear, not piecewise-constant). Why: piecewise-constant makes a sharp RS image
//! a stack of horizontal bands copied from whole latent frames — the aliasing the adaptive
//! rule is meant to remove — and makes the result depend on where the latent grid happens to
//! fall; with the linear blend a row at t_y is interpolated at exactly t_y, and Eq. 1's
//! integral over an exposure window has exact closed-form weights (integrals of hat
//! functions).

/// How the number of steps N per frame pair is chosen.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Interpolation {
    /// vid2e's rule: N = ⌈max displacement / `max_px`⌉ (≥ 1), so consecutive latent frames
    /// are at most `max_px` apart; `max_steps` bounds the cost of a wild flow (pairs that hit
    /// it are counted in the statistics).
    Adaptive { max_px: f32, max_steps: u32 },
    /// The same N for every pair (N − 1 inserted frames), the baseline the paper compares to.
    Fixed { factor: u32 },
}

impl Default for Interpolation {
    fn default() -> Self {
        Self::Adaptive {
            max_px: 1.0,
            max_steps: 256,
        }
    }
}

impl Interpolation {
    /// Steps N for a pair whose largest displacement is `max_displacement` px; the bool says
    /// whether the adaptive cap was hit.
    pub fn steps(&self, max_displacement: f32) -> (u32, bool) {
        match *self {
            Self::Fixed { factor } => (factor.max(1), false),
            Self::Adaptive { max_px, max_steps } => {
                let want = (max_displacement as f64 / max_px as f64).ceil();
                let want = if want.is_finite() {
                    want.max(1.0)
                } else {
                    f64::MAX
                };
                if want > max_steps as f64 {
                    (max_steps.max(1), true)
                } else {
                    (want as u32, false)
                }
            }
        }
    }

    pub(crate) fn check(&self) -> Result<(), String> {
        match *self {
            Self::Fixed { factor: 0 } => Err("fixed factor 0 (at least 1)".into()),
            Self::Adaptive { max_px, .. } if !(max_px > 0.0 && max_px.is_finite()) => {
                Err(format!("adaptive max_px {max_px} (must be > 0)"))
            }
            Self::Adaptive { max_steps: 0, .. } => Err("adaptive max_steps 0 (at least 1)".into()),
            _ => Ok(()),
        }
    }
}

/// The text form, as the CLI takes it and `[simulation] interpolation` records it:
/// `adaptive:PX,max_steps=N` or `fixed:N`.
impl std::fmt::Display for Interpolation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            Self::Adaptive { max_px, max_steps } => {
                write!(f, "adaptive:{max_px},max_steps={max_steps}")
            }
            Self::Fixed { factor } => write!(f, "fixed:{factor}"),
        }
    }
}

/// Parses `adaptive`, `adaptive:PX`, `fixed:N`, each optionally followed by `,max_steps=N`
/// (adaptive only; default 256, px default 1).
impl std::str::FromStr for Interpolation {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = |why: &str| format!("interpolation {s:?}: {why}");
        let mut parts = s.split(',');
        let head = parts.next().unwrap_or_default().trim();
        let mut out = match head.split_once(':') {
            None if head == "adaptive" => Self::default(),
            Some(("adaptive", px)) => Self::Adaptive {
                max_px: px
                    .trim()
                    .parse()
                    .map_err(|_| bad("PX of adaptive:PX is not a number"))?,
                max_steps: 256,
            },
            Some(("fixed", n)) => Self::Fixed {
                factor: n
                    .trim()
                    .parse()
                    .map_err(|_| bad("N of fixed:N is not a whole number"))?,
            },
            _ => return Err(bad("expected adaptive, adaptive:PX or fixed:N")),
        };
        for part in parts {
            match (part.trim().split_once('='), &mut out) {
                (Some(("max_steps", n)), Self::Adaptive { max_steps, .. }) => {
                    *max_steps = n
                        .trim()
                        .parse()
                        .map_err(|_| bad("max_steps is not a whole number"))?;
                }
                _ => return Err(bad(&format!("unknown option {part:?}"))),
            }
        }
        out.check().map_err(|e| bad(&e))?;
        Ok(out)
    }
}

/// One pair's latent grid: `[t0, t1]` in N steps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct PairGrid {
    pub t0: i64,
    pub t1: i64,
    pub steps: u32,
}

impl PairGrid {
    /// Latent frame i's time as a fraction of the pair.
    pub fn fraction(&self, i: u32) -> f64 {
        i as f64 / self.steps as f64
    }

    /// Latent frame i's time rounded to the µs (exact for i = 0 and i = N).
    pub fn latent_time_us(&self, i: u32) -> i64 {
        let span = (self.t1 - self.t0) as i128;
        let n = self.steps as i128;
        // Round half up in integers: no float error however far the times are from 0.
        self.t0 + ((2 * i as i128 * span + n) / (2 * n)) as i64
    }

    /// Position of time `t` on the grid, in steps (0 at t0, N at t1).
    fn pos(&self, t: i64) -> f64 {
        (t - self.t0) as f64 / (self.t1 - self.t0) as f64 * self.steps as f64
    }

    /// Time range where latent i has a non-zero weight within this pair (as µs bounds that
    /// contain it).
    pub fn support(&self, i: u32) -> (i64, i64) {
        let span = (self.t1 - self.t0) as f64;
        let n = self.steps as f64;
        let lo = self.t0 as f64 + (i as f64 - 1.0).max(0.0) / n * span;
        let hi = self.t0 as f64 + (i as f64 + 1.0).min(n) / n * span;
        (lo.floor() as i64, hi.ceil() as i64)
    }

    /// Weight of latent i in the value at instant `t` (which this pair owns: t0 ≤ t ≤ t1).
    pub fn instant_weight(&self, i: u32, t: i64) -> f64 {
        let s = self.pos(t);
        (1.0 - (s - i as f64).abs()).max(0.0)
    }

    /// Weight of latent i in the average over the window `[a, a + len)` (len > 0): the integral
    /// of its hat function over the part of the window inside this pair, divided by `len`.
    pub fn window_weight(&self, i: u32, a: i64, len: i64) -> f64 {
        let lo = a.max(self.t0);
        let hi = (a + len).min(self.t1);
        if hi <= lo {
            return 0.0;
        }
        let (sa, sb) = (self.pos(lo), self.pos(hi));
        let c = i as f64;
        // Rising piece on [c−1, c]: hat = s − (c − 1); falling piece on [c, c+1]: hat = c + 1 − s.
        let rise = {
            let (l, r) = (sa.max(c - 1.0), sb.min(c));
            if r > l {
                let f = |s: f64| 0.5 * (s - (c - 1.0)).powi(2);
                f(r) - f(l)
            } else {
                0.0
            }
        };
        let fall = {
            let (l, r) = (sa.max(c), sb.min(c + 1.0));
            if r > l {
                let f = |s: f64| -0.5 * (c + 1.0 - s).powi(2);
                f(r) - f(l)
            } else {
                0.0
            }
        };
        let step_us = (self.t1 - self.t0) as f64 / self.steps as f64;
        (rise + fall) * step_us / len as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vid2e_rule() {
        let a = Interpolation::default();
        assert_eq!(a.steps(0.0), (1, false));
        assert_eq!(a.steps(1.0), (1, false));
        assert_eq!(a.steps(1.01), (2, false));
        assert_eq!(a.steps(23.2), (24, false));
        assert_eq!(a.steps(f32::INFINITY), (256, true));
        let half = Interpolation::Adaptive {
            max_px: 0.5,
            max_steps: 10,
        };
        assert_eq!(half.steps(2.2), (5, false));
        assert_eq!(half.steps(7.0), (10, true));
        assert_eq!(Interpolation::Fixed { factor: 4 }.steps(100.0), (4, false));
        assert!(Interpolation::Fixed { factor: 0 }.check().is_err());
        assert!(Interpolation::Adaptive {
            max_px: 0.0,
            max_steps: 5
        }
        .check()
        .is_err());
    }

    #[test]
    fn text_form_round_trips() {
        for text in [
            "adaptive:1,max_steps=256",
            "adaptive:0.5,max_steps=64",
            "fixed:8",
        ] {
            let i: Interpolation = text.parse().unwrap();
            assert_eq!(i.to_string(), text);
        }
        assert_eq!(
            "adaptive".parse::<Interpolation>().unwrap(),
            Interpolation::default()
        );
        for bad in [
            "fixed:0",
            "fixed:x",
            "adaptive:-1",
            "linear",
            "fixed:3,max_steps=2",
        ] {
            let e = bad.parse::<Interpolation>().unwrap_err();
            assert!(e.contains(bad), "{e}");
        }
        let g = PairGrid {
            t0: 1000,
            t1: 1007,
            steps: 3,
        };
        let t: Vec<i64> = (0..=3).map(|i| g.latent_time_us(i)).collect();
        assert_eq!(t, vec![1000, 1002, 1005, 1007]);
    }

    #[test]
    fn weights_are_exact_integrals() {
        let g = PairGrid {
            t0: 1000,
            t1: 1600,
            steps: 3,
        }; // latents every 200 µs
           // Instant: 1250 is a quarter of the way from latent 1 to 2.
        assert!((g.instant_weight(1, 1250) - 0.75).abs() < 1e-12);
        assert!((g.instant_weight(2, 1250) - 0.25).abs() < 1e-12);
        assert_eq!(g.instant_weight(0, 1250), 0.0);
        assert_eq!(g.instant_weight(3, 1600), 1.0);
        // A window covering the whole pair: ends get half a step, inner latents a full step.
        let w: Vec<f64> = (0..=3).map(|i| g.window_weight(i, 1000, 600)).collect();
        for (got, want) in w.iter().zip([1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0]) {
            assert!((got - want).abs() < 1e-12, "{w:?}");
        }
        // Any window inside the pair: weights sum to 1, and reproduce the mean of a linear
        // signal f(τ_i) = τ_i exactly (the window's centre time).
        for (a, len) in [(1010, 7), (1100, 450), (1333, 1), (1200, 200)] {
            let ws: Vec<f64> = (0..=3).map(|i| g.window_weight(i, a, len)).collect();
            let sum: f64 = ws.iter().sum();
            assert!((sum - 1.0).abs() < 1e-12, "{a} {len}: {sum}");
            let mean: f64 = ws
                .iter()
                .enumerate()
                .map(|(i, w)| w * (1000.0 + 200.0 * i as f64))
                .sum();
            assert!(
                (mean - (a as f64 + len as f64 / 2.0)).abs() < 1e-9,
                "{a} {len}: {mean}"
            );
        }
        // The part of a window outside the pair is not this pair's: weights sum to the overlap.
        let ws: f64 = (0..=3).map(|i| g.window_weight(i, 1500, 200)).sum();
        assert!((ws - 0.5).abs() < 1e-12);
        assert_eq!(g.support(0), (1000, 1200));
        assert_eq!(g.support(2), (1200, 1600));
    }
}
