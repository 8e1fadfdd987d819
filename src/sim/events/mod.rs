//! ESIM-style event camera simulation from luminance frames.
//!
//! Each pixel keeps a reference level of log intensity `ln(I + eps)`; between two frames its
//! log intensity is interpolated linearly in time, and each crossing of the reference ± a
//! threshold emits an event at the exact crossing time (rounded to 1 µs) and moves the
//! reference to the crossing (ESIM; /work/shared/reference/method.md §5). On top of that:
//! separate ON/OFF thresholds with per-pixel Gaussian mismatch, a refractory period, and
//! v2e-like shot noise and leak, all deterministic from one seed.
//!
//! - [`config`]: [`EventSimConfig`] with the `clean` and `noisy` presets, [`GEN4_GEOMETRY`].
//! - [`simulator`]: [`EventSimulator`], frame by frame.
//! - [`adaptive`]: [`simulate_adaptive`], which picks the frame times itself so linear
//!   interpolation holds under fast motion; [`simulate_adaptive_sensors`] feeds each rendered
//!   sample to several sensors (one render, each sensor's own events).
//! - [`resample`]: an event sensor with its own resolution, seeing the RGB camera's image
//!   through a homography (a misaligned beamsplitter).
//! - [`output`]: writing the events as EVT 3.0 `.raw`.
//! - [`bench`](mod@bench): the procedural moving texture and throughput measurement behind
//!   `evshutter bench-events`.
pub mod adaptive;
pub mod config;
mod error;
mod log;
pub mod output;
mod pixel;
mod random;
pub mod resample;
pub mod simulator;

pub use adaptive::{simulate_adaptive, simulate_adaptive_sensors, AdaptiveConfig, AdaptiveStats};
pub use config::{EventSimConfig, GEN4_GEOMETRY, MIN_THRESHOLD};
pub use error::EventSimError;
pub use log::log_intensity;
pub use output::write_evt3;
pub use resample::{centred_homography, resample_to_event_sensor};
pub use simulator::EventSimulator;
