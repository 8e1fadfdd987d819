//! The correction layer: from one RS image and the events recorded during it, the
//! global-shutter image at a reference time t_ref. It depends on the foundation
//! ([`crate::image`], [`crate::timing`]) and on [`crate::sim`] only where the network
//! ([`model`]) trains on simulated scenes; nothing here records, opens devices or benchmarks.
//!
//! - [`alignment`]: where event pixels land in the frame (identity or homography);
//! - [`fnf`]: Filter and Flip, the events of the change from the GS image at t_ref to the RS
//!   image;
//! - [`representation`]: voxel grids, polarity sums and counts of FnF events;
//! - the model-free methods (this module's own files, below);
//! - [`model`]: the EvShutter network in candle, its training and its shipped weights;
//! - [`metrics`]: PSNR and SSIM as scikit-image defines them;
//! - [`analytic_scene`]: closed-form scenes with exact ground truth for tests and
//!   `bench-correct`.
//!
//! Methods ([`Method`], selectable by name; `docs/correction.md` explains each choice):
//! - `none`: the RS input (the floor every method must beat);
//! - `integrate`: per-pixel brightness integration of the FnF events;
//! - `edi`: event double integral per row — deblurs a blurry RS image and corrects it in one
//!   photometric step;
//! - `warp`: backward warping by per-tile motion estimated from FnF events, quadratic in time;
//! - `linear`: the same warping with one constant velocity per tile over the readout, the
//!   paper's constant-velocity baseline.
//!
//! All take a [`CorrectionInput`] (linear-light RS image, row timing, events, t_ref, contrast
//! thresholds, log ε, alignment) and return a [`Correction`] (image + [`CorrectionStats`]).
//! Work is skipped where the scene needs none (tiles without events pass through untouched,
//! deblurring runs only where events fall inside exposures); [`Options::skip`] turns that off
//! to measure it, with identical output. [`Options::denoise`] filters isolated (noise) events
//! first ([`denoise`]; by default for `integrate` and `edi` only). A [`Corrector`] keeps its buffers between frames, and
//! [`Corrector::sweep`] corrects one RS image to several t_ref (GS video) sharing the work.
mod accumulate;
pub mod alignment;
pub mod analytic_scene;
mod contrast;
pub mod denoise;
mod edi;
mod error;
pub mod fnf;
mod guard;
mod input;
mod integrate;
pub mod metrics;
pub mod model;
mod motion;
mod photometric;
pub mod representation;
mod shrink;
mod stats;
mod tiles;
mod trust;
mod warp;

use std::fmt;
use std::str::FromStr;
use std::sync::Arc;

use serde::Serialize;

pub use contrast::{estimate_contrast, ContrastEstimate};
pub use denoise::{Denoise, DenoiseStats};
pub use error::CorrectError;
pub use input::{frame_transfer, Contrast, CorrectionInput, EventModel};
pub use motion::Trajectory;
pub use stats::{CorrectionStats, DeblurStats, MotionStats};

use crate::correct::fnf::{FnfError, RowClock};
use crate::correct::model::NetCorrector;
use crate::image::FloatImage;
use accumulate::Workspace;
use evshutter_rig::events::EventBuffer;
use tiles::Tiling;

/// A correction method, by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    None,
    Integrate,
    Edi,
    Warp,
    Linear,
    /// The EvShutter network ([`crate::correct::model`]), built-in weights unless
    /// [`Corrector::set_network`] gave others.
    Net,
}

impl Method {
    pub const ALL: [Method; 6] = [
        Method::None,
        Method::Integrate,
        Method::Edi,
        Method::Warp,
        Method::Linear,
        Method::Net,
    ];

    /// The model-free methods (every method but the network).
    pub const MODEL_FREE: [Method; 5] = [
        Method::None,
        Method::Integrate,
        Method::Edi,
        Method::Warp,
        Method::Linear,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Method::None => "none",
            Method::Integrate => "integrate",
            Method::Edi => "edi",
            Method::Warp => "warp",
            Method::Linear => "linear",
            Method::Net => "net",
        }
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Method {
    type Err = CorrectError;
    fn from_str(s: &str) -> Result<Self, CorrectError> {
        Method::ALL
            .into_iter()
            .find(|m| m.name().eq_ignore_ascii_case(s.trim()))
            .ok_or_else(|| CorrectError::UnknownMethod(s.to_string()))
    }
}

/// How the warping methods estimate each tile's motion (the details and their measurements:
/// `motion::Plan::of`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Search {
    /// The search before issue 15: two coarse candidates on a 13×13 grid, ±2 steps per
    /// coarse-to-fine level and a pattern search at the fine levels. Kept to measure against.
    Exhaustive,
    /// One coarse candidate on a 7×7 grid, ±1 step per level and (`warp`) a gradient ascent
    /// at the fine levels.
    #[default]
    Fast,
}

impl Search {
    pub fn name(self) -> &'static str {
        match self {
            Search::Exhaustive => "exhaustive",
            Search::Fast => "fast",
        }
    }
}

/// Settings of the warping methods.
#[derive(Clone, Debug, PartialEq)]
pub struct MotionOptions {
    /// Largest displacement searched between t_ref and any row time, px.
    pub max_displacement_px: f32,
    /// Fewer events than this in a tile: no estimate, the tile passes through.
    pub min_events: usize,
    /// How motion is estimated: tile size, time window, events per tile and search budgets
    /// (`motion::Plan`).
    pub search: Search,
}

impl Default for MotionOptions {
    fn default() -> Self {
        Self {
            max_displacement_px: 24.0,
            min_events: 32,
            search: Search::default(),
        }
    }
}

/// Settings common to all methods.
#[derive(Clone, Debug, PartialEq)]
pub struct Options {
    /// Skip tiles (and deblurring) where nothing changes; off only to measure what it saves.
    pub skip: bool,
    /// Tile size, px: the unit of skipping and of motion estimation.
    pub tile: usize,
    pub motion: MotionOptions,
    /// Event denoising before every method but `none` ([`denoise`]).
    pub denoise: Denoise,
    /// `integrate`/`edi`: a tile with fewer events than this keeps the RS image and is
    /// counted in [`CorrectionStats::tiles_weak_evidence`] (default
    /// [`integrate::MIN_TILE_EVENTS`]; 0 or 1 acts on every event).
    pub min_tile_events: u32,
    /// `integrate`/`edi`: one-event pixels apply the expected change given their tile's
    /// events instead of a whole threshold ([`shrink`]); off applies exactly C per event.
    pub shrink_single_events: bool,
    /// Weights for [`Method::Net`] (default: the built-in ones), loaded on first use.
    pub net_weights: Option<std::path::PathBuf>,
    /// `warp`/`linear` in a [`Corrector`] start each tile's search from the previous frame's
    /// trajectory of that tile (a live preview: motion changes little from frame to frame).
    /// Off by default, so that a frame's result does not depend on the frames before it.
    pub warm_start: bool,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            skip: true,
            tile: 32,
            motion: MotionOptions::default(),
            denoise: Denoise::DEFAULT,
            min_tile_events: integrate::MIN_TILE_EVENTS,
            shrink_single_events: true,
            net_weights: None,
            warm_start: false,
        }
    }
}

impl Options {
    pub fn check(&self) -> Result<(), CorrectError> {
        if self.tile == 0 || self.tile > 4096 {
            return Err(CorrectError::BadOption {
                name: "tile",
                value: self.tile.to_string(),
                why: "must be 1..=4096 pixels",
            });
        }
        let r = self.motion.max_displacement_px;
        if !(r > 0.0 && r <= 512.0) {
            return Err(CorrectError::BadOption {
                name: "max_displacement_px",
                value: r.to_string(),
                why: "must be in (0, 512]",
            });
        }
        Ok(())
    }
}

/// A corrected image and what it took.
#[derive(Clone, Debug, PartialEq)]
pub struct Correction {
    /// Linear light, same size and channels as the input.
    pub image: FloatImage,
    pub stats: CorrectionStats,
}

/// Corrects frames one after another, reusing its buffers.
#[derive(Default)]
pub struct Corrector {
    options: Options,
    workspace: Workspace,
    /// The network for [`Method::Net`]: set, or the built-in weights on first use.
    network: Option<Arc<NetCorrector>>,
    /// The last warping correction's per-tile trajectories ([`Options::warm_start`]).
    warm: Option<warp::Warm>,
}

impl fmt::Debug for Corrector {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Corrector")
            .field("options", &self.options)
            .field(
                "network",
                &self.network.as_ref().map(|n| n.loaded().source.clone()),
            )
            .finish_non_exhaustive()
    }
}

impl Corrector {
    pub fn new(options: Options) -> Result<Self, CorrectError> {
        options.check()?;
        Ok(Self {
            options,
            workspace: Workspace::default(),
            network: None,
            warm: None,
        })
    }

    /// Uses `network` for [`Method::Net`] instead of the built-in weights.
    pub fn set_network(&mut self, network: Arc<NetCorrector>) {
        self.network = Some(network);
    }

    /// The network [`Method::Net`] uses (loading [`Options::net_weights`] or the built-in
    /// weights on first call).
    pub fn network(&mut self) -> Result<Arc<NetCorrector>, CorrectError> {
        if self.network.is_none() {
            self.network = Some(match &self.options.net_weights {
                Some(path) => Arc::new(NetCorrector::new(
                    crate::correct::model::weights::load_file(path)?,
                )),
                None => NetCorrector::builtin()?,
            });
        }
        Ok(self.network.clone().expect("set above"))
    }

    pub fn options(&self) -> &Options {
        &self.options
    }

    /// Forgets the previous frame's motion ([`Options::warm_start`]): the next warping
    /// correction searches every tile cold, as the first of a stream does.
    pub fn forget_motion(&mut self) {
        self.warm = None;
    }

    /// Corrects `input.rs` to the GS image at `input.t_ref_us`.
    pub fn correct(
        &mut self,
        method: Method,
        input: &CorrectionInput<'_>,
    ) -> Result<Correction, CorrectError> {
        if method == Method::None {
            return none(input, input.checked_copy()?);
        }
        if method == Method::Net {
            return self.correct_net(input);
        }
        // Copying the image and checking the events are independent full passes.
        let (image, frame) = rayon::join(|| input.checked_copy(), || input.frame());
        let (image, frame) = (image?, frame?);
        let denoised = self.denoise(method, input);
        let clean;
        let (input, frame) = match &denoised {
            None => (input, frame),
            Some((events, stats)) => {
                clean = CorrectionInput {
                    events: events.as_slice(),
                    ..*input
                };
                match clean.frame() {
                    Ok(f) => (&clean, f),
                    // The original events validated, so only emptiness fails here: every
                    // event was isolated noise, and there is nothing to correct.
                    Err(_) => return denoised_away(method, input, image, *stats),
                }
            }
        };
        let o = &self.options;
        let mut c = match method {
            Method::None | Method::Net => unreachable!("handled above"),
            Method::Integrate | Method::Edi => {
                integrate::correct(&mut self.workspace, input, &frame, o, image, method)
            }
            Method::Warp | Method::Linear => {
                let warm = if o.warm_start {
                    self.warm.as_ref()
                } else {
                    None
                };
                let (c, tiles) = warp::correct(
                    &mut self.workspace,
                    input,
                    &frame,
                    o,
                    method,
                    image,
                    true,
                    warm,
                );
                if o.warm_start {
                    self.warm = Some(tiles);
                }
                c
            }
        };
        c.stats.denoise = denoised.map(|d| d.1);
        Ok(c)
    }

    /// The network's correction, with each tile checked against what the events say
    /// ([`guard`]): the network cannot tell when it is wrong, so a tile it moved away from the
    /// events' evidence keeps the RS image.
    fn correct_net(&mut self, input: &CorrectionInput<'_>) -> Result<Correction, CorrectError> {
        // The network reads the raw stream: its training data had noise in it.
        let tile = self.options.skip.then_some(self.options.tile);
        let mut c = self.network()?.correct_tiles(input, tile)?;
        if c.stats.pixels_changed == 0 {
            return Ok(c);
        }
        let reference = self.correct(Method::Integrate, input)?;
        let (w, h, _) = input.rs.dims();
        let report = guard::revert_untrusted_tiles(
            &mut c.image,
            input.rs,
            &reference.image,
            &Tiling::new(w, h, self.options.tile),
            input.log_eps,
        );
        if let Some(net) = c.stats.net.as_mut() {
            net.tiles_reverted = report.reverted;
        }
        Ok(c)
    }

    /// The frame's events after [`Options::denoise`] (`None` when it is off): those of the
    /// frame's exposure span, and the window on either side as support.
    fn denoise(
        &self,
        method: Method,
        input: &CorrectionInput<'_>,
    ) -> Option<(EventBuffer, DenoiseStats)> {
        let Denoise::Baf { dt_us } = self.options.denoise.for_method(method) else {
            return None;
        };
        let (lo, hi) = RowClock::new(&input.timing).exposure_span();
        let events = input
            .events
            .time_range(lo.saturating_sub(dt_us), hi.saturating_add(dt_us + 1));
        Some(denoise::background_activity(
            events,
            input.alignment.event_geometry(),
            dt_us,
        ))
    }

    /// Corrects one RS image to each of `t_refs_us` (in that order; `input.t_ref_us` is not
    /// used), keeping every image: for a few t_refs. A video of many goes through
    /// [`Corrector::sweep_each`], which holds one image at a time.
    pub fn sweep(
        &mut self,
        method: Method,
        input: &CorrectionInput<'_>,
        t_refs_us: &[i64],
    ) -> Result<Vec<Correction>, CorrectError> {
        let mut out: Vec<Option<Correction>> = vec![None; t_refs_us.len()];
        self.sweep_each(
            method,
            input,
            t_refs_us,
            |i, c| -> Result<(), CorrectError> {
                out[i] = Some(c);
                Ok(())
            },
        )?;
        Ok(out
            .into_iter()
            .map(|c| c.expect("every t_ref rendered"))
            .collect())
    }

    /// Corrects one RS image to each of `t_refs_us` (in that order; `input.t_ref_us` is not
    /// used). `integrate` and `edi` share one pass over the frame's events and then move t_ref
    /// forward incrementally, reading only the events between consecutive t_refs; the images
    /// are bit-identical to separate corrections. The warping methods estimate motion per t_ref.
    pub fn sweep_each<E: From<CorrectError>>(
        &mut self,
        method: Method,
        input: &CorrectionInput<'_>,
        t_refs_us: &[i64],
        mut emit: impl FnMut(usize, Correction) -> Result<(), E>,
    ) -> Result<(), E> {
        let Some(&first) = t_refs_us.first() else {
            return Ok(());
        };
        if !matches!(method, Method::Integrate | Method::Edi) {
            for (i, &t_ref_us) in t_refs_us.iter().enumerate() {
                let c = self.correct(method, &CorrectionInput { t_ref_us, ..*input })?;
                emit(i, c)?;
            }
            return Ok(());
        }
        let image = input.checked_copy()?;
        let frame = CorrectionInput {
            t_ref_us: first,
            ..*input
        }
        .frame()?;
        let denoised = self.denoise(method, input);
        let clean;
        let (input, frame) = match &denoised {
            None => (input, frame),
            Some((events, stats)) => {
                clean = CorrectionInput {
                    events: events.as_slice(),
                    t_ref_us: first,
                    ..*input
                };
                match clean.frame() {
                    Ok(f) => (&clean, f),
                    Err(_) => {
                        for &t in t_refs_us {
                            frame.check_t_ref(t).map_err(CorrectError::from)?;
                        }
                        for (i, &t_ref_us) in t_refs_us.iter().enumerate() {
                            let one = CorrectionInput { t_ref_us, ..*input };
                            emit(i, denoised_away(method, &one, image.clone(), *stats)?)?;
                        }
                        return Ok(());
                    }
                }
            }
        };
        for &t in t_refs_us {
            frame.check_t_ref(t).map_err(CorrectError::from)?;
        }
        let mut order: Vec<usize> = (0..t_refs_us.len()).collect();
        order.sort_by_key(|&i| t_refs_us[i]);
        let start = frame
            .with_t_ref(t_refs_us[order[0]])
            .map_err(CorrectError::from)?;
        let (w, h, _) = input.rs.dims();
        let deblur = method == Method::Edi && input.timing.exposure_us > 0;
        let ws = &mut self.workspace;
        ws.prepare(w, h, self.options.tile, deblur);
        let mut report = ws.accumulate(&start, input.contrast, deblur);
        let mut current = t_refs_us[order[0]];
        for (k, &i) in order.iter().enumerate() {
            let t_ref = t_refs_us[i];
            if k > 0 {
                let pass = ws.shift_t_ref(&frame, current, t_ref);
                report = accumulate::PassReport {
                    pass,
                    fnf: pass.in_span - pass.outside_frame,
                    flipped: 0,
                    exposure: report.exposure,
                };
                current = t_ref;
            }
            let mut c = integrate::render(
                ws,
                input,
                image.clone(),
                t_ref,
                &self.options,
                &report,
                method,
            );
            c.stats.incremental = k > 0;
            c.stats.denoise = denoised.as_ref().map(|d| d.1);
            emit(i, c)?;
        }
        Ok(())
    }
}

/// The result when denoising removed every event of the frame: the RS image, unchanged (no
/// method moves or changes anything without events).
fn denoised_away(
    method: Method,
    input: &CorrectionInput<'_>,
    image: FloatImage,
    stats: DenoiseStats,
) -> Result<Correction, CorrectError> {
    let mut c = none(input, image)?;
    c.stats.method = Some(method);
    c.stats.denoise = Some(stats);
    Ok(c)
}

/// One correction with default buffers.
pub fn correct(
    method: Method,
    input: &CorrectionInput<'_>,
    options: &Options,
) -> Result<Correction, CorrectError> {
    Corrector::new(options.clone())?.correct(method, input)
}

/// `none`: the RS image as it is (its input is still checked, so `none` fails where the
/// others would on bad images or timing).
fn none(input: &CorrectionInput<'_>, image: FloatImage) -> Result<Correction, CorrectError> {
    let clock = RowClock::new(&input.timing);
    let (start, end) = clock.t_ref_window();
    let t_ref = input.t_ref_us;
    if t_ref < start || t_ref > end {
        return Err(FnfError::TrefOutside { t_ref, start, end }.into());
    }
    Ok(Correction {
        image,
        stats: CorrectionStats {
            method: Some(Method::None),
            t_ref_us: t_ref,
            ..Default::default()
        },
    })
}

#[cfg(test)]
mod tests;
