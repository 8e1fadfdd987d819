//! Contrast maximisation (Gallego et al. 2018) per tile: the displacement `d(τ)` that, undone,
//! stacks the tile's events into the sharpest image of warped events (IWE).
//!
//! - Events warp to t_ref as `x' = x − d(τ)`, τ = t − t_ref (ms, signed; FnF events carry their
//!   real time through [`crate::correct::fnf::FnfEvent::offset_us`]).
//! - Objective: `Σ_c H_c² − Σ_i Σ_c w_ic²` over IWE cells, votes with quadratic B-spline weights
//!   (3×3 per event). Subtracting each event's own contribution leaves twice the sum of
//!   pairwise overlaps, which removes most of the pull of bilinear/spline voting towards
//!   displacements that put events on cell centres (e.g. zero motion for integer event
//!   positions). Polarity is ignored (p = 1): FnF flips it for half the rows.
//! - Search: constant velocity first, on a grid over `[−R, R]²` at a coarse IWE cell size,
//!   refined coarse to fine to 1/4 px; then, for the quadratic model, a pattern search over the
//!   displacements at two knot times (better conditioned than the polynomial coefficients),
//!   down to 1/8 px. With [`super::Search::Fast`] the knots' fine levels are a quasi-Newton
//!   ascent on the objective's analytic gradient instead ([`Estimator::ascend`]); the
//!   quadratic's straight lines stay on the lattice (±2 steps) in a cold search whose coarse
//!   grid found motion, and take the ascent from rest or a warm start ([`Plan`] says what
//!   each measured).
//!
//! - Significance: the result is judged against zero motion ([`Estimator::judge`], a
//!   compound-Poisson bound on the chance difference of two scores), so that `warp` can tell
//!   noise or content at rest from motion; what is accepted is decided with the neighbours
//!   (`warp::consensus`).
//!
//! The cost is O(evaluations × events); no evaluation touches the whole grid (the IWE is
//! cleared by revisiting the cells the events voted into).

/// The finest IWE cell, px. Votes then spread over ±1 px (quadratic B-spline, σ ≈ 0.5 px):
/// sharper than a 2 px cell, which measured worse on edge-dominated scenes (the acceleration
/// test: 21.8 vs 26.3 dB); the search still moves in 1/8 px steps.
const FINE_CELL: f32 = 1.0;

/// How a warping method estimates motion: from how many events per tile and how thoroughly [`Estimator::estimate`] searches (the same stages for every
/// [`super::Search`], with these budgets).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Plan {
    /// Events per tile beyond this are thinned evenly (the cost of an evaluation).
    pub max_events: usize,
    /// Events the coarse levels evaluate (thinned evenly).
    coarse_events: usize,
    /// The coarse grid's cell is the largest power of two with `cell × ratio ≤ R`: 8 gives a
    /// (2R/cell + 1)² grid of about 13², 4 about 7².
    grid_ratio: f32,
    /// Coarse-grid optima refined to the end (a second candidate rescues tiles whose coarse
    /// best was an aliased alignment of a periodic-looking texture).
    candidates: usize,
    /// Steps tried on each side per coarse-to-fine level of the constant velocity.
    reach: i32,
    /// In a cold search (no warm start) whose coarse grid found motion, the quadratic model's
    /// two straight lines (the near-half line and the model-selection line) are refined on
    /// the lattice with ±`cold_line_reach` steps per level, then ½ and ¼ px steps, instead of
    /// by the ascent; `None`: as the other stages ([`Plan::ascent`], [`Plan::reach`]).
    cold_line_reach: Option<i32>,
    /// First step of the quadratic pattern search, px.
    pattern_start: f32,
    /// Most sweeps of the pattern search per step size.
    pattern_sweeps: usize,
    /// Refine at the finest cell by quasi-Newton ascent on the objective's analytic gradient
    /// ([`Estimator::ascend`]) instead of the pattern and ±1-step searches: a few gradient
    /// evaluations (each about two objective evaluations) instead of 8 per step size.
    ascent: bool,
    /// The quadratic's ascent at the 2 px cell runs on the coarse levels' thinned events.
    thin_coarse_ascent: bool,
    /// Which tiles are searched; the tiles between take the best of their neighbouring
    /// anchors' trajectories (`warp::from_anchors`).
    pub anchors: Anchors,
}

/// The tiles a frame's motion search runs on ([`Plan::anchors`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Anchors {
    /// Every tile.
    Every,
    /// Tiles with an even `column + row`: every other tile has four of them beside it (fewer
    /// at the border) and picks among their trajectories, their mean and rest.
    Checkerboard,
}

impl Anchors {
    pub(crate) fn contains(self, column: usize, row: usize) -> bool {
        match self {
            Anchors::Every => true,
            Anchors::Checkerboard => (column + row).is_multiple_of(2),
        }
    }
}

impl Plan {
    pub(crate) fn of(search: super::Search) -> Self {
        match search {
            // The estimator as it was before `Search::Fast` (kept as the reference): FnF
            // windows, two coarse candidates, the exhaustive search.
            super::Search::Exhaustive => Plan {
                max_events: 1200,
                coarse_events: 400,
                grid_ratio: 8.0,
                candidates: 2,
                reach: 2,
                cold_line_reach: None,
                pattern_start: 2.0,
                pattern_sweeps: 4,
                ascent: false,
                thin_coarse_ascent: false,
                anchors: Anchors::Every,
            },
            // Measured on `evshutter bench` (width 320, six scenes, both event sensors; gains
            // over `none`, against the exhaustive search's):
            // - a 7×7 coarse grid at twice the cell and ±1 step per coarse-to-fine level (each
            //   level only has to resolve the previous level's half step), and for the
            //   quadratic a gradient ascent at the fine cells: 2.5× less time at the same mean;
            // - `warp` from the whole readout's events (as `linear`) instead of the FnF
            //   window: +1.6 dB (noisy) / +1.1 dB (clean) mean and +5 dB on `translate`, but on
            //   strongly accelerating motion (`correct::tests`, 4,500 px/s + 1.5 px/ms²) 16.8
            //   against 33.6 dB, and −1.4 dB to `none` on a still scene with noisy events; not
            //   used. 64 px tiles with 2,000 events each on top: 4.3× faster than the
            //   exhaustive search on the 320 px scenes, −11 dB to `none` on the 160 px
            //   `static-mostly` (one support holds the moving disc and the still background);
            // - one coarse candidate and the 2 px ascent on thinned events: 1.2× (`warp`) and
            //   1.4× (`linear`) faster, within ±0.3 dB per scene;
            // - searching only the anchor tiles of a checkerboard (the tiles between pick
            //   among their neighbouring anchors' significant trajectories, their mean and rest
            //   by their own events, then the consensus as before): `warp` 5.0× / 4.3× (noisy
            //   / clean) faster than the exhaustive search at +0.12 / −0.02 dB mean, worst
            //   scene −0.95 dB (`accelerate`, clean), measured while other builds ran. Every
            //   second tile in each direction (a quarter of them): 5.9× / 5.8×, but −1.1 dB on
            //   `oscillate` (noisy: its roll makes the motion vary across the frame); every
            //   third: −1.2 dB mean. Refining the picked trajectory by an ascent on the tile's
            //   own events gained nothing (−0.2 dB mean, clean) at 1.2× the time.
            // - the straight lines of a cold search on the lattice with ±2 steps per level
            //   (`cold_line_reach`) where the coarse grid found motion, instead of the ascent
            //   (kept from rest: small motion has no long ridge): the ascent from the near-half
            //   line stops short on the flat ridge of an accelerating pan (it starts on the slow
            //   side and the objective barely rises towards the optimum: the bottom-row
            //   anchors of `accelerate`, noisy seed 2, ended at 5.0–5.6 px where the lattice
            //   found 5.25–5.5, and scored 30–36 dB against 42–45). Five noisy seeds, six
            //   scenes, side by side with the exhaustive search: `accelerate` −1.42 → −0.29 dB
            //   (noisy), −0.95 → −0.10 (clean); worst scene −0.46 (`oscillate`, clean; was
            //   −1.42); mean +0.02 → +0.09 dB (noisy), −0.03 → +0.14 (clean); 3.5× / 3.0×
            //   faster than the exhaustive search (4.6× / 4.2× with the ascent's lines, in a run
            //   of the same day; README *Accuracy over seeds*). The
            //   lattice lines from rest too: 3.2× / 3.2×, `accelerate` +0.01 / −0.46 dB. Either
            //   line alone on the lattice, ±1 steps, one ±2 level before the ascent, or the
            //   ±2 level on the coarse levels' thinned events did not recover `accelerate`. A
            //   warm start keeps the ascent: it starts from the previous frame's whole
            //   trajectory, not from the slow side.
            // A 5×5 coarse grid at 16 px cells (`grid_ratio` 2) instead of 7×7 at 8 px: 4.4× /
            // 4.0× faster than the exhaustive search against 3.6× / 3.6× for this plan in the run
            // just before (noisy / clean, five seeds, 2026-12-25), but `accelerate` −1.34 / −1.11
            // dB below it.
            // Thinning the fine levels to 300 events, a 1 px first pattern step or 2 sweeps
            // each lost 1–7 dB on noisy scenes (translate, oscillate, photo); the model-choice
            // line's ascent on the thinned events saved 10 % and lost 1.8 dB on `accelerate`
            // (noisy); a background-activity filter before `warp` lost 1.9 dB mean.
            super::Search::Fast => Plan {
                max_events: 1200,
                coarse_events: 400,
                grid_ratio: 4.0,
                candidates: 1,
                reach: 1,
                cold_line_reach: Some(2),
                pattern_start: 2.0,
                pattern_sweeps: 4,
                ascent: true,
                thin_coarse_ascent: true,
                anchors: Anchors::Checkerboard,
            },
        }
    }

    /// The plan of a live chain of frames ([`super::Options::warm_start`]): its cold searches
    /// (the first frame, the tiles refreshed or whose events changed) keep the ascent's
    /// straight lines too ([`Plan::cold_line_reach`] off): a live stream is bound by latency,
    /// and its cold searches are mostly refreshes of tiles at rest. With the lattice lines
    /// `bench-preview --methods warp` (970×625, 300 k events) gave 3.4–3.5 against 3.8–4.1
    /// frames/s in two alternated pairs (2026-12-25, the VM in a slow, noisy spell: a third
    /// run of the ascent's lines gave 3.7).
    pub(crate) fn live(mut self) -> Self {
        self.cold_line_reach = None;
        self
    }
}

impl Default for Plan {
    fn default() -> Self {
        Plan::of(super::Search::default())
    }
}

/// How much sharper (relative objective) the quadratic must make a tile's events than the
/// best straight line to be used.
const QUADRATIC_MARGIN: f64 = 0.03;

/// Weaker evidence, accepted only where the neighbouring tiles' estimates agree (see
/// `warp::consensus`): chance alignments of noise point anywhere, real motion is coherent.
pub(crate) const WEAK_Z: f64 = 0.5;

/// Motion is accepted only when it beats zero motion by this many standard deviations of
/// chance ([`Estimator::judge`]). Measured on the benchmark scenes (means over six, `warp`,
/// noisy events, gain over `none`): Z = 0 (no test) −1.30 dB, 1: −0.59, 1.5: +0.21, 2: +4.47,
/// 3: +3.69 — above 2 real small motions (a slow pan's 1.5 px) are rejected too.
pub(crate) const SIGNIFICANCE_Z: f64 = 2.0;

/// The objective of two coinciding events (twice their overlap, `(Σ w²)²` of the quadratic
/// B-spline at a cell centre): the largest one pair can add.
const PAIR_OVERLAP: f64 = 2.0 * 0.3525;

/// Displacement of content from t_ref to t_ref + τ: `d(τ) = b·τ + c·τ²`, τ in ms.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Trajectory {
    /// px/ms.
    pub b: [f32; 2],
    /// px/ms².
    pub c: [f32; 2],
}

impl Trajectory {
    #[inline(always)]
    pub fn at(&self, tau_ms: f32) -> [f32; 2] {
        [
            self.b[0] * tau_ms + self.c[0] * tau_ms * tau_ms,
            self.b[1] * tau_ms + self.c[1] * tau_ms * tau_ms,
        ]
    }

    /// The constant velocity that displaces by `d` px over `tau_ms`.
    fn straight(d: [f32; 2], tau_ms: f32) -> Trajectory {
        Trajectory {
            b: [d[0] / tau_ms, d[1] / tau_ms],
            c: [0.0; 2],
        }
    }

    pub(crate) fn scaled_add(&self, other: &Trajectory, w: f32) -> Trajectory {
        Trajectory {
            b: [self.b[0] + w * other.b[0], self.b[1] + w * other.b[1]],
            c: [self.c[0] + w * other.c[0], self.c[1] + w * other.c[1]],
        }
    }
}

/// Whether the displacement may bend in time.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Model {
    /// `d = b·τ`: constant velocity (the `linear` baseline).
    Constant,
    /// `d = b·τ + c·τ²` (`warp`).
    Quadratic,
}

/// One tile's events: frame positions and signed times since t_ref (ms).
pub(crate) struct TileEvents<'a> {
    pub x: &'a [f32],
    pub y: &'a [f32],
    pub tau_ms: &'a [f32],
}

/// A tile's best trajectory and how significantly it beats zero motion ([`Estimator::judge`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Estimate {
    pub trajectory: Trajectory,
    /// Standard deviations of chance by which the trajectory beats zero motion (0 when there
    /// was nothing to estimate from).
    pub z: f64,
}

/// Scratch of one worker thread.
#[derive(Default)]
pub(crate) struct Estimator {
    grid: Vec<f32>,
    cells: Vec<u32>,
    /// [`Estimator::score_grad`]'s votes: cell, offsets in it, event.
    votes: Vec<Vote>,
    x: Vec<f32>,
    y: Vec<f32>,
    t: Vec<f32>,
    /// Every `stride`-th event enters the objective (coarse stages).
    stride: usize,
    pub evaluations: usize,
    /// The search budgets.
    pub plan: Plan,
}

/// One event's vote in [`Estimator::score_grad`]: the top-left of its 3×3 cells, its offset
/// from the centre cell (cells), and its index.
#[derive(Clone, Copy)]
struct Vote {
    base: u32,
    u: f32,
    v: f32,
    event: u32,
}

/// [`Estimator::ascend`] stops when no parameter moved more than this, px (1/16 px saved
/// 5 % and lost 0.44 dB on `accelerate`, clean events).
const ASCENT_TOLERANCE: f32 = 1.0 / 32.0;

/// Most quasi-Newton iterations of one [`Estimator::ascend`].
const ASCENT_ITERATIONS: usize = 12;

/// The IWE geometry at one cell size.
#[derive(Clone, Copy)]
struct Frame {
    ox: f32,
    oy: f32,
    inv: f32,
    gw: usize,
    gh: usize,
}

impl Frame {
    fn new(bounds: (f32, f32, f32, f32), range: f32, scale: f32) -> Self {
        let margin = range + 2.0 * scale;
        let (x0, y0, x1, y1) = bounds;
        Frame {
            ox: x0 - margin,
            oy: y0 - margin,
            inv: 1.0 / scale,
            gw: ((x1 - x0 + 2.0 * margin) / scale).ceil() as usize + 3,
            gh: ((y1 - y0 + 2.0 * margin) / scale).ceil() as usize + 3,
        }
    }
}

impl Estimator {
    /// Estimates the tile's trajectory; `bounds = (x0, y0, x1, y1)` in pixels, `range` the
    /// largest displacement searched (px). Events beyond `max_events` are thinned evenly.
    ///
    /// `warm`: a trajectory expected to be close (the previous frame's, for a live preview):
    /// the search then starts from it instead of the coarse grid over `[−R, R]²`.
    pub fn estimate(
        &mut self,
        ev: &TileEvents<'_>,
        bounds: (f32, f32, f32, f32),
        range: f32,
        model: Model,
        max_events: usize,
        warm: Option<Trajectory>,
    ) -> Estimate {
        let Some(tau_max) = self.load(ev, max_events) else {
            return Estimate::default();
        };
        let plan = self.plan;
        // The constant-velocity baseline keeps the lattice search: on accelerating motion the
        // best straight line sits on a flat, rippled ridge that the gradient stalls on (the
        // `accelerate` bench scene, clean events: −3.2 dB with the ascent).
        let ascent = plan.ascent && model == Model::Quadratic;
        let range = range.max(1.0);
        let frame_at = |scale: f32| Frame::new(bounds, range, scale);
        // Stage 1: constant velocity (b = displacement at τn = 1). For the quadratic model it
        // looks at the nearer half of the time range only, where a bend has displaced little:
        // the straight line found there starts stage 2 in the right basin (a texture has many
        // displacements that align some of its edges; tracking outward from t_ref avoids them).
        let mut stashed = None;
        if model == Model::Quadratic {
            let near: Vec<usize> = (0..self.t.len())
                .filter(|&i| self.t[i].abs() <= 0.5)
                .collect();
            if near.len() >= 64 {
                let pick = |v: &[f32]| near.iter().map(|&i| v[i]).collect::<Vec<f32>>();
                let (x, y, t) = (pick(&self.x), pick(&self.y), pick(&self.t));
                stashed = Some((
                    std::mem::replace(&mut self.x, x),
                    std::mem::replace(&mut self.y, y),
                    std::mem::replace(&mut self.t, t),
                ));
            }
        }
        // The coarse levels need the gist of the tile, not every event.
        let coarse_stride = self.x.len().div_ceil(plan.coarse_events).max(1);
        let mut starts: Vec<[f32; 2]> = Vec::new();
        let mut first_cell;
        if let Some(w) = warm {
            // The line through the warm trajectory's displacement at half the time range
            // (what stage 1 fits on the near half), and rest; refined from 2 px cells.
            let d = w.at(0.5 * tau_max);
            starts.push([2.0 * d[0], 2.0 * d[1]]);
            if starts[0] != [0.0, 0.0] {
                starts.push([0.0, 0.0]);
            }
            first_cell = 2.0 * FINE_CELL;
        } else {
            let mut scale = FINE_CELL;
            while scale * plan.grid_ratio <= range {
                scale *= 2.0;
            }
            self.stride = coarse_stride;
            let f = frame_at(scale);
            let m = (range / scale).ceil() as i32;
            let mut grid: Vec<(f64, [f32; 2])> =
                Vec::with_capacity(((2 * m + 1) * (2 * m + 1)) as usize);
            for j in -m..=m {
                for i in -m..=m {
                    let b = [i as f32 * scale, j as f32 * scale];
                    grid.push((self.score(f, |t| [b[0] * t, b[1] * t]), b));
                }
            }
            // Best first; among equals the smaller displacement (flat directions of the
            // objective, e.g. along an edge, then stay at rest).
            grid.sort_by(|a, b| b.0.total_cmp(&a.0).then(norm(a.1).total_cmp(&norm(b.1))));
            starts.extend(grid.iter().take(plan.candidates).map(|g| g.1));
            first_cell = scale / 2.0;
        }
        first_cell = first_cell.max(FINE_CELL);
        // The straight lines' search, (ascent, reach): on the lattice in a cold search whose
        // coarse grid found motion ([`Plan::cold_line_reach`]), else as the other stages.
        let lines = match plan.cold_line_reach {
            Some(reach) if ascent && warm.is_none() && starts.first() != Some(&[0.0, 0.0]) => {
                (false, reach)
            }
            _ => (ascent, plan.reach),
        };
        let mut best = [0f32; 2];
        let mut best_score = f64::NEG_INFINITY;
        for start in starts {
            let (b, score) =
                self.refine_constant(start, bounds, range, first_cell, coarse_stride, lines);
            if score > best_score {
                best_score = score;
                best = b;
            }
        }
        self.stride = 1;
        if let Some((x, y, t)) = stashed {
            (self.x, self.y, self.t) = (x, y, t);
        }
        let fine = frame_at(FINE_CELL);
        if model == Model::Constant {
            return self.judge(Trajectory::straight(best, tau_max), best_score, fine);
        }
        // Stage 2: displacements K1, K2 at knot times k1, k2 (normalised).
        let knots = Knots::of(&self.t);
        let (k1, k2) = (knots.k1, knots.k2);
        let coeffs = |p: &[f32; 4]| knots.coeffs(p);
        let eval = |est: &mut Self, f: Frame, p: &[f32; 4]| {
            let (b, c) = coeffs(p);
            est.score(f, |t| [b[0] * t + c[0] * t * t, b[1] * t + c[1] * t * t])
        };
        let limit = range;
        let mut p = [best[0] * k1, best[1] * k1, best[0] * k2, best[1] * k2];
        // From the near-half line, steps of 2 px down to 1/8 px: the bend is found within a few
        // pixels of the line's extrapolation, larger steps jump to aliased optima.
        let mut step = plan.pattern_start;
        if let Some(w) = warm {
            // The warm trajectory's own knots compete with the line's extrapolation; from
            // there, the bend is already close.
            let (a, b) = (w.at(k1 * tau_max), w.at(k2 * tau_max));
            let q = [a[0], a[1], b[0], b[1]];
            let f = frame_at(FINE_CELL);
            if eval(self, f, &q) > eval(self, f, &p) {
                p = q;
            }
            step = step.min(0.5);
        }
        if ascent {
            let phi = move |t: f32| knots.phi(t);
            for (cell, first) in [(2.0 * FINE_CELL, step.min(1.0)), (FINE_CELL, 0.25)] {
                // The 2 px cell only has to bring the knots within the fine cell's reach.
                self.stride = if plan.thin_coarse_ascent && cell > FINE_CELL {
                    coarse_stride
                } else {
                    1
                };
                p = self.ascend(frame_at(cell), p, 4, limit, first, phi).0;
            }
            self.stride = 1;
        } else {
            while step >= 0.125 {
                let f = frame_at(step.max(FINE_CELL));
                let mut score = eval(self, f, &p);
                for _ in 0..plan.pattern_sweeps {
                    let mut improved = false;
                    for k in 0..4 {
                        for dir in [-1.0f32, 1.0] {
                            let mut q = p;
                            q[k] = (q[k] + dir * step).clamp(-limit, limit);
                            let s = eval(self, f, &q);
                            if s > score {
                                score = s;
                                p = q;
                                improved = true;
                            }
                        }
                    }
                    if !improved {
                        break;
                    }
                }
                step /= 2.0;
            }
        }
        // Model selection: the bend must earn its two extra parameters. A straight line over
        // the whole range, refined from the near-half line, competes; the quadratic wins only
        // if it sharpens the events by a clear margin (with few events the extra freedom
        // otherwise fits chance alignments).
        let (line, score_c) = self.refine_constant(best, bounds, range, FINE_CELL, 1, lines);
        self.stride = 1;
        let f = fine;
        let score_q = eval(self, f, &p);
        if score_q <= score_c * (1.0 + QUADRATIC_MARGIN) {
            return self.judge(Trajectory::straight(line, tau_max), score_c, f);
        }
        let (b, c) = coeffs(&p);
        self.judge(
            Trajectory {
                b: [b[0] / tau_max, b[1] / tau_max],
                c: [c[0] / (tau_max * tau_max), c[1] / (tau_max * tau_max)],
            },
            score_q,
            f,
        )
    }

    /// A quick look at whether a tile that was at rest (or followed its neighbours) in the
    /// previous frame now shows motion: a constant-velocity ascent at the finest cell from
    /// `previous` (rest when `None`), judged against rest. About a tenth of [`Self::estimate`]'s
    /// evaluations; where it finds significant motion, the caller runs the full search.
    pub fn settle(
        &mut self,
        ev: &TileEvents<'_>,
        bounds: (f32, f32, f32, f32),
        range: f32,
        max_events: usize,
        previous: Option<Trajectory>,
    ) -> Estimate {
        let Some(tau_max) = self.load(ev, max_events) else {
            return Estimate::default();
        };
        let range = range.max(1.0);
        let f = Frame::new(bounds, range, FINE_CELL);
        let b = previous.map_or([0.0; 2], |t| t.at(tau_max));
        let (p, score) = self.ascend_line(f, b, range);
        self.judge(Trajectory::straight(p, tau_max), score, f)
    }

    /// How significantly `trajectory` (whose objective at the finest cell, all events, is
    /// `score`) beats zero motion.
    ///
    /// The objective is a sum of pairwise overlaps, each at most [`PAIR_OVERLAP`]: for events
    /// without motion to find (noise, content at rest), the score at any displacement is a
    /// compound-Poisson count whose variance is at most `PAIR_OVERLAP × score`, and the search
    /// returns the largest of many such chance values. A displacement that beats zero motion by
    /// fewer than `Z` standard deviations of that difference is such a chance alignment.
    fn judge(&mut self, trajectory: Trajectory, score: f64, f: Frame) -> Estimate {
        self.stride = 1;
        let zero = self.score(f, |_| [0.0, 0.0]);
        let z = significance(score, zero);
        Estimate { trajectory, z }
    }

    /// Coarse-to-fine local search of a constant velocity from `start`: ±`reach` steps at
    /// cells from `first_cell` down to the finest, then ½ and ¼ px steps (`ascent`: the
    /// ascent at the finest cell instead of its lattice levels). Levels coarser than the
    /// finest cell use every `coarse_stride`-th event. Returns the velocity and its score at
    /// the finest cell.
    fn refine_constant(
        &mut self,
        start: [f32; 2],
        bounds: (f32, f32, f32, f32),
        range: f32,
        first_cell: f32,
        coarse_stride: usize,
        (ascent, reach): (bool, i32),
    ) -> ([f32; 2], f64) {
        let mut levels = Vec::new();
        let mut s = first_cell;
        while s > FINE_CELL {
            levels.push((s, s, reach));
            s /= 2.0;
        }
        if !ascent {
            levels.extend([
                (FINE_CELL, FINE_CELL, reach),
                (0.5, FINE_CELL, 1),
                (0.25, FINE_CELL, 1),
            ]);
        }
        let mut b = start;
        let mut score = 0.0;
        for &(step, cell, reach) in &levels {
            self.stride = if cell > FINE_CELL { coarse_stride } else { 1 };
            let f = Frame::new(bounds, range, cell);
            let centre = b;
            score = self.score(f, |t| [centre[0] * t, centre[1] * t]);
            for j in -reach..=reach {
                for i in -reach..=reach {
                    if i == 0 && j == 0 {
                        continue;
                    }
                    let c = [centre[0] + i as f32 * step, centre[1] + j as f32 * step];
                    let s = self.score(f, |t| [c[0] * t, c[1] * t]);
                    if s > score {
                        score = s;
                        b = c;
                    }
                }
            }
        }
        self.stride = 1;
        if ascent {
            let f = Frame::new(bounds, range, FINE_CELL);
            (b, score) = self.ascend_line(f, b, range);
        }
        (b, score)
    }

    /// Loads a tile's events (thinned to `max_events`) with times normalised by the largest
    /// |τ|, which it returns; `None` when there is nothing to estimate from.
    fn load(&mut self, ev: &TileEvents<'_>, max_events: usize) -> Option<f32> {
        let n = ev.x.len();
        let stride = n.div_ceil(max_events.max(1)).max(1);
        self.x.clear();
        self.y.clear();
        self.t.clear();
        self.stride = 1;
        let tau_max = ev.tau_ms.iter().fold(0f32, |m, t| m.max(t.abs()));
        if n == 0 || tau_max <= 0.0 {
            return None;
        }
        for i in (0..n).step_by(stride) {
            self.x.push(ev.x[i]);
            self.y.push(ev.y[i]);
            self.t.push(ev.tau_ms[i] / tau_max);
        }
        Some(tau_max)
    }

    /// The objective of each of `candidates` on this tile's events (at the finest cell);
    /// `None` when the tile has nothing to judge by.
    pub fn scores(
        &mut self,
        ev: &TileEvents<'_>,
        bounds: (f32, f32, f32, f32),
        range: f32,
        max_events: usize,
        candidates: &[Trajectory],
    ) -> Option<Vec<f64>> {
        let tau_max = self.load(ev, max_events)?;
        let f = Frame::new(bounds, range.max(1.0), FINE_CELL);
        // Neighbours often offer the same trajectory (rest, or one they followed): each
        // distinct one is scored once.
        let mut scores: Vec<f64> = Vec::with_capacity(candidates.len());
        for (i, traj) in candidates.iter().enumerate() {
            let score = match candidates[..i].iter().position(|c| c == traj) {
                Some(j) => scores[j],
                None => self.score(f, |t| traj.at(t * tau_max)),
            };
            scores.push(score);
        }
        Some(scores)
    }

    /// The objective for displacement `d(τn)`.
    fn score(&mut self, f: Frame, d: impl Fn(f32) -> [f32; 2]) -> f64 {
        self.evaluations += 1;
        let cells = f.gw * f.gh;
        if self.grid.len() < cells {
            self.grid.resize(cells, 0.0);
        }
        self.cells.clear();
        let mut self_term = 0f64;
        for i in (0..self.x.len()).step_by(self.stride.max(1)) {
            let Some((base, u, v)) = vote(&mut self.grid, f, self.x[i], self.y[i], d(self.t[i]))
            else {
                continue;
            };
            self_term += (spline_energy(u) * spline_energy(v)) as f64;
            self.cells.push(base as u32);
        }
        // Read back and clear the cells voted into; per event, three independent row sums in
        // f32 feed one f64 add (a single f64 chain over all 9 cells was latency-bound).
        // (Summing each event's overlap with the earlier votes while voting, which needs no
        // read-back, measured 5 % slower: the longer loop body stalls on the cell loads.)
        let mut sum = 0f64;
        for &base in &self.cells {
            let base = base as usize;
            let mut rows = [0f32; 3];
            for (acc, cells) in rows.iter_mut().zip(rows3(&mut self.grid, base, f.gw)) {
                *acc = cells[0] * cells[0] + cells[1] * cells[1] + cells[2] * cells[2];
                *cells = [0.0; 3];
            }
            sum += (rows[0] + rows[1] + rows[2]) as f64;
        }
        sum - self_term
    }
    /// The objective and its gradient for a displacement linear in four parameters,
    /// `d(τn) = (p[0], p[1])·φ(τn)[0] + (p[2], p[3])·φ(τn)[1]` (the knot displacements of the
    /// quadratic, or a velocity with `φ = [τn, 0]`).
    ///
    /// With `S = Σ_c H_c² − Σ_i Σ_c w_ic²`, `∂S/∂x'_i = 2 Σ_c (H_c − w_ic) ∂w_ic/∂x'_i`: a
    /// second pass over the votes reads the finished IWE. The quadratic B-spline has a
    /// continuous derivative, so the gradient is exact and continuous. Costs about two
    /// [`Estimator::score`]s and counts as two evaluations.
    fn score_grad(
        &mut self,
        f: Frame,
        p: &[f32; 4],
        phi: impl Fn(f32) -> [f32; 2],
    ) -> (f64, [f64; 4]) {
        self.evaluations += 2;
        let cells = f.gw * f.gh;
        if self.grid.len() < cells {
            self.grid.resize(cells, 0.0);
        }
        self.votes.clear();
        for i in (0..self.x.len()).step_by(self.stride.max(1)) {
            let b = phi(self.t[i]);
            let d = [p[0] * b[0] + p[2] * b[1], p[1] * b[0] + p[3] * b[1]];
            let Some((base, u, v)) = vote(&mut self.grid, f, self.x[i], self.y[i], d) else {
                continue;
            };
            self.votes.push(Vote {
                base: base as u32,
                u,
                v,
                event: i as u32,
            });
        }
        let mut score = 0f64;
        let mut grad = [0f64; 4];
        for vote in &self.votes {
            let base = vote.base as usize;
            let (wx, wy) = (spline(vote.u), spline(vote.v));
            let (dx, dy) = (spline_derivative(vote.u), spline_derivative(vote.v));
            // Separably: per row r, A_r = Σ_c e_rc·wx_c and B_r = Σ_c e_rc·dx_c with
            // e = H − w; then S_i = Σ_r wy_r·A_r, ∂x = Σ_r wy_r·B_r, ∂y = Σ_r dy_r·A_r.
            let (mut s, mut gx, mut gy) = (0f32, 0f32, 0f32);
            for (r, row) in rows3(&mut self.grid, base, f.gw).into_iter().enumerate() {
                let (mut a, mut bx) = (0f32, 0f32);
                for c in 0..3 {
                    let e = row[c] - wx[c] * wy[r];
                    a += e * wx[c];
                    bx += e * dx[c];
                }
                s += wy[r] * a;
                gx += wy[r] * bx;
                gy += dy[r] * a;
            }
            let b = phi(self.t[vote.event as usize]);
            score += s as f64;
            grad[0] += (gx * b[0]) as f64;
            grad[1] += (gy * b[0]) as f64;
            grad[2] += (gx * b[1]) as f64;
            grad[3] += (gy * b[1]) as f64;
        }
        for vote in &self.votes {
            for row in rows3(&mut self.grid, vote.base as usize, f.gw) {
                *row = [0.0; 3];
            }
        }
        // x' = x − d: ∂x'/∂p = −φ, in cells ×inv.
        let k = -2.0 * f.inv as f64;
        (score, grad.map(|g| g * k))
    }

    /// [`Self::ascend`] over a constant velocity (the displacement `b` at τn = 1) from `b`,
    /// first step ½ px; returns the velocity and its objective.
    fn ascend_line(&mut self, f: Frame, b: [f32; 2], range: f32) -> ([f32; 2], f64) {
        let (p, score) = self.ascend(f, [b[0], b[1], 0.0, 0.0], 2, range, 0.5, |t| [t, 0.0]);
        ([p[0], p[1]], score)
    }

    /// Local ascent of the objective from `p` over its first `dims` parameters (see
    /// [`Estimator::score_grad`] for `phi`), each kept within ±`limit`: quasi-Newton (BFGS)
    /// with a backtracking line search, the first step `first_step` px along the gradient.
    /// Stops after [`ASCENT_ITERATIONS`] or when no parameter moves by
    /// [`ASCENT_TOLERANCE`]. Returns the parameters and their objective.
    #[allow(clippy::too_many_arguments)]
    fn ascend(
        &mut self,
        f: Frame,
        mut p: [f32; 4],
        dims: usize,
        limit: f32,
        first_step: f32,
        phi: impl Fn(f32) -> [f32; 2] + Copy,
    ) -> ([f32; 4], f64) {
        let masked = |mut g: [f64; 4]| {
            g[dims..].fill(0.0);
            g
        };
        let (mut score, g) = self.score_grad(f, &p, phi);
        let mut g = masked(g);
        let norm = g.iter().map(|v| v * v).sum::<f64>().sqrt();
        if norm <= 0.0 {
            return (p, score);
        }
        // Inverse Hessian of −S, started as a scaled identity that makes the first step
        // `first_step` long.
        let mut h = [[0f64; 4]; 4];
        for (i, row) in h.iter_mut().enumerate().take(dims) {
            row[i] = first_step as f64 / norm;
        }
        for _ in 0..ASCENT_ITERATIONS {
            let mut d = [0f64; 4];
            for i in 0..dims {
                d[i] = (0..dims).map(|j| h[i][j] * g[j]).sum();
            }
            // No step longer than the coarse cell that found the start (a far jump lands in
            // another basin).
            let len = d.iter().map(|v| v * v).sum::<f64>().sqrt();
            let cap = 2.0 * first_step as f64;
            if len > cap {
                d.iter_mut().for_each(|v| *v *= cap / len);
            }
            let slope: f64 = (0..dims).map(|i| g[i] * d[i]).sum();
            if slope <= 0.0 {
                break;
            }
            let mut alpha = 1.0f64;
            let mut accepted = None;
            for _ in 0..4 {
                let mut q = p;
                for i in 0..dims {
                    q[i] = (p[i] as f64 + alpha * d[i]).clamp(-limit as f64, limit as f64) as f32;
                }
                let (sq, gq) = self.score_grad(f, &q, phi);
                if sq >= score + 1e-4 * alpha * slope {
                    accepted = Some((q, sq, masked(gq)));
                    break;
                }
                alpha *= 0.5;
            }
            let Some((q, sq, gq)) = accepted else {
                break;
            };
            let step: Vec<f64> = (0..4).map(|i| (q[i] - p[i]) as f64).collect();
            // y = ∇(−S)(q) − ∇(−S)(p).
            let y: Vec<f64> = (0..4).map(|i| g[i] - gq[i]).collect();
            let sy: f64 = (0..dims).map(|i| step[i] * y[i]).sum();
            let moved = step.iter().fold(0f64, |m, v| m.max(v.abs()));
            (p, score, g) = (q, sq, gq);
            if moved < ASCENT_TOLERANCE as f64 {
                break;
            }
            if sy > 1e-12 {
                // H ← (I − ρ s yᵀ) H (I − ρ y sᵀ) + ρ s sᵀ.
                let rho = 1.0 / sy;
                let mut hy = [0f64; 4];
                for i in 0..dims {
                    hy[i] = (0..dims).map(|j| h[i][j] * y[j]).sum();
                }
                let yhy: f64 = (0..dims).map(|i| y[i] * hy[i]).sum();
                for i in 0..dims {
                    for j in 0..dims {
                        h[i][j] += -rho * (step[i] * hy[j] + hy[i] * step[j])
                            + (rho * rho * yhy + rho) * step[i] * step[j];
                    }
                }
            }
        }
        (p, score)
    }
}

/// The quadratic's parameters as displacements at two knot times `k1`, `k2` (normalised τ;
/// better conditioned than the polynomial's coefficients): `k2` the far end of the longer side
/// of t_ref, `k1` the other side's end (or half of `k2` when that side is short).
#[derive(Clone, Copy)]
struct Knots {
    k1: f32,
    k2: f32,
}

impl Knots {
    fn of(t: &[f32]) -> Self {
        let (lo, hi) = t
            .iter()
            .fold((0f32, 0f32), |(lo, hi), &t| (lo.min(t), hi.max(t)));
        let k2 = if hi >= -lo { 1.0 } else { -1.0 };
        let other = if k2 > 0.0 { lo } else { hi };
        let k1 = if other.abs() >= 0.25 { other } else { k2 / 2.0 };
        Knots { k1, k2 }
    }

    /// `d(τn) = K1·φ(τn)[0] + K2·φ(τn)[1]`.
    #[inline(always)]
    fn phi(&self, t: f32) -> [f32; 2] {
        let (k1, k2) = (self.k1, self.k2);
        let det = k1 * k2 * (k2 - k1);
        [k2 * t * (k2 - t) / det, k1 * t * (t - k1) / det]
    }

    /// The polynomial `(b, c)` of `d = b·τn + c·τn²` through knot displacements `p`.
    fn coeffs(&self, p: &[f32; 4]) -> ([f32; 2], [f32; 2]) {
        let (k1, k2) = (self.k1, self.k2);
        let det = k1 * k2 * (k2 - k1);
        let mut b = [0f32; 2];
        let mut c = [0f32; 2];
        for a in 0..2 {
            let (kk1, kk2) = (p[a], p[2 + a]);
            b[a] = (kk1 * k2 * k2 - kk2 * k1 * k1) / det;
            c[a] = (k1 * kk2 - k2 * kk1) / det;
        }
        (b, c)
    }
}

/// Adds the quadratic B-spline votes of an event at (`x`, `y`) displaced by `−d` to `grid`;
/// returns the top-left of its 3×3 cells and its offsets from the centre cell, or `None` when
/// it falls off the grid.
#[inline(always)]
fn vote(grid: &mut [f32], f: Frame, x: f32, y: f32, d: [f32; 2]) -> Option<(usize, f32, f32)> {
    let gx = (x - d[0] - f.ox) * f.inv;
    let gy = (y - d[1] - f.oy) * f.inv;
    // Nearest cell by truncation (no libm call on baseline x86-64; `round` is one): exact for
    // the cells that matter, which are ≥ 1.
    if !(gx >= 0.5 && gy >= 0.5) {
        return None;
    }
    // Through i32: a saturating f32 → i32 conversion is two instructions, f32 → usize a
    // branchy sequence (x86-64 has no unsigned conversion); a huge gx saturates and fails the
    // bound below.
    let (ix, iy) = ((gx + 0.5) as i32 as usize, (gy + 0.5) as i32 as usize);
    if !(ix + 1 < f.gw && iy + 1 < f.gh) {
        return None;
    }
    let (u, v) = (gx - ix as f32, gy - iy as f32);
    let (wx, wy) = (spline(u), spline(v));
    let base = (iy - 1) * f.gw + ix - 1;
    for (row, wyr) in rows3(grid, base, f.gw).into_iter().zip(wy) {
        for (g, wxc) in row.iter_mut().zip(wx) {
            *g += wxc * wyr;
        }
    }
    Some((base, u, v))
}

/// The three 3-cell rows of a vote's block at `base` (one bounds check for the block instead of
/// one per row).
#[inline(always)]
fn rows3(grid: &mut [f32], base: usize, gw: usize) -> [&mut [f32; 3]; 3] {
    let block = &mut grid[base..base + 2 * gw + 3];
    let (r0, rest) = block.split_at_mut(gw);
    let (r1, r2) = rest.split_at_mut(gw);
    [first3(r0), first3(r1), first3(r2)]
}

#[inline(always)]
fn first3(row: &mut [f32]) -> &mut [f32; 3] {
    (&mut row[..3])
        .try_into()
        .expect("a row of the block holds 3 cells")
}

/// `Σ w²` of [`spline`]'s three weights, in closed form: `19/32 − ¾u² + 3/2·u⁴`.
#[inline(always)]
fn spline_energy(u: f32) -> f32 {
    let u2 = u * u;
    19.0 / 32.0 + u2 * (1.5 * u2 - 0.75)
}

/// Derivatives of [`spline`]'s weights with respect to `u`.
#[inline(always)]
fn spline_derivative(u: f32) -> [f32; 3] {
    [-(0.5 - u), -2.0 * u, 0.5 + u]
}

/// Quadratic B-spline weights of the cells at −1, 0, +1 for an offset `u` ∈ [−½, ½].
#[inline(always)]
fn spline(u: f32) -> [f32; 3] {
    [
        0.5 * (0.5 - u) * (0.5 - u),
        0.75 - u * u,
        0.5 * (0.5 + u) * (0.5 + u),
    ]
}

/// How many standard deviations of chance `score` lies above `zero` (see [`Estimator::judge`]):
/// the difference of two compound-Poisson scores has variance at most
/// `PAIR_OVERLAP × (score + zero)`; one pair's worth is the floor, so that a handful of events
/// cannot be significant.
pub(crate) fn significance(score: f64, zero: f64) -> f64 {
    let var = PAIR_OVERLAP * (score.max(0.0) + zero.max(0.0)).max(PAIR_OVERLAP);
    (score - zero) / var.sqrt()
}

fn norm(v: [f32; 2]) -> f32 {
    v[0] * v[0] + v[1] * v[1]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Events of a tile, owned: x, y, τ (ms).
    struct OwnedEvents(Vec<f32>, Vec<f32>, Vec<f32>);

    impl OwnedEvents {
        fn tile(&self) -> TileEvents<'_> {
            TileEvents {
                x: &self.0,
                y: &self.1,
                tau_ms: &self.2,
            }
        }
    }

    /// Points on three vertical and three diagonal lines, moving along `traj` for 4 ms.
    fn edge_events(traj: impl Fn(f32) -> [f32; 2]) -> OwnedEvents {
        let lines = [
            ((4.0, 0.0), (0.0, 1.0)),
            ((12.0, 0.0), (0.0, 1.0)),
            ((20.0, 0.0), (0.0, 1.0)),
            ((3.0, 3.0), (0.7, 0.7)),
            ((9.0, 17.0), (0.7, -0.7)),
            ((6.0, 9.0), (0.9, 0.3)),
        ];
        let (mut x, mut y, mut t) = (Vec::new(), Vec::new(), Vec::new());
        for k in 0..200 {
            let tau = k as f32 / 199.0 * 4.0;
            let d = traj(tau);
            for (e, ((bx, by), (dx, dy))) in lines.iter().enumerate() {
                let along = ((k * 7 + e * 13) % 24) as f32;
                x.push(bx + dx * along + d[0]);
                y.push(by + dy * along + d[1]);
                t.push(tau);
            }
        }
        OwnedEvents(x, y, t)
    }

    #[test]
    fn recovers_constant_and_accelerating_motion() {
        let mut est = Estimator::default();
        let bounds = (0.0, 0.0, 32.0, 32.0);
        let truth = Trajectory {
            b: [1.5, -0.75],
            c: [0.0, 0.0],
        };
        let edge = edge_events(|tau| truth.at(tau));
        let ev = edge.tile();
        let got = est
            .estimate(&ev, bounds, 12.0, Model::Constant, 10_000, None)
            .trajectory;
        let d = got.at(4.0);
        assert!(
            (d[0] - 6.0).abs() < 0.3 && (d[1] + 3.0).abs() < 0.3,
            "{got:?}"
        );

        let truth = Trajectory {
            b: [0.5, 0.25],
            c: [0.5, -0.2],
        };
        let edge = edge_events(|tau| truth.at(tau));
        let ev = edge.tile();
        let q = est
            .estimate(&ev, bounds, 12.0, Model::Quadratic, 10_000, None)
            .trajectory;
        for tau in [1.0, 2.0, 4.0] {
            let (a, b) = (q.at(tau), truth.at(tau));
            assert!(
                (a[0] - b[0]).abs() < 0.35 && (a[1] - b[1]).abs() < 0.35,
                "τ {tau}: {q:?}"
            );
        }
        // The constant model cannot follow the bend: it misses the midpoint.
        let c = est
            .estimate(&ev, bounds, 12.0, Model::Constant, 10_000, None)
            .trajectory;
        let (a, b) = (c.at(2.0), truth.at(2.0));
        assert!((a[0] - b[0]).abs() > 0.5, "{c:?}");
    }

    #[test]
    fn spline_energy_is_the_sum_of_squared_weights() {
        for i in 0..=20 {
            let u = -0.5 + i as f32 / 20.0;
            let direct: f32 = spline(u).iter().map(|w| w * w).sum();
            assert!((spline_energy(u) - direct).abs() < 1e-6, "u {u}");
        }
    }

    #[test]
    fn objective_gradient_matches_central_differences() {
        let truth = Trajectory {
            b: [0.5, 0.25],
            c: [0.5, -0.2],
        };
        let edge = edge_events(|tau| truth.at(tau));
        let ev = edge.tile();
        let mut est = Estimator::default();
        let tau_max = est.load(&ev, 10_000).unwrap();
        let (k1, k2) = (0.5f32, 1.0f32);
        let det = k1 * k2 * (k2 - k1);
        let phi = move |t: f32| [k2 * t * (k2 - t) / det, k1 * t * (t - k1) / det];
        let displacement = |p: &[f32; 4], t: f32| {
            let b = phi(t);
            [p[0] * b[0] + p[2] * b[1], p[1] * b[0] + p[3] * b[1]]
        };
        assert!(tau_max > 0.0);
        for cell in [1.0f32, 2.0] {
            let f = Frame::new((0.0, 0.0, 32.0, 32.0), 12.0, cell);
            // Off the optimum, where the gradient is large, and near it.
            for p in [[0.3f32, -0.7, 1.9, 0.4], [1.2, 0.2, 3.0, 0.6]] {
                let (score, grad) = est.score_grad(f, &p, phi);
                let direct = est.score(f, |t| displacement(&p, t));
                assert!(
                    (score - direct).abs() <= 1e-3 * direct.abs(),
                    "{score} vs {direct}"
                );
                let h = 1e-2f32;
                for k in 0..4 {
                    let (mut hi, mut lo) = (p, p);
                    hi[k] += h;
                    lo[k] -= h;
                    let d = (est.score(f, |t| displacement(&hi, t))
                        - est.score(f, |t| displacement(&lo, t)))
                        / (2.0 * h as f64);
                    let scale = grad.iter().fold(1.0f64, |m, g| m.max(g.abs()));
                    assert!(
                        (grad[k] - d).abs() <= 0.01 * scale,
                        "cell {cell}, p {p:?}, ∂{k}: analytic {} vs differences {d}",
                        grad[k]
                    );
                }
            }
        }
    }
}
