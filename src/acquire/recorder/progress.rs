//! The live display of a recording or replay: rates, queue depths and drops on one indicatif
//! line (hidden when stderr is not a terminal), and the same numbers logged with tracing every
//! few seconds so a log shows how a long recording went.
use std::sync::Arc;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use super::counters::{CounterSnapshot, QueueStats};

const LOG_EVERY: Duration = Duration::from_secs(5);

pub struct Progress {
    bar: Option<ProgressBar>,
    start: Instant,
    last: (Instant, CounterSnapshot),
    last_log: Instant,
}

impl Progress {
    /// `enabled = false` shows and logs nothing (tests, benchmarks).
    pub fn new(enabled: bool, what: &str) -> Self {
        let bar = enabled.then(|| {
            let bar = ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr());
            bar.set_style(
                ProgressStyle::with_template("{spinner} {prefix} {elapsed} {msg}")
                    .unwrap_or_else(|_| ProgressStyle::default_spinner()),
            );
            bar.set_prefix(what.to_string());
            bar
        });
        let now = Instant::now();
        Self {
            bar,
            start: now,
            last: (now, CounterSnapshot::default()),
            last_log: now,
        }
    }

    /// Shows the counters; rates are over the time since the previous call.
    pub fn update(&mut self, c: CounterSnapshot, queues: &[Arc<QueueStats>]) {
        let Some(bar) = &self.bar else {
            return;
        };
        let now = Instant::now();
        let dt = now.duration_since(self.last.0).as_secs_f64().max(1e-3);
        let p = self.last.1;
        let ev_rate = (c.events_decoded - p.events_decoded) as f64 / dt;
        let fr_rate = (c.frames_received - p.frames_received) as f64 / dt;
        let mb_rate = (c.raw_bytes_written.saturating_sub(p.raw_bytes_written)) as f64 / dt / 1e6;
        let depths: Vec<String> = queues
            .iter()
            .map(|q| {
                let s = q.snapshot();
                format!("{} {}/{}", s.name, s.depth, s.capacity)
            })
            .collect();
        let msg = format!(
            "{:.2} Mev/s {:.1} fps {:.1} MB/s | events {} frames {} | drops {} pkt {} frames | {}",
            ev_rate * 1e-6,
            fr_rate,
            mb_rate,
            c.events_written,
            c.frames_written,
            c.packets_lost,
            c.frames_lost,
            depths.join(" ")
        );
        bar.set_message(msg.clone());
        bar.tick();
        if now.duration_since(self.last_log) >= LOG_EVERY {
            tracing::info!(
                "{:.0} s: {msg}",
                now.duration_since(self.start).as_secs_f64()
            );
            self.last_log = now;
        }
        self.last = (now, c);
    }

    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}
