//! Replay pacing: deliver data when its recorded time comes (scaled by a speed factor), or at
//! once. Both cameras of a mock rig share one clock, so their streams keep their recorded
//! relative timing.
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// How fast a replay runs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Pacing {
    /// Each item is delivered no earlier than its recorded time since the start of the replay,
    /// divided by `speed` (1.0 = real time, 2.0 = twice as fast).
    RealTime { speed: f64 },
    /// Everything is delivered as soon as it is asked for.
    AsFastAsPossible,
}

impl Pacing {
    pub fn real_time() -> Self {
        Self::RealTime { speed: 1.0 }
    }

    pub(crate) fn check(&self) -> Result<(), String> {
        match *self {
            Self::RealTime { speed } if !(speed.is_finite() && speed > 0.0) => {
                Err(format!("speed = {speed}: must be a positive number"))
            }
            _ => Ok(()),
        }
    }
}

/// The shared replay clock: starts when the first camera starts.
#[derive(Debug)]
pub struct ReplayClock {
    pacing: Pacing,
    start: OnceLock<Instant>,
}

impl ReplayClock {
    pub fn new(pacing: Pacing) -> Self {
        Self {
            pacing,
            start: OnceLock::new(),
        }
    }

    pub fn pacing(&self) -> Pacing {
        self.pacing
    }

    pub fn is_real_time(&self) -> bool {
        matches!(self.pacing, Pacing::RealTime { .. })
    }

    /// Starts the clock (later calls keep the first start).
    pub fn start(&self) {
        self.start.get_or_init(Instant::now);
    }

    /// Waits until the item recorded `due_ns` after the replay's origin is due. Returns `false`
    /// if it is not due within `timeout` (having waited `timeout`).
    pub fn wait_until(&self, due_ns: u64, timeout: Duration) -> bool {
        let Pacing::RealTime { speed } = self.pacing else {
            return true;
        };
        let start = *self.start.get_or_init(Instant::now);
        let due = start + Duration::from_secs_f64(due_ns as f64 * 1e-9 / speed);
        let now = Instant::now();
        if due <= now {
            return true;
        }
        let wait = due - now;
        if wait > timeout {
            std::thread::sleep(timeout);
            return false;
        }
        std::thread::sleep(wait);
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paces_and_times_out() {
        let c = ReplayClock::new(Pacing::RealTime { speed: 10.0 });
        c.start();
        let t = Instant::now();
        assert!(
            c.wait_until(200_000_000, Duration::from_secs(1)),
            "200 ms at 10x = 20 ms"
        );
        let waited = t.elapsed();
        assert!(waited >= Duration::from_millis(15), "{waited:?}");
        assert!(!c.wait_until(10_000_000_000, Duration::from_millis(5)));
        let fast = ReplayClock::new(Pacing::AsFastAsPossible);
        assert!(fast.wait_until(u64::MAX, Duration::ZERO));
        assert!(Pacing::RealTime { speed: 0.0 }.check().is_err());
        assert!(Pacing::RealTime { speed: f64::NAN }.check().is_err());
    }
}
