//! Training and validation samples made on the fly by our simulator: a random scene spec
//! (procedural or photographic texture, a camera path with acceleration, oscillation, rotation
//! and zoom, independently moving occluders, illumination change), a random readout (5–60 ms)
//! and t_ref anywhere in it, and a random event sensor (threshold, mismatch, shot and leak
//! noise, refractory period). The RS image, the GS ground truth at t_ref and the events come
//! from the exact renderer and the ESIM-style event simulator; the network's inputs are made by
//! the same code inference uses ([`crate::correct::model::input`]).
//!
//! Every sample is a pure function of (split, seed): the same seed gives the same sample on any
//! machine. Validation holds out whole textures ([`VALIDATION_TEXTURES`]) and uses its own seed
//! range, so its scenes are never seen in training.
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use evshutter_rig::events::{EventBuffer, Geometry};

use crate::correct::alignment::EventToFrame;
use crate::correct::model::input::{event_tensor, srgb_planes, Encoding};
use crate::correct::model::ModelError;
use crate::correct::{Contrast, CorrectionInput};
use crate::image::FloatImage;
use crate::sim::events::{simulate_adaptive, AdaptiveConfig, EventSimConfig, EventSimulator};
use crate::sim::spec::{parse_scene, BuildOptions};
use crate::sim::{render_gs, render_luma, render_rs};
use crate::synthetic::SplitMix64;
use crate::timing::RowTiming;

/// Photographs of `../shared/data/textures` never used in training: validation's own, plus
/// the one `evshutter bench` uses for its photo scene.
pub const VALIDATION_TEXTURES: [&str; 5] = [
    "chelsea.png",
    "mate_Elephants.jpg",
    "opencv_fruits.jpg",
    "gravel.png",
    "gnome_wood.jpg",
];
/// Held out of training because `evshutter bench` scores on it.
pub const BENCH_TEXTURES: [&str; 1] = ["astronaut.png"];

/// Which set a sample belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Split {
    Train,
    Validation,
}

/// The photographs each split may use (none when the shared data is absent: procedural only).
#[derive(Clone, Debug, Default)]
pub struct TextureSet {
    pub dir: Option<PathBuf>,
    pub train: Vec<String>,
    pub validation: Vec<String>,
}

impl TextureSet {
    /// The photographs in `dir` (PNG/JPEG), split by [`VALIDATION_TEXTURES`].
    pub fn from_dir(dir: Option<&Path>) -> Result<Self, ModelError> {
        let Some(dir) = dir else {
            return Ok(Self::default());
        };
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .map_err(|e| ModelError::io(dir, e))?
            .filter_map(|e| e.ok())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| {
                let l = n.to_ascii_lowercase();
                l.ends_with(".png") || l.ends_with(".jpg") || l.ends_with(".jpeg")
            })
            .collect();
        names.sort();
        let (validation, train): (Vec<String>, Vec<String>) = names
            .into_iter()
            .filter(|n| !BENCH_TEXTURES.contains(&n.as_str()))
            .partition(|n| VALIDATION_TEXTURES.contains(&n.as_str()));
        Ok(Self {
            dir: Some(dir.to_path_buf()),
            train,
            validation,
        })
    }

    fn photos(&self, split: Split) -> &[String] {
        match split {
            Split::Train => &self.train,
            Split::Validation => &self.validation,
        }
    }
}

/// One sample: network inputs and the target, channel-major, sRGB.
#[derive(Clone, Debug)]
pub struct Sample {
    pub width: usize,
    pub height: usize,
    pub rs: Vec<f32>,
    pub events: Vec<f32>,
    pub gt: Vec<f32>,
    /// The linear-light RS image, ground truth and what the model-free methods need, kept for
    /// validation (their scores beside the network's).
    pub linear: Option<LinearSample>,
    /// The scene spec (for the record and for reproducing a sample by hand).
    pub spec: String,
    pub readout_us: i64,
    pub t_ref_offset_us: i64,
    pub contrast: f64,
}

#[derive(Clone, Debug)]
pub struct LinearSample {
    pub rs: FloatImage,
    pub gt: FloatImage,
    pub events: EventBuffer,
    pub timing: RowTiming,
    pub t_ref_us: i64,
    pub contrast: Contrast,
    pub log_eps: f32,
}

impl LinearSample {
    /// The correction input of this sample with `alignment` (the identity of its size).
    pub fn input<'a>(&'a self, alignment: &'a EventToFrame) -> CorrectionInput<'a> {
        CorrectionInput {
            rs: &self.rs,
            timing: self.timing,
            events: self.events.as_slice(),
            t_ref_us: self.t_ref_us,
            contrast: self.contrast,
            log_eps: self.log_eps,
            alignment,
        }
    }

    /// The identity alignment of this sample's size.
    pub fn alignment(&self) -> Result<EventToFrame, ModelError> {
        let (w, h) = (self.rs.width(), self.rs.height());
        EventToFrame::identity(Geometry::new(w as u16, h as u16), w, h)
            .map_err(|e| ModelError::Input(e.to_string()))
    }
}

/// Where t_ref goes in the readout.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TrefChoice {
    /// Anywhere (uniform), with the first, middle and last rows drawn more often.
    Random,
    /// The central row (the paper's comparison point).
    Middle,
    First,
    Last,
}

/// Settings of a sample beyond its seed.
#[derive(Clone, Debug)]
pub struct SampleSettings {
    pub width: usize,
    pub height: usize,
    pub split: Split,
    pub t_ref: TrefChoice,
    pub encoding: Encoding,
    /// Keep the linear images and events (validation).
    pub keep_linear: bool,
}

struct Rng(SplitMix64);

impl Rng {
    fn unit(&mut self) -> f64 {
        self.0.next_f64()
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
    fn below(&mut self, n: usize) -> usize {
        self.0.below(n as u64) as usize
    }
    fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }
    fn sign(&mut self) -> f64 {
        if self.chance(0.5) {
            1.0
        } else {
            -1.0
        }
    }
    fn normal(&mut self) -> f64 {
        let u = self.unit().max(1e-12);
        let v = self.unit();
        (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    }
}

/// Makes sample `seed` of `settings.split`.
pub fn make_sample(
    seed: u64,
    settings: &SampleSettings,
    textures: &TextureSet,
) -> Result<Sample, ModelError> {
    let domain = match settings.split {
        Split::Train => 0x7261_696e,
        Split::Validation => 0x7661_6c69,
    };
    let mut rng = Rng(SplitMix64::new(seed ^ (domain << 32)));
    let (w, h) = (settings.width, settings.height);
    let readout_us = rng.range(5_000.0, 60_000.0).round() as i64;
    let t0 = 200_000 + rng.below(100_000) as i64;
    let offset = match settings.t_ref {
        TrefChoice::Middle => readout_us / 2,
        TrefChoice::First => 0,
        TrefChoice::Last => readout_us,
        TrefChoice::Random => match rng.below(8) {
            0 => 0,
            1 => readout_us,
            2 => readout_us / 2,
            _ => rng.below(readout_us as usize + 1) as i64,
        },
    };
    let timing = RowTiming::new(h as u32, t0, readout_us, 0)
        .map_err(|e| ModelError::Training(e.to_string()))?;
    // Row times are the timing's own; t_ref is one of them or between.
    let t_ref = t0 + offset;
    let spec = scene_spec(&mut rng, w, h, readout_us, t0, settings.split, textures);
    let base = textures.dir.clone().unwrap_or_default();
    let scene = parse_scene(
        &spec,
        "training scene",
        &BuildOptions {
            base_dir: base,
            ..Default::default()
        },
    )
    .map_err(|e| ModelError::Training(format!("{e}\n{spec}")))?;
    let c = rng.range(0.12, 0.4);
    let config = EventSimConfig {
        contrast_pos: c,
        contrast_neg: (c * (1.0 + 0.1 * rng.normal())).clamp(0.08, 0.5),
        threshold_sigma: rng.range(0.0, 0.05),
        refractory_us: rng.below(300) as i64,
        shot_noise_hz: if rng.chance(0.8) {
            rng.range(0.0, 8.0)
        } else {
            0.0
        },
        leak_hz: if rng.chance(0.7) {
            rng.range(0.0, 0.5)
        } else {
            0.0
        },
        log_eps: 1e-3,
        seed: rng.0.next_u64(),
    };
    simulate_frame(
        &scene,
        spec,
        timing,
        t_ref,
        &config,
        settings.encoding,
        settings.keep_linear,
    )
}

/// Simulates one sharp RS frame of `scene` with `timing`, its GS ground truth at `t_ref` and
/// the events of its span (from 2 ms before row 0), as a [`Sample`].
pub fn simulate_frame(
    scene: &crate::sim::Scene,
    spec: String,
    timing: RowTiming,
    t_ref: i64,
    config: &EventSimConfig,
    encoding: Encoding,
    keep_linear: bool,
) -> Result<Sample, ModelError> {
    let (w, h) = (scene.width, scene.height);
    let t0 = timing.first_row_mid_us;
    let readout_us = timing.readout_us;
    let c = config.contrast_pos;
    let mut sim = EventSimulator::new(w, h, config.clone())
        .map_err(|e| ModelError::Training(e.to_string()))?;
    let mut events = EventBuffer::new();
    let (lo, hi) = (t0 - 2_000, t0 + readout_us + 1);
    simulate_adaptive(
        &mut sim,
        |t| Ok::<_, std::convert::Infallible>(render_luma(scene, t)),
        lo,
        hi,
        &AdaptiveConfig {
            // ESIM's own bound (λ = 0.5 of the threshold): half the renders of the benchmark's
            // 0.25, and rendering is most of a sample's cost.
            max_log_step: 0.5 * c.min(config.contrast_neg),
            ..AdaptiveConfig::default()
        },
        &mut events,
    )
    .map_err(|e| ModelError::Training(e.to_string()))?;
    let rs = render_rs(scene, &timing).map_err(|e| ModelError::Training(e.to_string()))?;
    let gt = render_gs(scene, t_ref);
    let alignment = EventToFrame::identity(Geometry::new(w as u16, h as u16), w, h)
        .map_err(|e| ModelError::Training(e.to_string()))?;
    let contrast = Contrast {
        pos: config.contrast_pos as f32,
        neg: config.contrast_neg as f32,
    };
    let input = CorrectionInput {
        rs: &rs,
        timing,
        events: events.as_slice(),
        t_ref_us: t_ref,
        contrast,
        log_eps: config.log_eps as f32,
        alignment: &alignment,
    };
    let ev = match event_tensor(&input, encoding) {
        Ok(ev) => ev.planes.data,
        // A scene with no events at all in its span: nothing moved; zero planes.
        Err(ModelError::Correct(_)) => vec![0f32; encoding.channels() * w * h],
        Err(e) => return Err(e),
    };
    Ok(Sample {
        width: w,
        height: h,
        rs: srgb_planes(&rs),
        events: ev,
        gt: srgb_planes(&gt),
        linear: keep_linear.then(|| LinearSample {
            rs: rs.clone(),
            gt: gt.clone(),
            events: events.clone(),
            timing,
            t_ref_us: t_ref,
            contrast,
            log_eps: config.log_eps as f32,
        }),
        spec,
        readout_us,
        t_ref_offset_us: t_ref - t0,
        contrast: c,
    })
}

impl Sample {
    /// The sample mirrored left to right (rows keep their order and times, so the RS timing
    /// and FnF stay valid).
    pub fn flipped(&self) -> Sample {
        let w = self.width;
        let flip = |v: &[f32]| -> Vec<f32> {
            let mut out = v.to_vec();
            out.chunks_exact_mut(w).for_each(|row| row.reverse());
            out
        };
        Sample {
            rs: flip(&self.rs),
            events: flip(&self.events),
            gt: flip(&self.gt),
            linear: None,
            ..self.clone()
        }
    }
}

/// A random procedural texture table.
fn procedural(rng: &mut Rng) -> String {
    match rng.below(5) {
        0 | 1 => format!(
            "{{ kind = \"noise\", size = 1024, cell = {}, octaves = {}, persistence = {:.2}, colour = {}, range = [{:.3}, {:.3}], seed = {} }}",
            16 + rng.below(112),
            3 + rng.below(4),
            rng.range(0.4, 0.75),
            rng.chance(0.8),
            rng.range(0.01, 0.1),
            rng.range(0.5, 0.95),
            rng.0.next_u64() >> 12
        ),
        2 => {
            let cell = 4 + rng.below(20);
            format!(
                "{{ kind = \"checker\", size = {}, cell = {cell}, colours = [[{:.2}, {:.2}, {:.2}], [{:.2}, {:.2}, {:.2}]] }}",
                cell * 2 * (1 + rng.below(8)),
                rng.range(0.02, 0.4), rng.range(0.02, 0.4), rng.range(0.02, 0.4),
                rng.range(0.3, 0.95), rng.range(0.3, 0.95), rng.range(0.3, 0.95)
            )
        }
        3 => format!(
            "{{ kind = \"stripes\", size = 256, period = {}, axis = \"{}\", colours = [[{:.2}, {:.2}, {:.2}], [{:.2}, {:.2}, {:.2}]] }}",
            [8, 16, 32, 64][rng.below(4)],
            if rng.chance(0.5) { "x" } else { "y" },
            rng.range(0.02, 0.4), rng.range(0.02, 0.4), rng.range(0.02, 0.4),
            rng.range(0.3, 0.95), rng.range(0.3, 0.95), rng.range(0.3, 0.95)
        ),
        _ => {
            let mut s = format!("{{ kind = \"waves\", offset = {:.2}, waves = [", rng.range(0.3, 0.5));
            for i in 0..(2 + rng.below(3)) {
                if i > 0 {
                    s.push_str(", ");
                }
                let _ = write!(
                    s,
                    "{{ freq = [{:.4}, {:.4}], amplitude = {:.3}, phase = {:.2} }}",
                    rng.range(-0.12, 0.12),
                    rng.range(-0.12, 0.12),
                    rng.range(0.03, 0.12),
                    rng.range(0.0, std::f64::consts::TAU)
                );
            }
            s.push_str("] }");
            s
        }
    }
}

fn texture(rng: &mut Rng, split: Split, textures: &TextureSet) -> (String, f64) {
    let photos = textures.photos(split);
    if !photos.is_empty() && rng.chance(0.6) {
        let name = &photos[rng.below(photos.len())];
        (
            format!("{{ kind = \"image\", path = \"{name}\" }}"),
            rng.range(0.3, 1.5),
        )
    } else {
        (procedural(rng), rng.range(0.5, 1.5))
    }
}

/// A translation (one axis) whose displacement over the readout is up to `max_px`.
fn translation(rng: &mut Rng, readout_s: f64, max_px: f64) -> String {
    let d = max_px * rng.unit().powf(1.5) * rng.sign();
    let v = d / readout_s;
    match rng.below(5) {
        0 | 1 => format!("{{ velocity = {v:.3} }}"),
        2 => {
            let a = rng.range(-3.0, 3.0) * v.abs().max(50.0) / readout_s;
            format!("{{ profile = \"accelerating\", velocity = {v:.3}, acceleration = {a:.3} }}")
        }
        3 => {
            let f = rng.range(3.0, 40.0);
            let amp = (max_px * rng.unit() / (2.0 * std::f64::consts::PI * f * readout_s).max(1.0))
                .max(0.3);
            format!(
                "{{ profile = \"oscillating\", amplitude = {amp:.3}, freq_hz = {f:.3}, phase = {:.3} }}",
                rng.unit()
            )
        }
        _ => format!(
            "{{ profile = \"jerky\", velocity = {v:.3}, amplitude = {:.3}, segment_s = {:.4}, seed = {} }}",
            rng.range(0.0, 1.0) * max_px * 0.3,
            rng.range(0.3, 1.0) * readout_s,
            rng.0.next_u64() >> 12
        ),
    }
}

fn scene_spec(
    rng: &mut Rng,
    w: usize,
    h: usize,
    readout_us: i64,
    t0_us: i64,
    split: Split,
    textures: &TextureSet,
) -> String {
    let r = readout_us as f64 * 1e-6;
    let radius = 0.5 * ((w * w + h * h) as f64).sqrt();
    let max_px = rng.range(2.0, 32.0);
    let (tex, texels) = texture(rng, split, textures);
    let mut s = format!(
        "name = \"sample\"\nwidth = {w}\nheight = {h}\nseed = {}\norigin_us = {t0_us}\n\n[background]\ntexture = {tex}\ntexels_per_px = {texels:.3}\ntexture_offset = [{:.1}, {:.1}]\n[background.motion]\n",
        rng.0.next_u64() >> 12,
        rng.range(-400.0, 400.0),
        rng.range(-400.0, 400.0),
    );
    let _ = writeln!(s, "tx = {}", translation(rng, r, max_px));
    if rng.chance(0.7) {
        let _ = writeln!(s, "ty = {}", translation(rng, r, max_px * 0.6));
    }
    if rng.chance(0.35) {
        let omega = rng.range(-1.0, 1.0) * max_px / (r * radius);
        let _ = if rng.chance(0.5) {
            writeln!(s, "rotation = {{ velocity = {omega:.5} }}")
        } else {
            writeln!(
                s,
                "rotation = {{ profile = \"oscillating\", amplitude = {:.5}, freq_hz = {:.3} }}",
                (omega * r).abs().max(1e-4),
                rng.range(3.0, 20.0)
            )
        };
    }
    if rng.chance(0.25) {
        let z = rng.range(-1.0, 1.0) * max_px / (r * radius * std::f64::consts::LN_2);
        let _ = writeln!(s, "zoom = {{ velocity = {z:.5} }}");
    }
    for i in 0..[0, 0, 1, 1, 2][rng.below(5)] {
        let (otex, _) = texture(rng, split, textures);
        let shape = match rng.below(3) {
            0 => format!(
                "{{ kind = \"circle\", radius = {:.1} }}",
                rng.range(6.0, 0.3 * h as f64)
            ),
            1 => format!(
                "{{ kind = \"rect\", width = {:.1}, height = {:.1} }}",
                rng.range(8.0, 0.5 * w as f64),
                rng.range(8.0, 0.5 * h as f64)
            ),
            _ => format!(
                "{{ kind = \"ellipse\", rx = {:.1}, ry = {:.1} }}",
                rng.range(5.0, 0.3 * w as f64),
                rng.range(5.0, 0.3 * h as f64)
            ),
        };
        let omax = rng.range(2.0, 40.0);
        let _ = write!(
            s,
            "\n[[objects]]\nname = \"object{i}\"\nposition = [{:.1}, {:.1}]\nshape = {shape}\ntexture = {otex}\nmotion = {{ tx = {}, ty = {} }}\n",
            rng.range(0.0, w as f64),
            rng.range(0.0, h as f64),
            translation(rng, r, omax),
            translation(rng, r, omax * 0.7),
        );
    }
    if rng.chance(0.2) {
        let _ = if rng.chance(0.5) {
            write!(
                s,
                "\n[illumination]\nev = {{ profile = \"oscillating\", amplitude = {:.3}, freq_hz = {:.2} }}\n",
                rng.range(0.05, 0.5),
                rng.range(2.0, 25.0)
            )
        } else {
            write!(
                s,
                "\n[illumination]\nev = {{ velocity = {:.3} }}\n",
                rng.range(-0.6, 0.6) / r
            )
        };
    }
    s
}
