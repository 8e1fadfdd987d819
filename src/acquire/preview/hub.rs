//! What the pipeline and the server share: the settings, the counters, the last few frames'
//! JPEGs, and a broadcast of page updates (each SSE client has its own bounded receiver; one
//! that falls behind is dropped, the others go on).
use std::collections::VecDeque;
use std::sync::atomic::{AtomicU32, AtomicU64, Ordering::Relaxed};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Instant;

use serde::Serialize;
use tokio::sync::broadcast;

use super::render::Rgb8;
use super::settings::{ParamError, Settings};
use super::stats::Stats;

/// Frames kept for the page to fetch (it fetches the newest it was told of).
const KEEP: usize = 8;
/// Page updates buffered per SSE client before it counts as not reading.
pub const CLIENT_BUFFER: usize = 64;

/// The panels of one frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Panel {
    Rs,
    Corrected,
    Events,
}

impl Panel {
    /// The panel of a frame's image route (`/frame/{seq}/{file}`).
    pub fn parse(file: &str) -> Result<Self, ParamError> {
        match file {
            "rs.jpg" => Ok(Self::Rs),
            "corrected.jpg" => Ok(Self::Corrected),
            "events.jpg" => Ok(Self::Events),
            other => Err(ParamError::UnknownPanel {
                value: other.to_string(),
            }),
        }
    }
}

/// A frame ready for the page.
pub struct Published {
    pub seq: u64,
    pub info: serde_json::Value,
    /// JPEGs of the RS frame (None for events-only sources), the corrected image (or the GS
    /// overlay), the event image.
    pub jpeg: [Option<Vec<u8>>; 3],
    /// The corrected (or overlay) panel before JPEG, for the lossless endpoint.
    pub second: Option<Arc<Rgb8>>,
    pub complete_at: Instant,
    pub ready_at: Instant,
}

pub struct Hub {
    pub stats: Mutex<Stats>,
    pub settings: Mutex<Settings>,
    /// Rows of the frames (t_ref is checked against it).
    pub height: AtomicU32,
    /// Median input frame interval, µs (0: unknown) — auto's budget.
    pub frame_interval_us: AtomicU64,
    pub workers: usize,
    frames: Mutex<VecDeque<Arc<Published>>>,
    pub ended: Mutex<Option<String>>,
    pub updates: broadcast::Sender<Arc<str>>,
    /// What is previewed (source, sizes, mode), for the page's header.
    pub about: serde_json::Value,
}

pub fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl Hub {
    pub fn new(settings: Settings, height: u32, workers: usize, about: serde_json::Value) -> Self {
        let stats = Stats {
            started: Some(Instant::now()),
            ..Stats::default()
        };
        Self {
            stats: Mutex::new(stats),
            settings: Mutex::new(settings),
            height: AtomicU32::new(height),
            frame_interval_us: AtomicU64::new(0),
            workers,
            frames: Mutex::new(VecDeque::new()),
            ended: Mutex::new(None),
            updates: broadcast::channel(CLIENT_BUFFER).0,
            about,
        }
    }

    pub fn settings(&self) -> Settings {
        *lock(&self.settings)
    }

    pub fn publish(&self, p: Published) {
        let msg = serde_json::json!({ "type": "frame", "seq": p.seq, "frame": p.info });
        {
            let mut f = lock(&self.frames);
            if f.len() == KEEP {
                f.pop_front();
            }
            f.push_back(Arc::new(p));
        }
        self.send(&msg);
    }

    pub fn frame(&self, seq: u64) -> Option<Arc<Published>> {
        lock(&self.frames).iter().find(|p| p.seq == seq).cloned()
    }

    /// The newest frame with a second (corrected or overlay) panel.
    pub fn latest(&self) -> Option<Arc<Published>> {
        lock(&self.frames)
            .iter()
            .filter(|p| p.second.is_some())
            .max_by_key(|p| p.seq)
            .cloned()
    }

    /// A page showed frame `seq`.
    pub fn shown(&self, seq: u64) -> bool {
        let Some(p) = self.frame(seq) else {
            return false;
        };
        let mut s = lock(&self.stats);
        s.to_page.add(p.ready_at.elapsed());
        s.total_to_page.add(p.complete_at.elapsed());
        true
    }

    pub fn end(&self, why: String) {
        *lock(&self.ended) = Some(why.clone());
        self.send(&serde_json::json!({ "type": "end", "why": why }));
    }

    pub fn stats_json(&self) -> serde_json::Value {
        let mut v = lock(&self.stats).snapshot();
        let h = self.height.load(Relaxed);
        v["settings"] = serde_json::to_value(self.settings().to_json(h)).unwrap_or_default();
        v["ended"] = serde_json::to_value(lock(&self.ended).clone()).unwrap_or_default();
        v["queue_depth"] = serde_json::Value::Null;
        v
    }

    pub fn send(&self, msg: &serde_json::Value) {
        // No receivers is fine (no page open).
        let _ = self.updates.send(Arc::from(msg.to_string()));
    }
}
