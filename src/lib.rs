//! evshutter: event-assisted rolling-shutter correction (EvShutter, CVPR 2023) and tooling for
//! the beamsplitter rigs that record its data.
//!
//! This crate holds the algorithms and pipelines; sensor data types, codecs and devices live in
//! [`evshutter_rig`], calibration in [`evshutter_calibration`], mock devices in
//! [`evshutter_mock`].
//!
//! The crate is layered; each layer may use the ones above it in this list, never one below:
//!
//! 1. Foundation, used everywhere: [`image`] (float images in linear light, transfer
//!    functions, image files), [`timing`] (rolling-shutter row timing on the event clock),
//!    [`synthetic`] (deterministic synthetic event streams), [`cpu_time`] (CPU-time clocks for
//!    benchmarks on shared machines), [`file_io`] (the error of an operation on a named
//!    file), [`figure`] (plots and figures drawn with plotters in an embedded font).
//! 2. [`sim`]: the RS-ERGB simulator — exact scene renderer (GS, RS, blur), simulated
//!    sequences, RS from real GS frames by adaptive flow interpolation, the event simulator
//!    and dense optical flow.
//! 3. [`correct`]: the correction — alignment, Filter and Flip, event representations, the
//!    model-free methods, metrics and the EvShutter network (which trains on [`sim`] scenes).
//! 4. [`acquire`]: rigs and recordings — rig files, recorder, capture, doctor, calibration,
//!    event-file tools, sequence correction and the live preview.
//! 5. [`bench`]: every `evshutter bench*` measurement, and [`demo`]: `evshutter demo`, a
//!    built-in scene simulated, corrected by every method and shown in one figure.
//!
//! The binary's `cli` module parses arguments, calls one function of these layers and prints.
//! The types most programs need are re-exported here: [`Corrector`], [`Method`], [`Options`],
//! [`CorrectionInput`], [`FloatImage`], [`RowTiming`], [`EventToFrame`].
//!
//! Correcting one RS image to the GS image at t_ref with its events (here a patch that
//! brightened by two contrast steps after t_ref, before its rows were read out: its pixels
//! fired twice in between, and `integrate` takes that change back out):
//!
//! ```
//! use evshutter::correct::Contrast;
//! use evshutter::rig::{EventBuffer, Geometry};
//! use evshutter::{CorrectionInput, Corrector, EventToFrame, FloatImage, Method, Options, RowTiming};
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
// Foundation.
pub mod cpu_time;
pub mod figure;
pub mod file_io;
pub mod image;
pub mod synthetic;
pub mod timing;

// Layers, bottom up.
pub mod acquire;
pub mod bench;
pub mod correct;
pub mod demo;
pub mod sim;

pub use correct::alignment::EventToFrame;
pub use correct::{Correction, CorrectionInput, Corrector, Method, Options};
pub use image::FloatImage;
pub use timing::RowTiming;

pub use evshutter_calibration as calibration;
pub use evshutter_mock as mock;
pub use evshutter_rig as rig;
