//! Small analytic scenes with exact ground truth, for the correction's tests and the
//! `bench-correct` command — not the simulator (`evshutter simulate` renders real scenes; this
//! only needs to be closed-form so tests can check numbers).
//!
//! A scene is a textured background and optionally a textured disc, each translating with
//! constant acceleration. Radiance is linear RGB in (0, 1). Events follow the ESIM model: per
//! pixel, `log(L + ε)` of the luminance is sampled every `step_us` and linearly interpolated, and
//! each crossing of `ref ± C` emits an event at the crossing time (floored to the microsecond,
//! so the image at integer time t contains exactly the events stamped before t).
use rayon::prelude::*;

use evshutter_rig::EventBuffer;

use super::Contrast;
use crate::image::{FloatImage, LUMA_WEIGHTS};
use crate::synthetic::SplitMix64;
use crate::timing::RowTiming;

/// Translation `v·τ + a·τ²/2`, τ = t − `t0_us` in seconds; px/s and px/s².
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Motion {
    pub velocity: [f64; 2],
    pub acceleration: [f64; 2],
    pub t0_us: i64,
}

impl Motion {
    pub fn still() -> Self {
        Self::default()
    }

    /// Displacement at time `t_us` (µs, real), px.
    pub fn offset(&self, t_us: f64) -> [f64; 2] {
        let tau = (t_us - self.t0_us as f64) * 1e-6;
        [
            self.velocity[0] * tau + 0.5 * self.acceleration[0] * tau * tau,
            self.velocity[1] * tau + 0.5 * self.acceleration[1] * tau * tau,
        ]
    }
}

/// Soft-edged patches: a sum of sinusoidal gratings (wavelengths 7–20 px) pushed through a
/// steep tanh, so the texture is mostly flat regions separated by edges about 1.5 px wide, as
/// natural images are (events then concentrate on edges, which is what motion estimation from
/// events relies on). Each channel has its own brightness and log contrast.
#[derive(Clone, Debug, PartialEq)]
pub struct AnalyticTexture {
    base: [f64; 3],
    log_contrast: [f64; 3],
    gratings: Vec<([f64; 2], f64, f64)>,
}

impl AnalyticTexture {
    pub fn new(seed: u64) -> Self {
        let mut rng = SplitMix64::new(seed);
        let mut unit = move || rng.next_u64() as f64 / u64::MAX as f64;
        let base = [
            0.12 + 0.06 * unit(),
            0.12 + 0.06 * unit(),
            0.12 + 0.06 * unit(),
        ];
        let log_contrast = [1.0 + 0.4 * unit(), 1.0 + 0.4 * unit(), 1.0 + 0.4 * unit()];
        let gratings = (0..4)
            .map(|_| {
                let angle = std::f64::consts::PI * unit();
                let freq = 1.0 / (7.0 + 13.0 * unit());
                let k = [
                    2.0 * std::f64::consts::PI * freq * angle.cos(),
                    2.0 * std::f64::consts::PI * freq * angle.sin(),
                ];
                let phase = 2.0 * std::f64::consts::PI * unit();
                (k, phase, 0.04 + 0.03 * unit())
            })
            .collect();
        Self {
            base,
            log_contrast,
            gratings,
        }
    }

    /// Linear RGB at texture coordinates (u, v), within about [0.03, 0.7].
    #[inline]
    pub fn rgb(&self, u: f64, v: f64) -> [f64; 3] {
        let g: f64 = self
            .gratings
            .iter()
            .map(|(k, phase, amp)| amp * (k[0] * u + k[1] * v + phase).sin())
            .sum();
        let edge = (20.0 * g).tanh();
        [0, 1, 2].map(|c| self.base[c] * (self.log_contrast[c] * edge).exp())
    }
}

/// A textured layer and how it moves.
#[derive(Clone, Debug, PartialEq)]
pub struct AnalyticLayer {
    pub texture: AnalyticTexture,
    pub motion: Motion,
}

/// A disc of `radius` px centred at `centre` at the motion's t0, in front of the background.
#[derive(Clone, Debug, PartialEq)]
pub struct Disc {
    pub layer: AnalyticLayer,
    pub centre: [f64; 2],
    pub radius: f64,
}

#[derive(Clone, Debug, PartialEq)]
pub struct AnalyticScene {
    pub width: usize,
    pub height: usize,
    pub background: AnalyticLayer,
    pub disc: Option<Disc>,
}

impl AnalyticScene {
    /// A textured plane moving as a whole.
    pub fn translating(width: usize, height: usize, seed: u64, motion: Motion) -> Self {
        Self {
            width,
            height,
            background: AnalyticLayer {
                texture: AnalyticTexture::new(seed),
                motion,
            },
            disc: None,
        }
    }

    /// Linear RGB at (x, y) and time `t_us`.
    #[inline]
    pub fn rgb(&self, x: f64, y: f64, t_us: f64) -> [f64; 3] {
        let o = self.background.motion.offset(t_us);
        let bg = self.background.texture.rgb(x - o[0], y - o[1]);
        let Some(d) = &self.disc else { return bg };
        let o = d.layer.motion.offset(t_us);
        let (cx, cy) = (d.centre[0] + o[0], d.centre[1] + o[1]);
        let r = ((x - cx).powi(2) + (y - cy).powi(2)).sqrt();
        // A one-pixel soft edge keeps the image band-limited enough for bilinear sampling.
        let alpha = (d.radius + 0.5 - r).clamp(0.0, 1.0);
        if alpha == 0.0 {
            return bg;
        }
        let fg = d.layer.texture.rgb(x - o[0], y - o[1]);
        [0, 1, 2].map(|c| bg[c] + alpha * (fg[c] - bg[c]))
    }

    fn luminance(&self, x: f64, y: f64, t_us: f64) -> f64 {
        let c = self.rgb(x, y, t_us);
        LUMA_WEIGHTS.iter().zip(c).map(|(&w, v)| w as f64 * v).sum()
    }

    /// The global-shutter image at `t_us`.
    pub fn render_gs(&self, t_us: i64) -> FloatImage {
        self.render(|_| vec![t_us as f64])
    }

    /// The RS image: row y averaged over `samples` instants of its exposure window (the
    /// instant `t_y` itself when the exposure is 0).
    pub fn render_rs(&self, timing: &RowTiming, samples: usize) -> FloatImage {
        self.render(|y| {
            let (s, e) = timing.row_window_us(y as u32);
            if e <= s || samples <= 1 {
                return vec![timing.row_mid_us(y as u32) as f64];
            }
            let dt = (e - s) as f64 / samples as f64;
            (0..samples)
                .map(|i| s as f64 + (i as f64 + 0.5) * dt)
                .collect()
        })
    }

    fn render(&self, times: impl Fn(usize) -> Vec<f64> + Sync) -> FloatImage {
        let (w, h) = (self.width, self.height);
        let mut data = vec![0f32; w * h * 3];
        data.par_chunks_mut(w * 3).enumerate().for_each(|(y, row)| {
            let ts = times(y);
            for x in 0..w {
                let mut acc = [0f64; 3];
                for &t in &ts {
                    let c = self.rgb(x as f64, y as f64, t);
                    for k in 0..3 {
                        acc[k] += c[k];
                    }
                }
                for k in 0..3 {
                    row[x * 3 + k] = (acc[k] / ts.len() as f64) as f32;
                }
            }
        });
        FloatImage::from_vec(w, h, 3, data).expect("size is valid")
    }

    /// Events of `[from_us, to_us)` with thresholds `contrast`, `log(L + log_eps)`, sampled
    /// every `step_us`; sorted by time (ties in row-major pixel order).
    pub fn events(
        &self,
        from_us: i64,
        to_us: i64,
        contrast: Contrast,
        log_eps: f32,
        step_us: i64,
    ) -> EventBuffer {
        let (w, h) = (self.width, self.height);
        let eps = log_eps as f64;
        let (cp, cn) = (contrast.pos as f64, contrast.neg as f64);
        let mut times: Vec<i64> = (0..)
            .map(|k| from_us + k * step_us.max(1))
            .take_while(|&t| t < to_us)
            .collect();
        times.push(to_us);
        let rows: Vec<EventBuffer> = (0..h)
            .into_par_iter()
            .map(|y| {
                let mut out = EventBuffer::new();
                let mut prev: Vec<f64> = (0..w)
                    .map(|x| (self.luminance(x as f64, y as f64, times[0] as f64) + eps).ln())
                    .collect();
                let mut reference = prev.clone();
                for win in times.windows(2) {
                    let (t0, t1) = (win[0] as f64, win[1] as f64);
                    for x in 0..w {
                        let l1 = (self.luminance(x as f64, y as f64, t1) + eps).ln();
                        let l0 = prev[x];
                        let r = &mut reference[x];
                        let at =
                            |level: f64| (t0 + (level - l0) / (l1 - l0) * (t1 - t0)).floor() as i64;
                        while l1 >= *r + cp {
                            *r += cp;
                            out.push(x as u16, y as u16, at(*r).min(win[1] - 1), true);
                        }
                        while l1 <= *r - cn {
                            *r -= cn;
                            out.push(x as u16, y as u16, at(*r).min(win[1] - 1), false);
                        }
                        prev[x] = l1;
                    }
                }
                out
            })
            .collect();
        let mut all = EventBuffer::with_capacity(rows.iter().map(|r| r.len()).sum());
        for r in &rows {
            all.extend_from_slice(r.as_slice());
        }
        let mut order: Vec<usize> = (0..all.len()).collect();
        order.sort_by_key(|&i| all.t[i]);
        let mut sorted = EventBuffer::with_capacity(all.len());
        for i in order {
            sorted.push(all.x[i], all.y[i], all.t[i], all.on[i]);
        }
        sorted
    }
}
