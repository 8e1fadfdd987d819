use std::collections::BTreeMap;

use super::{DigestHex, EventSlice, FieldDigests, TriggerEvent};

/// Running facts about an event stream: counts, time range, Σt, trigger edges and digests.
///
/// Fed chunk by chunk while a file streams, so `inspect` and `convert` never hold a whole
/// recording in memory.
#[derive(Clone, Default)]
pub struct StreamSummary {
    pub events: u64,
    pub on: u64,
    pub off: u64,
    pub t_first_us: Option<i64>,
    pub t_last_us: Option<i64>,
    /// Σ t over CD events (i128: 10⁹ events at 2⁴⁰ µs do not fit in i64).
    pub sum_t_us: i128,
    pub triggers: TriggerSummary,
    digests: FieldDigests,
}

/// Trigger edges by channel and direction.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct TriggerSummary {
    pub count: u64,
    pub rising: u64,
    pub falling: u64,
    pub sum_t_us: i128,
    /// channel → (rising, falling)
    pub channels: BTreeMap<u8, (u64, u64)>,
    pub t_first_us: Option<i64>,
    pub t_last_us: Option<i64>,
}

impl StreamSummary {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn add_events(&mut self, events: EventSlice<'_>) {
        if events.is_empty() {
            return;
        }
        self.events += events.len() as u64;
        let on = events.on.iter().filter(|&&p| p).count() as u64;
        self.on += on;
        self.off += events.len() as u64 - on;
        self.t_first_us.get_or_insert(events.t[0]);
        self.t_last_us = Some(*events.t.last().unwrap_or(&events.t[0]));
        self.sum_t_us += events.t.iter().map(|&t| t as i128).sum::<i128>();
        self.digests.update(events);
    }

    pub fn add_triggers(&mut self, triggers: &[TriggerEvent]) {
        let s = &mut self.triggers;
        for trig in triggers {
            s.count += 1;
            s.sum_t_us += trig.t as i128;
            let entry = s.channels.entry(trig.channel).or_default();
            if trig.rising {
                s.rising += 1;
                entry.0 += 1;
            } else {
                s.falling += 1;
                entry.1 += 1;
            }
            s.t_first_us.get_or_insert(trig.t);
            s.t_last_us = Some(trig.t);
        }
    }

    /// CD event rate over the stream's time span, in events per second.
    pub fn event_rate_hz(&self) -> Option<f64> {
        let span = self.t_last_us? - self.t_first_us?;
        (span > 0).then(|| self.events as f64 / (span as f64 * 1e-6))
    }

    pub fn digests(&self) -> DigestHex {
        self.digests.clone().finish()
    }
}
