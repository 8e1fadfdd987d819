//! The preview's live counters: frame rates, per-stage latency (p50/p95 over the last frames),
//! skipped frames, event rate, sync state and tiles skipped. One lock, taken briefly by the
//! assembler, the workers and the server.
use std::collections::VecDeque;
use std::time::{Duration, Instant};

use serde::Serialize;

/// The last `N` samples of one latency, ms.
#[derive(Clone, Debug, Default)]
pub struct Latency {
    samples: VecDeque<f64>,
    count: u64,
}

const LATENCY_WINDOW: usize = 300;

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Percentiles {
    pub p50_ms: Option<f64>,
    pub p95_ms: Option<f64>,
    pub max_ms: Option<f64>,
    pub count: u64,
}

impl Latency {
    pub fn add(&mut self, d: Duration) {
        if self.samples.len() == LATENCY_WINDOW {
            self.samples.pop_front();
        }
        self.samples.push_back(d.as_secs_f64() * 1e3);
        self.count += 1;
    }

    pub fn percentiles(&self) -> Percentiles {
        self.percentiles_from(0)
    }

    /// Samples added so far (also those the window has let go).
    pub fn count(&self) -> u64 {
        self.count
    }

    /// [`Self::percentiles`] over the samples from the `first`-th added on (those the window
    /// still holds): the steady state of a run after its start-up.
    pub fn percentiles_from(&self, first: u64) -> Percentiles {
        let held_from = self.count - self.samples.len() as u64;
        let skip = first.saturating_sub(held_from) as usize;
        let mut v: Vec<f64> = self.samples.iter().skip(skip).copied().collect();
        v.sort_by(f64::total_cmp);
        let at = |q: f64| -> Option<f64> {
            (!v.is_empty()).then(|| v[((v.len() - 1) as f64 * q).round() as usize])
        };
        Percentiles {
            p50_ms: at(0.5),
            p95_ms: at(0.95),
            max_ms: v.last().copied(),
            count: self.count,
        }
    }
}

/// A rate over the last two seconds of host time.
#[derive(Clone, Debug, Default)]
pub struct Rate {
    marks: VecDeque<(Instant, u64)>,
    total: u64,
}

const RATE_WINDOW: Duration = Duration::from_secs(2);

impl Rate {
    pub fn add(&mut self, n: u64) {
        let now = Instant::now();
        self.total += n;
        self.marks.push_back((now, n));
        self.trim(now);
    }

    fn trim(&mut self, now: Instant) {
        while self
            .marks
            .front()
            .is_some_and(|(t, _)| now.duration_since(*t) > RATE_WINDOW)
        {
            self.marks.pop_front();
        }
    }

    /// Per second over the window (0 with fewer than two marks).
    pub fn per_second(&mut self) -> f64 {
        let now = Instant::now();
        self.trim(now);
        let (Some(first), Some(_)) = (self.marks.front(), self.marks.back()) else {
            return 0.0;
        };
        let span = now.duration_since(first.0).as_secs_f64().max(0.25);
        let n: u64 = self.marks.iter().skip(1).map(|m| m.1).sum();
        if self.marks.len() < 2 {
            return 0.0;
        }
        n as f64 / span
    }

    pub fn total(&self) -> u64 {
        self.total
    }
}

/// Trigger sync as the page shows it.
#[derive(Clone, Debug, Default, Serialize)]
pub struct SyncState {
    /// `strobe channel N`, `calibration clock`, `device clock = event clock`, `no frames`.
    pub mode: String,
    /// Strobe edges seen so far.
    pub edges: u64,
    /// Frames whose window both strobe edges measured, in the last sync.
    pub matched: usize,
    /// Frames given a window predicted by the clock model (their edges were lost).
    pub predicted: usize,
    /// Frames in the last sync.
    pub frames: usize,
    pub rms_residual_us: Option<f64>,
    pub max_abs_residual_us: Option<f64>,
    pub offset_us: Option<f64>,
    pub drift_ppm: Option<f64>,
    /// Why sync has no answer yet (too few edges, …).
    pub error: Option<String>,
}

/// Everything counted.
#[derive(Default)]
pub struct Stats {
    pub frames_in: Rate,
    pub frames_out: Rate,
    pub events: Rate,
    /// Frames dropped from the full correction queue (oldest first).
    pub skipped_queue: u64,
    /// Frames without a window the sync could give (dropped).
    pub skipped_unsynced: u64,
    /// Frames shown as they are: no events during them.
    pub no_events: u64,
    /// Frames corrected without all their events: the event stream stalled, or the frame came
    /// so far behind its events that their start had been dropped.
    pub events_incomplete: u64,
    pub correction_errors: u64,
    pub last_error: Option<String>,
    /// Events complete → corrected (queue wait + correction).
    pub to_corrected: Latency,
    /// Corrected → JPEGs ready.
    pub to_encoded: Latency,
    /// Events complete → JPEGs ready.
    pub to_ready: Latency,
    /// JPEGs ready → shown on a page (the page reports each frame it shows).
    pub to_page: Latency,
    /// Events complete → shown on a page.
    pub total_to_page: Latency,
    /// Correction alone, per method.
    pub correct_ms: std::collections::BTreeMap<&'static str, Latency>,
    pub tiles: u64,
    pub tiles_skipped: u64,
    pub last_tiles: (usize, usize),
    pub sync: SyncState,
    /// Copies the tap dropped (the preview fell behind the recording; the recording lost
    /// nothing).
    pub tap_dropped_batches: u64,
    pub tap_dropped_events: u64,
    pub tap_dropped_frames: u64,
    pub sse_clients: u64,
    pub sse_dropped: u64,
    pub last_method: Option<String>,
    pub auto_reason: Option<String>,
    pub started: Option<Instant>,
}

impl Stats {
    pub fn snapshot(&mut self) -> serde_json::Value {
        let uptime = self.started.map_or(0.0, |s| s.elapsed().as_secs_f64());
        let correct: serde_json::Map<String, serde_json::Value> = self
            .correct_ms
            .iter()
            .map(|(k, v)| {
                (
                    k.to_string(),
                    serde_json::to_value(v.percentiles()).unwrap_or_default(),
                )
            })
            .collect();
        serde_json::json!({
            "uptime_s": uptime,
            "frames_in": self.frames_in.total(),
            "frames_out": self.frames_out.total(),
            "input_fps": self.frames_in.per_second(),
            "output_fps": self.frames_out.per_second(),
            "events": self.events.total(),
            "event_rate": self.events.per_second(),
            "skipped": self.skipped_queue + self.skipped_unsynced,
            "skipped_queue": self.skipped_queue,
            "skipped_unsynced": self.skipped_unsynced,
            "no_events": self.no_events,
            "events_incomplete": self.events_incomplete,
            "correction_errors": self.correction_errors,
            "last_error": self.last_error,
            "latency": {
                "complete_to_corrected": self.to_corrected.percentiles(),
                "corrected_to_jpeg": self.to_encoded.percentiles(),
                "complete_to_jpeg": self.to_ready.percentiles(),
                "jpeg_to_page": self.to_page.percentiles(),
                "complete_to_page": self.total_to_page.percentiles(),
            },
            "correct_ms": correct,
            "tiles": self.tiles,
            "tiles_skipped": self.tiles_skipped,
            "last_tiles": { "skipped": self.last_tiles.0, "of": self.last_tiles.1 },
            "sync": self.sync,
            "tap_dropped": {
                "batches": self.tap_dropped_batches,
                "events": self.tap_dropped_events,
                "frames": self.tap_dropped_frames,
            },
            "sse_clients": self.sse_clients,
            "sse_dropped": self.sse_dropped,
            "method": self.last_method,
            "auto": self.auto_reason,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_of_known_samples() {
        let mut l = Latency::default();
        for ms in 1..=100 {
            l.add(Duration::from_millis(ms));
        }
        let p = l.percentiles();
        assert_eq!(p.count, 100);
        assert!((p.p50_ms.unwrap() - 50.0).abs() <= 1.0, "{p:?}");
        assert!((p.p95_ms.unwrap() - 95.0).abs() <= 1.0, "{p:?}");
        assert_eq!(Latency::default().percentiles().p50_ms, None);
    }

    #[test]
    fn percentiles_from_leave_out_the_start() {
        let mut l = Latency::default();
        // A slow start (10 samples of 500 ms), then the window's worth and more of 1..=400 ms:
        // the first samples have left the window, `from` counts from the first ever added.
        for _ in 0..10 {
            l.add(Duration::from_millis(500));
        }
        for ms in 1..=400 {
            l.add(Duration::from_millis(ms));
        }
        let all = l.percentiles();
        assert_eq!(all.count, 410);
        assert_eq!(all.max_ms, Some(400.0));
        // From sample 310 on: 301..=400 ms.
        let late = l.percentiles_from(310);
        assert_eq!(late.max_ms, Some(400.0));
        assert!((late.p50_ms.unwrap() - 350.0).abs() <= 1.0, "{late:?}");
        let mut m = Latency::default();
        for _ in 0..10 {
            m.add(Duration::from_millis(500));
        }
        for _ in 0..20 {
            m.add(Duration::from_millis(20));
        }
        assert_eq!(m.percentiles().max_ms, Some(500.0));
        assert_eq!(m.percentiles_from(10).max_ms, Some(20.0));
        assert_eq!(m.percentiles_from(30).max_ms, None);
    }
}
