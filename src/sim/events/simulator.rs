//! [`EventSimulator`]: a whole sensor of [`pixel`](super::pixel) models, advanced frame by frame
//! in parallel, with time-sorted, deterministic output.
use evshutter_rig::{EventBuffer, Geometry};
use rayon::prelude::*;

use super::config::{EventSimConfig, MIN_THRESHOLD};
use super::error::EventSimError;
use super::log::log_row;
use super::pixel::{self, Interval, PixelState, RawEvent, NEVER};
use super::random::{normal, pixel_stream, Stream};
use crate::image::FloatImage;

/// Rows per parallel work item: enough pixels (≥ 5 000 at VGA) to amortise scheduling, and
/// enough items (90 at 720 rows) to balance two to sixteen threads. The output does not depend
/// on it.
const CHUNK_ROWS: usize = 8;

/// Largest interval (µs) whose events are placed by a counting sort over its microseconds;
/// longer intervals (hours-long steps) use a stable comparison sort instead.
const COUNTING_SORT_MAX_SPAN: usize = 1 << 22;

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
pub struct EventSimulator {
    width: usize,
    height: usize,
    config: EventSimConfig,
    pixels: Vec<PixelState>,
    time_us: Option<i64>,
    log_scratch: Vec<f32>,
    chunk_events: Vec<Vec<RawEvent>>,
    counts: Vec<usize>,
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
        let pixels = (0..width * height)
            .into_par_iter()
            .map(|i| initial_pixel(&config, i))
            .collect();
        Ok(Self {
            width,
            height,
            config,
            pixels,
            time_us: None,
            log_scratch: Vec::new(),
            chunk_events: Vec::new(),
            counts: Vec::new(),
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
        let p = &self.pixels[y * self.width + x];
        (p.c_pos as f64, p.c_neg as f64)
    }

    /// The reference level of pixel (x, y), log units (for diagnostics and tests).
    pub fn reference_log(&self, x: usize, y: usize) -> f64 {
        self.pixels[y * self.width + x].ref_log
    }

    /// Starts (or restarts) the simulation at `t_us`: every pixel's reference becomes its log
    /// intensity in `luma` (1 channel, or 3 channels reduced to luminance).
    pub fn reset(&mut self, t_us: i64, luma: &FloatImage) -> Result<(), EventSimError> {
        let mut log = std::mem::take(&mut self.log_scratch);
        let result = self.log_frame(t_us, luma, &mut log).map(|()| {
            self.reset_log(t_us, &log);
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
            .and_then(|()| self.advance_log(t_us, &log, out));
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

    pub(crate) fn reset_log(&mut self, t_us: i64, log: &[f32]) {
        let shot = self.config.shot_noise_hz * 1e-6;
        self.pixels
            .par_iter_mut()
            .zip(log.par_iter())
            .for_each(|(p, &l)| pixel::reset(p, l, t_us, shot));
        self.time_us = Some(t_us);
    }

    /// Largest |Δ log intensity| of any pixel between the last frame and `log`.
    pub(crate) fn max_log_change(&self, log: &[f32]) -> f32 {
        self.pixels
            .par_chunks(self.width * CHUNK_ROWS)
            .zip(log.par_chunks(self.width * CHUNK_ROWS))
            .map(|(px, lg)| {
                px.iter()
                    .zip(lg)
                    .fold(0.0f32, |m, (p, &l)| m.max((l - p.log_prev).abs()))
            })
            .reduce(|| 0.0, f32::max)
    }

    pub(crate) fn advance_log(
        &mut self,
        t_us: i64,
        log: &[f32],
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
        let w = self.width;
        let chunk_px = w * CHUNK_ROWS;
        let chunks = self.pixels.len().div_ceil(chunk_px);
        self.chunk_events.resize_with(chunks, Vec::new);
        self.pixels
            .par_chunks_mut(chunk_px)
            .zip(log.par_chunks(chunk_px))
            .zip(self.chunk_events.par_iter_mut())
            .enumerate()
            .for_each(|(c, ((px, lg), events))| {
                events.clear();
                for (r, (prow, lrow)) in px.chunks_mut(w).zip(lg.chunks(w)).enumerate() {
                    let y = (c * CHUNK_ROWS + r) as u16;
                    for (x, (p, &l)) in prow.iter_mut().zip(lrow).enumerate() {
                        pixel::step(p, l, &iv, x as u16, y, events);
                    }
                }
            });
        self.time_us = Some(t_us);
        Ok(place_sorted(
            &self.chunk_events,
            t_prev,
            t_us,
            &mut self.counts,
            out,
        ))
    }
}

/// A pixel as `new` leaves it: thresholds and leak rate from its mismatch stream.
fn initial_pixel(config: &EventSimConfig, index: usize) -> PixelState {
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
    PixelState {
        ref_log: 0.0,
        last_event_us: NEVER,
        next_shot_us: i64::MAX,
        rng: pixel_stream(config.seed, Stream::Noise, index),
        log_prev: 0.0,
        c_pos: c_pos as f32,
        c_neg: c_neg as f32,
        leak_per_us: (leak_hz * 1e-6 * c_pos) as f32,
    }
}

/// Appends the events of all chunks to `out` sorted by time. Chunks hold rows in order and each
/// row its pixels in order, so a stable sort by time alone gives (t, y, x) order.
fn place_sorted(
    chunks: &[Vec<RawEvent>],
    t_a: i64,
    t_b: i64,
    counts: &mut Vec<usize>,
    out: &mut EventBuffer,
) -> usize {
    let n: usize = chunks.iter().map(Vec::len).sum();
    if n == 0 {
        return 0;
    }
    let base = out.len();
    // Event times lie in [t_a, t_b].
    let span = (t_b - t_a) as u64 + 1;
    if span <= COUNTING_SORT_MAX_SPAN as u64 && span as usize <= 8 * n + 4096 {
        counts.clear();
        counts.resize(span as usize + 1, 0);
        for e in chunks.iter().flatten() {
            counts[(e.t - t_a) as usize + 1] += 1;
        }
        for i in 1..counts.len() {
            counts[i] += counts[i - 1];
        }
        out.x.resize(base + n, 0);
        out.y.resize(base + n, 0);
        out.t.resize(base + n, 0);
        out.on.resize(base + n, false);
        for e in chunks.iter().flatten() {
            let slot = &mut counts[(e.t - t_a) as usize];
            let pos = base + *slot;
            *slot += 1;
            out.x[pos] = e.x;
            out.y[pos] = e.y;
            out.t[pos] = e.t;
            out.on[pos] = e.on;
        }
    } else {
        let mut all: Vec<RawEvent> = chunks.iter().flatten().copied().collect();
        // Stable: keeps (y, x) order within one time.
        all.par_sort_by_key(|e| e.t);
        out.reserve(n);
        for e in all {
            out.push(e.x, e.y, e.t, e.on);
        }
    }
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
        let expected_t = vec![100, 101, 101, 105, 105, 105];
        let expected_yx = vec![(8, 0), (0, 5), (9, 2), (0, 3), (1, 1), (8, 0)];
        // Short interval (counting sort) and an hours-long one (comparison sort) agree.
        for t_b in [110, 10_000_000_000] {
            let mut out = EventBuffer::new();
            out.push(9, 9, 99, false);
            let n = place_sorted(&chunks, 100, t_b, &mut Vec::new(), &mut out);
            assert_eq!(n, 6);
            assert_eq!(&out.t[1..], &expected_t[..]);
            let yx: Vec<(u16, u16)> = (1..7).map(|i| (out.y[i], out.x[i])).collect();
            assert_eq!(yx, expected_yx);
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
