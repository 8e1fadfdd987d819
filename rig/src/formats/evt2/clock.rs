use super::{LOOP_THRESHOLD_US, MAX_TIMESTAMP_US, TIME_LOOP_US};
use crate::formats::common::{DecodeStats, TimePolicy};

/// The EVT 2.0 / 2.1 time state: TIME_HIGH gives bits 33..6, each event its own bits 5..0.
#[derive(Debug, Clone)]
pub(crate) struct Evt2Clock {
    policy: TimePolicy,
    pub started: bool,
    /// Last TIME_HIGH in µs within the current period.
    high_us: i64,
    /// Sum of the unrolled periods.
    shift_us: i64,
    t_max: i64,
}

impl Evt2Clock {
    pub fn new(policy: TimePolicy) -> Self {
        Self {
            policy,
            started: false,
            high_us: 0,
            shift_us: 0,
            t_max: i64::MIN,
        }
    }

    /// Starts the unrolled time at `shift_us` (a stream's time base) instead of 0.
    pub fn set_shift(&mut self, shift_us: i64) {
        self.shift_us = shift_us;
    }

    #[inline]
    pub fn time_high(&mut self, th28: u32, stats: &mut DecodeStats) {
        let new = (th28 as i64) << 6;
        stats.time_high_words += 1;
        if self.started
            && new < self.high_us
            && self.high_us - new >= MAX_TIMESTAMP_US - LOOP_THRESHOLD_US
        {
            self.shift_us += TIME_LOOP_US;
            stats.time_wraps += 1;
        }
        self.high_us = new;
        self.started = true;
    }

    /// Time of an event carrying `ts6`, after the [`TimePolicy`].
    #[inline(always)]
    pub fn event_time(&mut self, ts6: u32, stats: &mut DecodeStats) -> i64 {
        let raw = self.shift_us + self.high_us + ts6 as i64;
        if raw >= self.t_max {
            self.t_max = raw;
            return raw;
        }
        stats.time_regressions += 1;
        stats.max_time_regression_us = stats.max_time_regression_us.max(self.t_max - raw);
        match self.policy {
            TimePolicy::Monotonic => self.t_max,
            TimePolicy::Raw => raw,
        }
    }
}
