//! The simulator proper: one time-ordered sweep over the frame pairs that synthesises each
//! latent frame once, only the rows that need it, and adds it into every RS image, blurry RS
//! image and GS ground truth that overlaps it (Eq. 1 per row).
//!
//! Memory stays bounded for any sequence length: the sweep holds the current pair (two frames,
//! their flow pyramids, flows both ways and occlusion masks), one latent frame's rows, and
//! the accumulators of the RS images whose time span the sweep is inside; finished images go
//! to the caller's sink and are dropped. A pair's motion is computed when the sweep reaches
//! it and only if some image needs it.
use std::ops::Range;
use std::sync::Arc;
use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

use super::motion::PairMotion;
use super::schedule::{Interpolation, PairGrid};
use super::sequence::{GsSequence, SequenceError};
use crate::image::FloatImage;
use crate::sim::flow::{FlowError, FlowFrame, FlowParams};
use crate::timing::{RowTiming, TimingError};

/// Which RS images to produce, by the mid-exposure time of their first row.
#[derive(Clone, Debug, PartialEq)]
pub enum RsFrames {
    /// At these first-row mid-exposure times, µs (each must fit in the sequence).
    At(Vec<i64>),
    /// Every `period_us`, starting at the earliest time that fits, as many as fit.
    Every { period_us: i64 },
}

/// When a GS ground-truth image is taken, relative to its RS image.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RefTime {
    /// Mid-exposure of the central row (the paper's t_ref = t_H/2).
    MiddleRow,
    /// Mid-exposure of this row.
    Row(u32),
    /// This many µs after the first row's mid-exposure (may be negative).
    OffsetUs(i64),
}

/// What to simulate.
#[derive(Clone, Debug, PartialEq)]
pub struct RsSimSettings {
    /// First-to-last row mid-exposure time, µs (the paper's t_H).
    pub readout_us: i64,
    /// Exposure of the blurry RS image, µs; 0 = no blurry image. The sharp RS image has
    /// instantaneous rows (each row at exactly its t_y).
    pub exposure_us: i64,
    pub interpolation: Interpolation,
    pub frames: RsFrames,
    /// GS ground truths per RS image.
    pub t_refs: Vec<RefTime>,
    pub flow: FlowParams,
}

impl Default for RsSimSettings {
    fn default() -> Self {
        Self {
            readout_us: 0,
            exposure_us: 0,
            interpolation: Interpolation::default(),
            frames: RsFrames::Every { period_us: 0 },
            t_refs: vec![RefTime::MiddleRow],
            flow: FlowParams::default(),
        }
    }
}

/// One simulated RS image with its blurry counterpart and GS ground truths.
#[derive(Clone, Debug)]
pub struct SimulatedRs {
    /// Rows at their mid-exposure times, no blur.
    pub sharp: FloatImage,
    pub sharp_timing: RowTiming,
    /// Rows averaged over `[s_y, s_y + exposure)` (`None` when the exposure is 0).
    pub blurry: Option<FloatImage>,
    pub blurry_timing: RowTiming,
    /// `(t_ref µs, GS image at t_ref)` in the order of [`RsSimSettings::t_refs`].
    pub gt: Vec<(i64, FloatImage)>,
}

/// What the sweep did with one frame pair.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PairStats {
    /// Index of the pair's first frame.
    pub index: usize,
    pub t0_us: i64,
    pub t1_us: i64,
    /// max(|F_0→1|, |F_1→0|) over the pair, px.
    pub max_displacement_px: f32,
    /// Steps N (N − 1 inserted frames).
    pub steps: u32,
    /// The adaptive step cap was hit (motion between latent frames exceeds `max_px`).
    pub capped: bool,
}

/// Cost and motion figures of a simulation.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct SimStats {
    /// The pairs whose motion was computed, in time order.
    pub pairs: Vec<PairStats>,
    /// Σ (N − 1) over those pairs: the interpolated frames of the latent video.
    pub interpolated_frames: u64,
    /// Rows actually synthesised (only rows some output needs are).
    pub synthesized_rows: u64,
    pub flow_seconds: f64,
    pub synthesis_seconds: f64,
}

impl SimStats {
    /// Mean steps per pair (the "average cost" of the interpolation).
    pub fn mean_steps(&self) -> f64 {
        if self.pairs.is_empty() {
            return 0.0;
        }
        self.pairs.iter().map(|p| p.steps as f64).sum::<f64>() / self.pairs.len() as f64
    }
    pub fn capped_pairs(&self) -> usize {
        self.pairs.iter().filter(|p| p.capped).count()
    }
}

/// A simulation that cannot run; each variant names the value at fault.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error(transparent)]
    Sequence(#[from] SequenceError),
    #[error(transparent)]
    Flow(#[from] FlowError),
    #[error(transparent)]
    Timing(#[from] TimingError),
    #[error("invalid simulation settings: {0}")]
    Settings(String),
    #[error("the sequence has {0} frame(s); interpolation needs at least 2")]
    TooShort(usize),
    #[error("an RS image with its first row at {first_row_mid_us} µs needs frames over [{need_lo}, {need_hi}] µs, but the sequence covers [{have_lo}, {have_hi}] µs")]
    OutOfRange {
        first_row_mid_us: i64,
        need_lo: i64,
        need_hi: i64,
        have_lo: i64,
        have_hi: i64,
    },
}

/// All images and the statistics of [`simulate_rs_from_gs`].
#[derive(Clone, Debug)]
pub struct Simulation {
    pub frames: Vec<SimulatedRs>,
    pub stats: SimStats,
}

/// Simulates every requested RS image from a GS sequence and returns them together.
/// For long sequences prefer [`simulate_rs_streaming`], which hands each image over as soon
/// as it is complete.
pub fn simulate_rs_from_gs(
    seq: &GsSequence,
    settings: &RsSimSettings,
) -> Result<Simulation, SimError> {
    let mut frames = Vec::new();
    let stats = simulate_rs_streaming(seq, settings, |f| {
        frames.push(f);
        Ok::<(), SimError>(())
    })?;
    Ok(Simulation { frames, stats })
}

/// The first-row mid-exposure times of the RS images `settings` asks for, checked against the
/// sequence's time range.
pub fn plan_rs_frames(seq: &GsSequence, settings: &RsSimSettings) -> Result<Vec<i64>, SimError> {
    check_settings(seq, settings)?;
    let (first, last) = (seq.time(0), seq.time(seq.len() - 1));
    let rel = relative_span(seq, settings, 0)?;
    match &settings.frames {
        RsFrames::At(list) => {
            let mut out = list.clone();
            out.sort_unstable();
            for &m in &out {
                let (lo, hi) = (m.saturating_add(rel.0), m.saturating_add(rel.1));
                if lo < first || hi > last {
                    return Err(SimError::OutOfRange {
                        first_row_mid_us: m,
                        need_lo: lo,
                        need_hi: hi,
                        have_lo: first,
                        have_hi: last,
                    });
                }
            }
            Ok(out)
        }
        &RsFrames::Every { period_us } => {
            if period_us <= 0 {
                return Err(SimError::Settings(format!(
                    "frames every {period_us} µs (the period must be > 0)"
                )));
            }
            let mut m = first - rel.0;
            let mut out = Vec::new();
            while m + rel.1 <= last {
                out.push(m);
                m += period_us;
            }
            if out.is_empty() {
                return Err(SimError::OutOfRange {
                    first_row_mid_us: first - rel.0,
                    need_lo: first,
                    need_hi: first - rel.0 + rel.1,
                    have_lo: first,
                    have_hi: last,
                });
            }
            Ok(out)
        }
    }
}

fn check_settings(seq: &GsSequence, s: &RsSimSettings) -> Result<(), SimError> {
    if seq.len() < 2 {
        return Err(SimError::TooShort(seq.len()));
    }
    RowTiming::new(seq.height() as u32, 0, s.readout_us, s.exposure_us)?;
    s.interpolation.check().map_err(SimError::Settings)?;
    for r in &s.t_refs {
        if let RefTime::Row(y) = *r {
            if y as usize >= seq.height() {
                return Err(SimError::Settings(format!(
                    "t_ref row {y} (the image has {} rows)",
                    seq.height()
                )));
            }
        }
    }
    Ok(())
}

/// Times every output of an RS image with first row at `m` needs, relative to `m`:
/// (earliest, latest), windows counted to their (exclusive) end.
fn relative_span(seq: &GsSequence, s: &RsSimSettings, m: i64) -> Result<(i64, i64), SimError> {
    let h = seq.height() as u32;
    let sharp = RowTiming::new(h, m, s.readout_us, 0)?;
    let mut lo = m;
    let mut hi = sharp.last_row_mid_us();
    if s.exposure_us > 0 {
        let blurry = RowTiming::new(h, m, s.readout_us, s.exposure_us)?;
        let (a, b) = blurry.span_us();
        lo = lo.min(a);
        hi = hi.max(b);
    }
    for r in &s.t_refs {
        let t = ref_time(&sharp, *r);
        lo = lo.min(t);
        hi = hi.max(t);
    }
    Ok((lo - m, hi - m))
}

fn ref_time(sharp: &RowTiming, r: RefTime) -> i64 {
    match r {
        RefTime::MiddleRow => sharp.middle_mid_us(),
        RefTime::Row(y) => sharp.row_mid_us(y),
        RefTime::OffsetUs(o) => sharp.first_row_mid_us + o,
    }
}

/// Per-row sampling of one output image.
enum Rows {
    /// Each row at one instant (µs), non-decreasing down the image.
    Instants(Vec<i64>),
    /// Each row averaged over `[start, start + len)`, starts non-decreasing.
    Windows { starts: Vec<i64>, len: i64 },
}

/// An output image being accumulated: Σ w·latent per row and Σ w.
struct Target {
    rows: Rows,
    accum: Vec<f32>,
    wsum: Vec<f64>,
}

impl Target {
    fn new(rows: Rows, w: usize, h: usize, c: usize) -> Self {
        Self {
            rows,
            accum: vec![0.0; w * h * c],
            wsum: vec![0.0; h],
        }
    }

    /// Rows whose instant or window meets `[lo, hi]`.
    fn row_range(&self, lo: i64, hi: i64) -> Range<usize> {
        match &self.rows {
            Rows::Instants(t) => t.partition_point(|&x| x < lo)..t.partition_point(|&x| x <= hi),
            Rows::Windows { starts, len } => {
                starts.partition_point(|&a| a + len <= lo)..starts.partition_point(|&a| a < hi)
            }
        }
    }

    fn weight(&self, grid: &PairGrid, i: u32, y: usize, last_pair: bool) -> f64 {
        match &self.rows {
            Rows::Instants(t) => {
                let t = t[y];
                let owned = grid.t0 <= t && (t < grid.t1 || (last_pair && t == grid.t1));
                if owned {
                    grid.instant_weight(i, t)
                } else {
                    0.0
                }
            }
            Rows::Windows { starts, len } => grid.window_weight(i, starts[y], *len),
        }
    }

    fn finish(mut self, w: usize, h: usize, c: usize) -> FloatImage {
        let wc = w * c;
        self.accum
            .par_chunks_mut(wc)
            .zip(self.wsum.par_iter())
            .for_each(|(row, &s)| {
                debug_assert!((s - 1.0).abs() < 1e-6, "row weights sum to {s}");
                if s > 0.0 {
                    let inv = (1.0 / s) as f32;
                    row.iter_mut().for_each(|v| *v *= inv);
                }
            });
        FloatImage::from_vec(w, h, c, self.accum).expect("accumulator has the image size")
    }
}

/// An RS image whose span the sweep has reached.
struct Pending {
    sharp_timing: RowTiming,
    blurry_timing: RowTiming,
    sharp: Target,
    blurry: Option<Target>,
    gt: Vec<(i64, Target)>,
    /// Latest instant any output samples.
    instant_hi: i64,
    /// Latest (exclusive) window end.
    window_hi: i64,
}

impl Pending {
    fn targets(&mut self) -> impl Iterator<Item = &mut Target> {
        std::iter::once(&mut self.sharp)
            .chain(self.blurry.as_mut())
            .chain(self.gt.iter_mut().map(|(_, t)| t))
    }

    fn done_after(&self, t1: i64, last_pair: bool) -> bool {
        last_pair || (t1 >= self.window_hi && t1 > self.instant_hi)
    }
}

/// A frame with its flow pyramid, kept from one pair to the next.
struct Prepared {
    index: usize,
    img: Arc<FloatImage>,
    flow: FlowFrame,
}

/// Simulates the RS images of `settings` in time order, passing each to `sink` as soon as it
/// is complete; returns the statistics.
pub fn simulate_rs_streaming<E: From<SimError>>(
    seq: &GsSequence,
    settings: &RsSimSettings,
    mut sink: impl FnMut(SimulatedRs) -> Result<(), E>,
) -> Result<SimStats, E> {
    simulate_rs_sweep(seq, settings, false, |item| match item {
        SweepItem::Rs(f) => sink(f),
        _ => Ok(()),
    })
}

/// What [`simulate_rs_sweep`] hands over, in time order.
pub enum SweepItem<'a> {
    /// One frame of the latent video, whole: a GS frame or an interpolated one, at its time
    /// rounded to the µs. Only when the sweep was asked for latents; then every latent frame
    /// from the first GS frame to the last comes exactly once, at strictly increasing times.
    Latent {
        t_us: i64,
        image: &'a FloatImage,
        /// The pair it belongs to (its first GS frame's index).
        pair: usize,
    },
    /// An RS image, complete. Every latent frame up to the end of the pair that completed it
    /// has been handed over before it.
    Rs(SimulatedRs),
    /// The sweep is past pair `index` of `pairs` (for progress).
    PairDone { index: usize, pairs: usize },
}

/// [`simulate_rs_streaming`], optionally also handing over every latent frame of the whole
/// sequence (`latents`): what the event simulator needs, so that one sweep computes each
/// pair's flow and each latent frame once for both the RS images and the events.
///
/// With `latents`, every pair is processed (not only those an RS image needs) and each
/// interpolated frame is synthesised whole. Latent times are `t_p + round(i·(t_q − t_p)/N)`;
/// a latent whose rounded time does not come after the previous one (only possible when a
/// pair has more steps than µs) is not handed over (its RS contribution still counts).
pub fn simulate_rs_sweep<E: From<SimError>>(
    seq: &GsSequence,
    settings: &RsSimSettings,
    latents: bool,
    mut sink: impl FnMut(SweepItem<'_>) -> Result<(), E>,
) -> Result<SimStats, E> {
    let starts = plan_rs_frames(seq, settings)?;
    let (w, h, c) = (seq.width(), seq.height(), seq.channels());
    let rel = relative_span(seq, settings, 0)?;
    let times: Vec<i64> = seq.times().collect();
    let pairs = times.len() - 1;
    let mut stats = SimStats::default();
    let mut next = 0usize;
    let mut active: Vec<Pending> = Vec::new();
    let mut prev: Option<Prepared> = None;
    let mut last_latent_us: Option<i64> = None;
    let prepare = |index: usize| -> Result<Prepared, SimError> {
        let img = seq.frame(index)?;
        let flow = FlowFrame::new(&img, &settings.flow);
        Ok(Prepared { index, img, flow })
    };

    for p in 0..pairs {
        let (t0, t1) = (times[p], times[p + 1]);
        let last_pair = p + 1 == pairs;
        while next < starts.len() && starts[next] + rel.0 <= t1 {
            active.push(new_pending(settings, starts[next], w, h, c)?);
            next += 1;
        }
        if active.is_empty() && !latents {
            sink(SweepItem::PairDone { index: p, pairs })?;
            continue;
        }
        let clock = Instant::now();
        let a = match prev.take() {
            Some(pp) if pp.index == p => pp,
            _ => prepare(p)?,
        };
        let b = prepare(p + 1)?;
        let motion =
            PairMotion::estimate(&a.flow, &b.flow, &settings.flow).map_err(SimError::from)?;
        stats.flow_seconds += clock.elapsed().as_secs_f64();
        let (steps, capped) = settings.interpolation.steps(motion.max_displacement);
        stats.pairs.push(PairStats {
            index: p,
            t0_us: t0,
            t1_us: t1,
            max_displacement_px: motion.max_displacement,
            steps,
            capped,
        });
        stats.interpolated_frames += (steps - 1) as u64;
        let grid = PairGrid { t0, t1, steps };

        let clock = Instant::now();
        for i in 0..=steps {
            let (lo, hi) = grid.support(i);
            // Latent i goes to the event sink unless the previous pair already gave it.
            let hand_over = latents && (i > 0 || p == 0);
            let mut hull: Option<Range<usize>> = hand_over.then_some(0..h);
            for pending in active.iter_mut() {
                for t in pending.targets() {
                    let r = t.row_range(lo, hi);
                    if !r.is_empty() {
                        hull = Some(match hull {
                            None => r,
                            Some(u) => u.start.min(r.start)..u.end.max(r.end),
                        });
                    }
                }
            }
            let Some(hull) = hull else { continue };
            let wc = w * c;
            let owned;
            let latent: &[f32] = if i == 0 {
                &a.img.data()[hull.start * wc..hull.end * wc]
            } else if i == steps {
                &b.img.data()[hull.start * wc..hull.end * wc]
            } else {
                stats.synthesized_rows += hull.len() as u64;
                owned =
                    motion.synthesize_rows(&a.img, &b.img, grid.fraction(i) as f32, hull.clone());
                &owned
            };
            if hand_over {
                let t_us = grid.latent_time_us(i);
                if last_latent_us.is_none_or(|l| t_us > l) {
                    last_latent_us = Some(t_us);
                    let whole;
                    let image: &FloatImage = if i == 0 {
                        &a.img
                    } else if i == steps {
                        &b.img
                    } else {
                        whole = FloatImage::from_vec(w, h, c, latent.to_vec())
                            .expect("a whole latent frame has the image size");
                        &whole
                    };
                    sink(SweepItem::Latent {
                        t_us,
                        image,
                        pair: p,
                    })?;
                }
            }
            for pending in active.iter_mut() {
                for t in pending.targets() {
                    let r = t.row_range(lo, hi);
                    if r.is_empty() {
                        continue;
                    }
                    let weights: Vec<f64> = r
                        .clone()
                        .map(|y| t.weight(&grid, i, y, last_pair))
                        .collect();
                    let rows = r.start * wc..r.end * wc;
                    t.accum[rows]
                        .par_chunks_mut(wc)
                        .zip(t.wsum[r.clone()].par_iter_mut())
                        .zip(weights.par_iter())
                        .enumerate()
                        .for_each(|(k, ((acc, ws), &wt))| {
                            if wt == 0.0 {
                                return;
                            }
                            *ws += wt;
                            let y = r.start + k;
                            let src = &latent[(y - hull.start) * wc..(y - hull.start + 1) * wc];
                            let wt = wt as f32;
                            acc.iter_mut().zip(src).for_each(|(o, s)| *o += wt * s);
                        });
                }
            }
        }
        stats.synthesis_seconds += clock.elapsed().as_secs_f64();
        prev = Some(b);

        while active.first().is_some_and(|f| f.done_after(t1, last_pair)) {
            let f = active.remove(0);
            sink(SweepItem::Rs(finish(f, w, h, c)))?;
        }
        sink(SweepItem::PairDone { index: p, pairs })?;
    }
    for f in active.drain(..) {
        sink(SweepItem::Rs(finish(f, w, h, c)))?;
    }
    Ok(stats)
}

fn new_pending(
    s: &RsSimSettings,
    m: i64,
    w: usize,
    h: usize,
    c: usize,
) -> Result<Pending, SimError> {
    let sharp_timing = RowTiming::new(h as u32, m, s.readout_us, 0)?;
    let blurry_timing = RowTiming::new(h as u32, m, s.readout_us, s.exposure_us)?;
    let sharp_rows: Vec<i64> = (0..h as u32).map(|y| sharp_timing.row_mid_us(y)).collect();
    let mut instant_hi = sharp_timing.last_row_mid_us();
    let mut window_hi = i64::MIN;
    let blurry = (s.exposure_us > 0).then(|| {
        window_hi = blurry_timing.span_us().1;
        Target::new(
            Rows::Windows {
                starts: (0..h as u32)
                    .map(|y| blurry_timing.row_window_us(y).0)
                    .collect(),
                len: s.exposure_us,
            },
            w,
            h,
            c,
        )
    });
    let gt = s
        .t_refs
        .iter()
        .map(|&r| {
            let t = ref_time(&sharp_timing, r);
            instant_hi = instant_hi.max(t);
            (t, Target::new(Rows::Instants(vec![t; h]), w, h, c))
        })
        .collect();
    Ok(Pending {
        sharp_timing,
        blurry_timing,
        sharp: Target::new(Rows::Instants(sharp_rows), w, h, c),
        blurry,
        gt,
        instant_hi,
        window_hi,
    })
}

fn finish(f: Pending, w: usize, h: usize, c: usize) -> SimulatedRs {
    SimulatedRs {
        sharp: f.sharp.finish(w, h, c),
        sharp_timing: f.sharp_timing,
        blurry: f.blurry.map(|t| t.finish(w, h, c)),
        blurry_timing: f.blurry_timing,
        gt: f
            .gt
            .into_iter()
            .map(|(t, tg)| (t, tg.finish(w, h, c)))
            .collect(),
    }
}
