//! [`EventSimulator`]: a whole sensor of pixel models (`pixel.rs`), advanced frame by frame
//! in parallel, with time-sorted, deterministic output.
use evshutter_rig::{EventBuffer, Geometry};
use rayon::prelude::*;

use super::config::{EventSimConfig, MIN_THRESHOLD};
use super::error::EventSimError;
use super::log::log_row;
use super::pixel::{self, Interval, Pixel, RawEvent, NEVER};
use super::random::{exponential_wait_us, normal, pixel_stream, Stream};
use crate::image::FloatImage;
use crate::synthetic::SplitMix64;

/// Rows per parallel work item: enough pixels (≥ 5 000 at VGA) to amortise scheduling, and
/// enough items (90 at 720 rows) to balance two to sixteen threads. The output does not depend
/// on it.
const CHUNK_ROWS: usize = 8;

/// Largest sensor side: EVT formats address 11-bit coordinates.
const MAX_SIDE: usize = 2048;

/// An ESIM-style event camera simulator.
///
/// Call [`reset`](Self::reset) with the first frame, then [`advance`](Self::advance) with each
/// later frame: the events between two frames are those of log intensity linearly
/// interpolated in time between them, at the exact crossing times rounded to 1 µs. Frames are
/// linear light; sample them densely enough that linear interpolation holds (the adaptive
/// driver [`simulate_adaptive`](super::simulate_adaptive) does that for you).
///
/// Output of one `advance` is sorted by time, then row, then column (a pixel's events at one µs
/// in the order they happened), and appended after everything earlier, so the whole stream is
/// time-sorted and fits [`evshutter_rig::sequence::SequenceWriter::write_events`] directly.
///
/// Pixel state is kept in columns, and the columns a config does not need (per-pixel
/// thresholds without mismatch, leak rates without leak, shot times without shot noise, event
/// times without a refractory period) are empty: the common step of a pixel that does not fire
/// then reads only its new log intensity and its reference.
pub struct EventSimulator {
    width: usize,
    height: usize,
    config: EventSimConfig,
    /// Reference level per pixel (log units); f64 so that hours of leak and millions of events
    /// do not drift it.
    ref_log: Vec<f64>,
    /// Time of each pixel's last event, for the refractory period; empty without one.
    last_event_us: Vec<i64>,
    /// (ON, OFF) thresholds per pixel; empty without mismatch.
    thresholds: Vec<[f32; 2]>,
    /// Reference drift per pixel, log units per µs; empty without leak.
    leak_per_us: Vec<f32>,
    /// Next shot-noise time per pixel; empty without shot noise.
    next_shot_us: Vec<i64>,
    /// Noise stream per pixel (leak phase, shot noise); empty without either.
    rng: Vec<SplitMix64>,
    /// Log intensity of the last frame.
    log_prev: Vec<f32>,
    time_us: Option<i64>,
    log_scratch: Vec<f32>,
    chunk_events: Vec<Vec<RawEvent>>,
}

impl EventSimulator {
    /// A sensor of `width × height` pixels (at most 2048 per side). Per-pixel thresholds and
    /// leak rates are drawn here from `config.seed`.
    pub fn new(width: usize, height: usize, config: EventSimConfig) -> Result<Self, EventSimError> {
        config.validate()?;
        if width == 0 || height == 0 {
            return Err(EventSimError::Geometry {
                width,
                height,
                reason: "is empty",
            });
        }
        if width > MAX_SIDE || height > MAX_SIDE {
            return Err(EventSimError::Geometry {
                width,
                height,
                reason: "exceeds 2048 pixels per side (EVT formats address 11-bit coordinates)",
            });
        }
        let n = width * height;
        let mismatch: Vec<([f32; 2], f32)> = if config.threshold_sigma > 0.0 || config.leak_hz > 0.0
        {
            (0..n)
                .into_par_iter()
                .map(|i| pixel_mismatch(&config, i))
                .collect()
        } else {
            Vec::new()
        };
        let thresholds = if config.threshold_sigma > 0.0 {
            mismatch.iter().map(|m| m.0).collect()
        } else {
            Vec::new()
        };
        let leak_per_us = if config.leak_hz > 0.0 {
            mismatch.iter().map(|m| m.1).collect()
        } else {
            Vec::new()
        };
        let noise = config.leak_hz > 0.0 || config.shot_noise_hz > 0.0;
        let rng = if noise {
            (0..n)
                .into_par_iter()
                .map(|i| pixel_stream(config.seed, Stream::Noise, i))
                .collect()
        } else {
            Vec::new()
        };
        let next_shot_us = if config.shot_noise_hz > 0.0 {
            vec![i64::MAX; n]
        } else {
            Vec::new()
        };
        let last_event_us = if config.refractory_us > 0 {
            vec![NEVER; n]
        } else {
            Vec::new()
        };
        Ok(Self {
            width,
            height,
            config,
            ref_log: vec![0.0; n],
            last_event_us,
            thresholds,
            leak_per_us,
            next_shot_us,
            rng,
            log_prev: vec![0.0; n],
            time_us: None,
            log_scratch: Vec::new(),
            chunk_events: Vec::new(),
        })
    }

    /// A Prophesee Gen4 (1280 × 720) sensor.
    pub fn gen4(config: EventSimConfig) -> Result<Self, EventSimError> {
        let g = super::GEN4_GEOMETRY;
        Self::new(g.width as usize, g.height as usize, config)
    }

    pub fn width(&self) -> usize {
        self.width
    }

    pub fn height(&self) -> usize {
        self.height
    }

    pub fn geometry(&self) -> Geometry {
        Geometry::new(self.width as u16, self.height as u16)
    }

    pub fn config(&self) -> &EventSimConfig {
        &self.config
    }

    /// Time of the last frame (`None` before the first reset).
    pub fn time_us(&self) -> Option<i64> {
        self.time_us
    }

    /// The (ON, OFF) thresholds of pixel (x, y) after mismatch.
    pub fn thresholds(&self, x: usize, y: usize) -> (f64, f64) {
        match self.thresholds.get(y * self.width + x) {
            Some(&[p, n]) => (p as f64, n as f64),
            None => (
                self.config.contrast_pos as f32 as f64,
                self.config.contrast_neg as f32 as f64,
            ),
        }
    }

    /// The reference level of pixel (x, y), log units (for diagnostics and tests).
    pub fn reference_log(&self, x: usize, y: usize) -> f64 {
        self.ref_log[y * self.width + x]
    }

    /// Starts (or restarts) the simulation at `t_us`: every pixel's reference becomes its log
    /// intensity in `luma` (1 channel, or 3 channels reduced to luminance).
    pub fn reset(&mut self, t_us: i64, luma: &FloatImage) -> Result<(), EventSimError> {
        let mut log = std::mem::take(&mut self.log_scratch);
        let result = self.log_frame(t_us, luma, &mut log).map(|()| {
            self.reset_log(t_us, &mut log);
        });
        self.log_scratch = log;
        result
    }

    /// Advances to the frame `luma` at `t_us` (after the previous frame), appending the events
    /// in between to `out`; returns how many were appended.
    pub fn advance(
        &mut self,
        t_us: i64,
        luma: &FloatImage,
        out: &mut EventBuffer,
    ) -> Result<usize, EventSimError> {
        let mut log = std::mem::take(&mut self.log_scratch);
        let result = self
            .log_frame(t_us, luma, &mut log)
            .and_then(|()| self.advance_log(t_us, &mut log, out));
        self.log_scratch = log;
        result
    }

    /// Log intensity of `luma` into `dst` (one value per pixel), refusing wrong sizes and
    /// non-finite values before any state changes.
    pub(crate) fn log_frame(
        &self,
        t_us: i64,
        luma: &FloatImage,
        dst: &mut Vec<f32>,
    ) -> Result<(), EventSimError> {
        let (w, h, channels) = luma.dims();
        if w != self.width || h != self.height {
            return Err(EventSimError::FrameSize {
                t_us,
                width: self.width,
                height: self.height,
                got_width: w,
                got_height: h,
            });
        }
        dst.resize(w * h, 0.0);
        let eps = self.config.log_eps as f32;
        let bad = dst
            .par_chunks_mut(w)
            .enumerate()
            .find_map_first(|(y, row)| {
                log_row(luma.row(y), channels, eps, row).map(|(x, value)| (x, y, value))
            });
        match bad {
            Some((x, y, value)) => Err(EventSimError::NonFinite { t_us, x, y, value }),
            None => Ok(()),
        }
    }

    /// Resets to the log frame `log`, which becomes the simulator's; `log` gets the old one.
    pub(crate) fn reset_log(&mut self, t_us: i64, log: &mut Vec<f32>) {
        std::mem::swap(&mut self.log_prev, log);
        let log = &self.log_prev;
        self.ref_log
            .par_iter_mut()
            .zip(log.par_iter())
            .for_each(|(r, &l)| *r = l as f64);
        self.last_event_us.par_iter_mut().for_each(|t| *t = NEVER);
        if !self.leak_per_us.is_empty() {
            // A random phase below the level, so leak events of different pixels are not
            // synchronised (v2e does the same).
            let uniform_thresholds = self.config.contrast_pos;
            let thresholds = &self.thresholds;
            self.ref_log
                .par_iter_mut()
                .zip(self.rng.par_iter_mut())
                .enumerate()
                .for_each(|(i, (r, rng))| {
                    let c_pos = thresholds
                        .get(i)
                        .map_or(uniform_thresholds, |t| t[0] as f64);
                    *r -= rng.next_f64() * c_pos;
                });
        }
        let shot = self.config.shot_noise_hz * 1e-6;
        self.next_shot_us
            .par_iter_mut()
            .zip(self.rng.par_iter_mut())
            .for_each(|(next, rng)| *next = t_us.saturating_add(exponential_wait_us(rng, shot)));
        self.time_us = Some(t_us);
    }

    /// Largest |Δ log intensity| of any pixel between the last frame and `log`.
    pub(crate) fn max_log_change(&self, log: &[f32]) -> f32 {
        self.log_prev
            .par_chunks(self.width * CHUNK_ROWS)
            .zip(log.par_chunks(self.width * CHUNK_ROWS))
            .map(|(prev, cur)| {
                prev.iter()
                    .zip(cur)
                    .fold(0.0f32, |m, (&p, &c)| m.max((c - p).abs()))
            })
            .reduce(|| 0.0, f32::max)
    }

    /// Advances to the log frame `log` at `t_us`, which becomes the simulator's; `log` gets the
    /// old one (so callers recycle buffers instead of copying frames).
    pub(crate) fn advance_log(
        &mut self,
        t_us: i64,
        log: &mut Vec<f32>,
        out: &mut EventBuffer,
    ) -> Result<usize, EventSimError> {
        let t_prev = self.time_us.ok_or(EventSimError::NotReset { t_us })?;
        if t_us <= t_prev {
            return Err(EventSimError::TimeNotIncreasing {
                t_us,
                previous_us: t_prev,
            });
        }
        if t_us.checked_sub(t_prev).is_none() {
            return Err(EventSimError::TimeOverflow {
                t_us,
                previous_us: t_prev,
            });
        }
        let iv = Interval::new(
            t_prev,
            t_us,
            self.config.refractory_us,
            self.config.shot_noise_hz * 1e-6,
        );
        // Chosen before the columns are lent out to the chunks.
        let kernel = match (
            !self.thresholds.is_empty(),
            !self.leak_per_us.is_empty(),
            !self.next_shot_us.is_empty(),
        ) {
            (false, false, false) => run_chunk::<false, false, false>,
            (false, false, true) => run_chunk::<false, false, true>,
            (false, true, false) => run_chunk::<false, true, false>,
            (false, true, true) => run_chunk::<false, true, true>,
            (true, false, false) => run_chunk::<true, false, false>,
            (true, false, true) => run_chunk::<true, false, true>,
            (true, true, false) => run_chunk::<true, true, false>,
            (true, true, true) => run_chunk::<true, true, true>,
        };
        let w = self.width;
        let size = w * CHUNK_ROWS;
        let n = self.ref_log.len().div_ceil(size);
        self.chunk_events.resize_with(n, Vec::new);
        let chunks: Vec<Chunk<'_>> = split_mut(&mut self.ref_log, size, n)
            .into_iter()
            .zip(split_mut(&mut self.last_event_us, size, n))
            .zip(split_mut(&mut self.next_shot_us, size, n))
            .zip(split_mut(&mut self.rng, size, n))
            .zip(split(&self.thresholds, size, n))
            .zip(split(&self.leak_per_us, size, n))
            .zip(self.log_prev.chunks(size).zip(log.chunks(size)))
            .zip(self.chunk_events.iter_mut())
            .enumerate()
            .map(
                |(c, (((((((ref_log, last), shot), rng), thr), leak), (prev, cur)), events))| {
                    Chunk {
                        y0: c * CHUNK_ROWS,
                        width: w,
                        ref_log,
                        last_event_us: last,
                        next_shot_us: shot,
                        rng,
                        thresholds: thr,
                        leak_per_us: leak,
                        log_prev: prev,
                        log_cur: cur,
                        events,
                    }
                },
            )
            .collect();
        let uniform = (
            self.config.contrast_pos as f32 as f64,
            self.config.contrast_neg as f32 as f64,
        );
        chunks
            .into_par_iter()
            .for_each(|chunk| kernel(chunk, &iv, uniform));
        std::mem::swap(&mut self.log_prev, log);
        self.time_us = Some(t_us);
        Ok(place_sorted(&mut self.chunk_events, t_prev, t_us, out))
    }
}

/// `CHUNK_ROWS` rows of every pixel column, for one parallel work item. Columns a config does
/// not use are empty slices.
struct Chunk<'a> {
    y0: usize,
    width: usize,
    ref_log: &'a mut [f64],
    last_event_us: &'a mut [i64],
    next_shot_us: &'a mut [i64],
    rng: &'a mut [SplitMix64],
    thresholds: &'a [[f32; 2]],
    leak_per_us: &'a [f32],
    log_prev: &'a [f32],
    log_cur: &'a [f32],
    events: &'a mut Vec<RawEvent>,
}

/// `n` chunks of `size` elements of `v`, or `n` empty slices when `v` is an unused column.
fn split_mut<T>(v: &mut [T], size: usize, n: usize) -> Vec<&mut [T]> {
    if v.is_empty() {
        (0..n).map(|_| Default::default()).collect()
    } else {
        v.chunks_mut(size).collect()
    }
}

fn split<T>(v: &[T], size: usize, n: usize) -> Vec<&[T]> {
    if v.is_empty() {
        vec![&[]; n]
    } else {
        v.chunks(size).collect()
    }
}

/// One chunk of one step, specialised on which columns exist so the loop over pixels that do
/// not fire carries no dead loads or branches.
fn run_chunk<const MISMATCH: bool, const LEAK: bool, const SHOT: bool>(
    ch: Chunk<'_>,
    iv: &Interval,
    uniform: (f64, f64),
) {
    ch.events.clear();
    for i in 0..ch.ref_log.len() {
        let (c_pos, c_neg) = if MISMATCH {
            let [p, n] = ch.thresholds[i];
            (p as f64, n as f64)
        } else {
            uniform
        };
        let leak = if LEAK { ch.leak_per_us[i] as f64 } else { 0.0 };
        let log_b = ch.log_cur[i] as f64;
        let ref_b = ch.ref_log[i] - leak * iv.dt;
        let d_b = log_b - ref_b;
        let shot_due = SHOT && ch.next_shot_us[i] <= iv.t_b;
        if !shot_due && d_b < c_pos && d_b > -c_neg {
            // D was inside the band at t_a and is at t_b, and it is linear in between.
            if LEAK {
                ch.ref_log[i] = ref_b;
            }
            continue;
        }
        let mut px = Pixel {
            ref_log: ch.ref_log[i],
            log_a: ch.log_prev[i] as f64,
            log_b,
            c_pos,
            c_neg,
            leak_per_us: leak,
            last_event_us: ch.last_event_us.get(i).copied().unwrap_or(NEVER),
            next_shot_us: if SHOT { ch.next_shot_us[i] } else { i64::MAX },
        };
        let at = ((i % ch.width) as u16, (ch.y0 + i / ch.width) as u16);
        let rng = if SHOT { ch.rng.get_mut(i) } else { None };
        pixel::step(&mut px, rng, iv, at, ch.events);
        ch.ref_log[i] = px.ref_log;
        if let Some(last) = ch.last_event_us.get_mut(i) {
            *last = px.last_event_us;
        }
        if SHOT {
            ch.next_shot_us[i] = px.next_shot_us;
        }
    }
}

/// Thresholds and leak rate of one pixel from its mismatch stream.
fn pixel_mismatch(config: &EventSimConfig, index: usize) -> ([f32; 2], f32) {
    let mut rng = pixel_stream(config.seed, Stream::Mismatch, index);
    let sigma = config.threshold_sigma;
    let mut threshold = |nominal: f64| {
        if sigma > 0.0 {
            (nominal + sigma * normal(&mut rng)).max(MIN_THRESHOLD)
        } else {
            nominal
        }
    };
    let c_pos = threshold(config.contrast_pos);
    let c_neg = threshold(config.contrast_neg);
    let leak_hz = if config.leak_hz > 0.0 {
        config.leak_hz * 10f64.powf(0.1 * normal(&mut rng))
    } else {
        0.0
    };
    (
        [c_pos as f32, c_neg as f32],
        (leak_hz * 1e-6 * c_pos) as f32,
    )
}

/// Sorts one chunk's events stably by time: a counting sort over the interval's microseconds
/// when it is short against the number of events (the usual frame step), a comparison sort
/// otherwise (hours-long steps).
fn sort_by_time(events: &mut Vec<RawEvent>, t_a: i64, t_b: i64) {
    let span = (t_b - t_a) as u64 + 1;
    if events.len() < 64 || span > 4 * events.len() as u64 {
        events.sort_by_key(|e| e.t);
        return;
    }
    let mut starts = vec![0u32; span as usize + 1];
    for e in events.iter() {
        starts[(e.t - t_a) as usize + 1] += 1;
    }
    for i in 1..starts.len() {
        starts[i] += starts[i - 1];
    }
    let mut sorted = vec![events[0]; events.len()];
    for e in events.iter() {
        let slot = &mut starts[(e.t - t_a) as usize];
        sorted[*slot as usize] = *e;
        *slot += 1;
    }
    *events = sorted;
}

/// Appends the events of all chunks to `out` sorted by time, then row, then column.
///
/// Chunks hold rows in order and each row its pixels in order, so sorting each chunk stably by
/// time and then merging the chunks by time (ties in chunk order) gives (t, y, x) order, and a
/// pixel's events at one µs stay in the order they happened. The merge runs in parallel over
/// time ranges, each writing its own contiguous part of the output.
fn place_sorted(chunks: &mut [Vec<RawEvent>], t_a: i64, t_b: i64, out: &mut EventBuffer) -> usize {
    let n: usize = chunks.iter().map(Vec::len).sum();
    if n == 0 {
        return 0;
    }
    chunks
        .par_iter_mut()
        .for_each(|c| sort_by_time(c, t_a, t_b));
    // Event times lie in [t_a, t_b]; part r covers [bounds[r], bounds[r + 1]).
    let parts = (rayon::current_num_threads() * 4)
        .min(n.div_ceil(2048))
        .max(1);
    let span = (t_b - t_a) as i128 + 1;
    let bounds: Vec<i64> = (0..=parts)
        .map(|r| (t_a as i128 + span * r as i128 / parts as i128) as i64)
        .collect();
    // cuts[c][r]: index of chunk c's first event at or after bounds[r].
    let cuts: Vec<Vec<usize>> = chunks
        .iter()
        .map(|c| {
            bounds
                .iter()
                .map(|&b| c.partition_point(|e| e.t < b))
                .collect()
        })
        .collect();
    let base = out.len();
    out.x.resize(base + n, 0);
    out.y.resize(base + n, 0);
    out.t.resize(base + n, 0);
    out.on.resize(base + n, false);
    let mut regions = Vec::with_capacity(parts);
    let (mut xs, mut ys) = (&mut out.x[base..], &mut out.y[base..]);
    let (mut ts, mut ons) = (&mut out.t[base..], &mut out.on[base..]);
    for r in 0..parts {
        let size: usize = cuts.iter().map(|c| c[r + 1] - c[r]).sum();
        let (x, xr) = std::mem::take(&mut xs).split_at_mut(size);
        let (y, yr) = std::mem::take(&mut ys).split_at_mut(size);
        let (t, tr) = std::mem::take(&mut ts).split_at_mut(size);
        let (on, onr) = std::mem::take(&mut ons).split_at_mut(size);
        (xs, ys, ts, ons) = (xr, yr, tr, onr);
        regions.push((r, x, y, t, on));
    }
    let chunks: &[Vec<RawEvent>] = chunks;
    regions.into_par_iter().for_each(|(r, x, y, t, on)| {
        // Cursors of the chunks with events in this part.
        let mut active: Vec<(usize, usize, usize)> = cuts
            .iter()
            .enumerate()
            .filter(|(_, cut)| cut[r] < cut[r + 1])
            .map(|(c, cut)| (c, cut[r], cut[r + 1]))
            .collect();
        let mut pos = 0;
        while !active.is_empty() {
            let now = active
                .iter()
                .map(|&(c, i, _)| chunks[c][i].t)
                .min()
                .unwrap_or(i64::MAX);
            for (c, i, end) in active.iter_mut() {
                let events = &chunks[*c];
                while *i < *end && events[*i].t == now {
                    let e = events[*i];
                    (x[pos], y[pos], t[pos], on[pos]) = (e.x, e.y, e.t, e.on);
                    pos += 1;
                    *i += 1;
                }
            }
            active.retain(|&(_, i, end)| i < end);
        }
    });
    n
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn place_sorted_orders_by_time_then_row_then_column() {
        let ev = |t, x, y| RawEvent { t, x, y, on: true };
        let chunks = vec![
            vec![ev(105, 3, 0), ev(101, 5, 0), ev(105, 1, 1)],
            vec![ev(100, 0, 8), ev(105, 0, 8), ev(101, 2, 9)],
        ];
        let expected_t = [100, 101, 101, 105, 105, 105];
        let expected_yx = [(8, 0), (0, 5), (9, 2), (0, 3), (1, 1), (8, 0)];
        // A short interval and an hours-long one (parts of the merge far apart) agree.
        for t_b in [110, 10_000_000_000] {
            let mut out = EventBuffer::new();
            out.push(9, 9, 99, false);
            let n = place_sorted(&mut chunks.clone(), 100, t_b, &mut out);
            assert_eq!(n, 6);
            assert_eq!(&out.t[1..], &expected_t[..]);
            let yx: Vec<(u16, u16)> = (1..7).map(|i| (out.y[i], out.x[i])).collect();
            assert_eq!(yx, expected_yx);
        }
    }

    #[test]
    fn parallel_merge_equals_a_stable_sort_of_the_concatenation() {
        // 60 000 events in 40 chunks, some empty, times clustered and spread: the merge runs in
        // many parts, and must give exactly the stable sort by time of the chunks in order.
        let mut rng = SplitMix64::new(5);
        for (t_a, span) in [(1000i64, 999u64), (1i64 << 40, 7_200_000_000)] {
            let chunks: Vec<Vec<RawEvent>> = (0..40)
                .map(|c| {
                    let n = if c % 7 == 3 { 0 } else { 1500 };
                    (0..n)
                        .map(|i| RawEvent {
                            t: t_a + 1 + rng.below(if i % 3 == 0 { 10 } else { span }) as i64,
                            x: (i % 100) as u16,
                            y: (c * 8 + i / 200) as u16,
                            on: rng.below(2) == 1,
                        })
                        .collect()
                })
                .collect();
            let mut expected: Vec<RawEvent> = chunks.iter().flatten().copied().collect();
            expected.sort_by_key(|e| e.t);
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(4)
                .build()
                .unwrap();
            let mut out = EventBuffer::new();
            let n = pool
                .install(|| place_sorted(&mut chunks.clone(), t_a, t_a + span as i64, &mut out));
            assert_eq!(n, expected.len());
            let got: Vec<RawEvent> = (0..n)
                .map(|i| RawEvent {
                    t: out.t[i],
                    x: out.x[i],
                    y: out.y[i],
                    on: out.on[i],
                })
                .collect();
            assert!(
                got == expected,
                "merge differs from the stable sort (t_a {t_a})"
            );
        }
    }

    #[test]
    fn mismatch_is_fixed_per_seed_and_clamped() {
        let config = EventSimConfig {
            threshold_sigma: 0.5,
            ..EventSimConfig::clean().with_seed(3)
        };
        let a = EventSimulator::new(64, 32, config.clone()).unwrap();
        let b = EventSimulator::new(64, 32, config.clone()).unwrap();
        let c = EventSimulator::new(64, 32, config.with_seed(4)).unwrap();
        let th = |s: &EventSimulator| -> Vec<(f64, f64)> {
            (0..32 * 64).map(|i| s.thresholds(i % 64, i / 64)).collect()
        };
        assert_eq!(th(&a), th(&b));
        assert_ne!(th(&a), th(&c));
        assert!(th(&a).iter().all(|&(p, n)| p >= 0.0099 && n >= 0.0099));
        // σ = 0.5 around 0.2 clamps about a third of the thresholds to the minimum.
        let clamped = th(&a).iter().filter(|&&(p, _)| p < 0.0101).count();
        assert!((500..900).contains(&clamped), "{clamped} clamped");
    }

    #[test]
    fn mismatch_has_the_configured_spread() {
        let config = EventSimConfig::noisy();
        let s = EventSimulator::new(200, 100, config).unwrap();
        let n = 200 * 100;
        let values: Vec<f64> = (0..n).map(|i| s.thresholds(i % 200, i / 200).0).collect();
        let mean = values.iter().sum::<f64>() / n as f64;
        let sd = (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64).sqrt();
        assert!((mean - 0.2).abs() < 0.002, "mean {mean}");
        assert!((sd - 0.03).abs() < 0.002, "σ {sd}");
    }

    #[test]
    fn bad_sizes_and_times_are_refused() {
        assert!(matches!(
            EventSimulator::new(0, 5, EventSimConfig::clean()),
            Err(EventSimError::Geometry { .. })
        ));
        assert!(matches!(
            EventSimulator::new(4096, 5, EventSimConfig::clean()),
            Err(EventSimError::Geometry { .. })
        ));
        let mut s = EventSimulator::new(4, 3, EventSimConfig::clean()).unwrap();
        let frame = FloatImage::filled(4, 3, 1, 0.5).unwrap();
        let mut out = EventBuffer::new();
        assert!(matches!(
            s.advance(10, &frame, &mut out),
            Err(EventSimError::NotReset { .. })
        ));
        s.reset(10, &frame).unwrap();
        assert!(matches!(
            s.advance(10, &frame, &mut out),
            Err(EventSimError::TimeNotIncreasing { .. })
        ));
        let small = FloatImage::filled(3, 3, 1, 0.5).unwrap();
        let err = s.advance(20, &small, &mut out).unwrap_err();
        assert!(err.to_string().contains("3x3"), "{err}");
        let mut nan = frame.clone();
        nan.pixel_mut(2, 1)[0] = f32::NAN;
        let err = s.advance(20, &nan, &mut out).unwrap_err();
        assert!(
            matches!(
                err,
                EventSimError::NonFinite {
                    x: 2,
                    y: 1,
                    t_us: 20,
                    ..
                }
            ),
            "{err}"
        );
        // A refused frame changes nothing: the next good frame continues from t = 10.
        assert_eq!(s.time_us(), Some(10));
        s.advance(20, &frame, &mut out).unwrap();
        assert_eq!(s.time_us(), Some(20));
        let mut s = EventSimulator::new(4, 3, EventSimConfig::clean()).unwrap();
        s.reset(i64::MIN + 5, &frame).unwrap();
        assert!(matches!(
            s.advance(i64::MAX, &frame, &mut out),
            Err(EventSimError::TimeOverflow { .. })
        ));
    }
}
