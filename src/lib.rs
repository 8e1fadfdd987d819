//! evshutter: event-assisted rolling-shutter correction (EvShutter, CVPR 2023) and tooling for
//! the beamsplitter rigs that record its data.
//!
//! This crate holds the algorithms and pipelines; sensor data types, codecs and devices live in
//! [`evshutter_rig`], calibration in [`evshutter_calibration`], mock devices in
//! [`evshutter_mock`].
//!
//! - [`capture`]: a rig description in, a synchronised sequence out (`evshutter capture`).
//! - [`calibrate`]: event sensor ↔ frame camera calibration of a recorded sequence.
//! - [`inspect`]: what an event file holds (counts, time range, triggers, digests).
//! - [`convert`]: lossless conversion between event formats, verified by digests.
//! - [`bench`]: decode-throughput benchmarks and the synthetic streams they use.
//! - [`recorder`]: recording devices into sequences, replaying and describing them.
//! - [`rigfile`]: the rig description (`rig.toml`) that `evshutter capture` records from.
//! - [`image`]: float images in linear light, transfer functions, image files.
//! - [`timing`]: rolling-shutter row timing on the event clock.
//! - [`flow`]: dense optical flow (coarse-to-fine DIS), warping, occlusion masks.
//! - [`sim`]: the RS-ERGB simulator: exact scene renderer (GS, RS, blur), simulated sequences,
//!   RS from real GS frames by adaptive flow interpolation ([`sim::interpolate`]), and the event
//!   simulator ([`sim::events`]).
//! - [`alignment`]: where event pixels land in the frame (identity or homography).
//! - [`fnf`]: Filter and Flip, the events of the change from the GS image at t_ref to the RS image.
//! - [`representation`]: voxel grids, polarity sums and counts of FnF events.
//! - [`correct`]: model-free RS correction methods (integrate, edi, warp, linear, none).
//! - [`model`]: the EvShutter network in candle (warping and synthesis encoders, fusion decoder
//!   with SE and modulated deformable convolutions), its training and its shipped weights.
//! - [`metrics`]: PSNR and SSIM as scikit-image defines them.
//! - [`evaluate`]: every correction method against a simulated sequence's ground truth.
//! - [`sequence_correction`]: every RS frame of a sequence corrected to GS images
//!   (`evshutter correct SEQ`); [`sequence_setup`]: the frame timing, event model and alignment
//!   a sequence implies, shared with the live preview.
//! - [`synthetic`]: deterministic synthetic event streams for demos, tests and benchmarks.
//! - [`demo`]: `evshutter demo`, a built-in scene simulated, corrected by every method and
//!   shown in one figure.
//! - [`figure`]: plots and figures drawn with plotters in an embedded font.
//!
//! Correcting one RS image to the GS image at t_ref with its events (here a patch that
//! brightened by two contrast steps after t_ref, before its rows were read out: its pixels
//! fired twice in between, and `integrate` takes that change back out):
//!
//! ```
//! use evshutter::alignment::EventToFrame;
//! use evshutter::correct::{Contrast, CorrectionInput, Corrector, Method, Options};
//! use evshutter::image::FloatImage;
//! use evshutter::rig::{EventBuffer, Geometry};
//! use evshutter::timing::RowTiming;
//!
//! let (w, h, c, eps) = (64, 48, 0.2f32, 1e-3f32);
//! // Row 0 read at 10 ms, the last 4.7 ms later; sharp (exposure 0); t_ref: the middle row.
//! let timing = RowTiming::new(h as u32, 10_000, 4_700, 0)?;
//! let t_ref = timing.middle_mid_us();
//! let patch = |x: usize, y: usize| (8..16).contains(&x) && (36..44).contains(&y);
//! let bright = ((0.2 + eps).ln() + 2.0 * c).exp() - eps;
//! let rs = FloatImage::from_fn(w, h, 1, |x, y, px| px[0] = if patch(x, y) { bright } else { 0.2 })?;
//! let mut events = EventBuffer::new();
//! for step in 0..2 {
//!     for y in 36..44 {
//!         for x in 8..16 {
//!             events.push(x, y, t_ref + 200 + 100 * step, true);
//!         }
//!     }
//! }
//! let alignment = EventToFrame::identity(Geometry::new(64, 48), w, h)?;
//! let input = CorrectionInput {
//!     rs: &rs,
//!     timing,
//!     events: events.as_slice(),
//!     t_ref_us: t_ref,
//!     contrast: Contrast::symmetric(c),
//!     log_eps: eps,
//!     alignment: &alignment,
//! };
//! let mut corrector = Corrector::new(Options::default())?;
//! let gs = corrector.correct(Method::Integrate, &input)?;
//! assert!((gs.image.pixel(10, 40)[0] - 0.2).abs() < 0.01);
//! assert!((gs.image.pixel(30, 40)[0] - 0.2).abs() < 1e-6);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
pub mod alignment;
pub mod bench;
pub mod benchmark;
pub mod calibrate;
pub mod capture;
pub mod convert;
pub mod correct;
pub mod cpu_time;
pub mod demo;
pub mod doctor;
pub mod evaluate;
pub mod figure;
pub mod flow;
pub mod fnf;
pub mod image;
pub mod inspect;
pub mod metrics;
pub mod model;
pub mod preview;
pub mod recorder;
pub mod representation;
pub mod rigfile;
pub mod sequence_correction;
pub mod sequence_setup;
pub mod sim;
pub mod synthetic;
pub mod timing;

pub use evshutter_calibration as calibration;
pub use evshutter_mock as mock;
pub use evshutter_rig as rig;
