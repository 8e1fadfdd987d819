//! The paper's Fig. 7 claim: RS images simulated from 160 fps GS frames with adaptive
//! interpolation (latent frames ≤ 1 px apart) match the exact RS render better than a fixed
//! interpolation factor at equal (or higher) cost. Two scenes:
//! - the simulator's own renderer ([`adaptive_beats_fixed_on_the_scene_renderer`]): a
//!   hand-held (jerky) pan, slow in some frame intervals and up to 26 px per frame in others,
//!   compared with the renderer's exact RS images;
//! - an analytic scene ([`adaptive_interpolation_beats_a_fixed_factor_at_equal_cost`]),
//!   whose exact RS images have closed forms (independent of the renderer).
//!
//! Analytic scene: a smooth procedural texture (a sum of plane waves, linear light) translated
//! horizontally with a velocity that is constant within each frame interval and alternates
//! between slow (2 px/frame, three intervals) and fast (24 px/frame, one interval): the
//! sporadic fast motion of real footage, where one fixed factor is either wasted or too small. Because the texture is a sum of
//! sinusoids and the position is piecewise linear in time, the exact sharp RS row
//! (the texture at the row's own time) and the exact blurry RS row (its average over the
//! exposure window) have closed forms.
use evshutter::image::FloatImage;
use evshutter::sim::flow::FlowParams;
use evshutter::sim::interpolate::{
    simulate_rs_from_gs, GsSequence, Interpolation, RefTime, RsFrames, RsSimSettings, Simulation,
};
use evshutter::sim::render_rs;
use evshutter::sim::spec::{parse_scene, BuildOptions};
use evshutter::timing::RowTiming;

const W: usize = 192;
const H: usize = 128;
/// 160 fps.
const FRAME_US: i64 = 6_250;
/// Pixels per frame interval, pair by pair.
const VELOCITY: [f64; 12] = [
    2.0, 2.0, 2.0, 24.0, 2.0, 2.0, 2.0, 24.0, 2.0, 2.0, 2.0, 24.0,
];
const GAINS: [f64; 3] = [1.0, 0.85, 0.7];
/// Columns left out of the comparison on each side: new content enters there, which no
/// interpolation of the two frames can know.
const MARGIN: usize = 32;

struct Wave {
    kx: f64,
    ky: f64,
    phase: f64,
    amp: f64,
}

struct Scene {
    waves: Vec<Wave>,
    /// Position X at each frame time.
    knots: Vec<f64>,
}

impl Scene {
    fn new() -> Self {
        // 24 waves, periods log-spaced over 6..100 px, directions by the golden angle, and
        // amplitudes growing with the period (a broad, natural-image-like spectrum: with a
        // few dominant waves the coarse pyramid levels would see a nearly periodic pattern,
        // and a 24 px shift would be as plausible as 24 − period).
        let count = 24;
        let raw: Vec<(f64, f64, f64)> = (0..count)
            .map(|i| {
                let period = 6.0 * (100.0f64 / 6.0).powf(i as f64 / (count - 1) as f64);
                let dir = (i as f64 * 137.508f64).to_radians();
                (period, dir, period.powf(0.5))
            })
            .collect();
        let total: f64 = raw.iter().map(|r| r.2).sum();
        let waves = raw
            .iter()
            .enumerate()
            .map(|(i, &(period, dir, amp))| {
                let k = std::f64::consts::TAU / period;
                Wave {
                    kx: k * dir.cos(),
                    ky: k * dir.sin(),
                    phase: 2.399 * i as f64,
                    amp: 0.4 * amp / total,
                }
            })
            .collect();
        let mut knots = vec![0.0];
        for v in VELOCITY {
            knots.push(knots.last().unwrap() + v);
        }
        Self { waves, knots }
    }

    fn frames(&self) -> usize {
        self.knots.len()
    }

    /// Segment index and position at time t (µs).
    fn x_at(&self, t: f64) -> f64 {
        let k = ((t / FRAME_US as f64).floor() as usize).min(VELOCITY.len() - 1);
        self.knots[k] + VELOCITY[k] * (t - (k as i64 * FRAME_US) as f64) / FRAME_US as f64
    }

    fn texture(&self, x: f64, y: f64) -> f64 {
        0.5 + self
            .waves
            .iter()
            .map(|w| w.amp * (w.kx * x + w.ky * y + w.phase).sin())
            .sum::<f64>()
    }

    /// Mean over t ∈ [a, b) of texture(x − X(t), y), in closed form.
    fn texture_mean(&self, x: f64, y: f64, a: f64, b: f64) -> f64 {
        let mut total = 0.0;
        let mut t = a;
        while t < b {
            let k = ((t / FRAME_US as f64).floor() as usize).min(VELOCITY.len() - 1);
            let seg_end = (((k + 1) as i64 * FRAME_US) as f64).min(b);
            let seg_end = if k + 1 == VELOCITY.len() { b } else { seg_end };
            let rate = VELOCITY[k] / FRAME_US as f64; // px per µs
            let (xa, xb) = (self.x_at(t), self.x_at(seg_end));
            let mut s = 0.5 * (seg_end - t);
            for w in &self.waves {
                let th_a = w.kx * (x - xa) + w.ky * y + w.phase;
                let th_b = w.kx * (x - xb) + w.ky * y + w.phase;
                let c = w.kx * rate;
                s += w.amp
                    * if c.abs() > 1e-12 {
                        (th_b.cos() - th_a.cos()) / c
                    } else {
                        th_a.sin() * (seg_end - t)
                    };
            }
            total += s;
            t = seg_end;
        }
        total / (b - a)
    }

    fn image(&self, value: impl Fn(usize, usize) -> f64) -> FloatImage {
        FloatImage::from_fn(W, H, 3, |x, y, p| {
            let v = value(x, y);
            for c in 0..3 {
                p[c] = (GAINS[c] * v) as f32;
            }
        })
        .unwrap()
    }

    fn gs(&self, t: i64) -> FloatImage {
        let shift = self.x_at(t as f64);
        self.image(|x, y| self.texture(x as f64 - shift, y as f64))
    }

    fn exact_sharp(&self, timing: &RowTiming) -> FloatImage {
        let shifts: Vec<f64> = (0..H as u32)
            .map(|y| self.x_at(timing.row_mid_us(y) as f64))
            .collect();
        self.image(|x, y| self.texture(x as f64 - shifts[y], y as f64))
    }

    fn exact_blurry(&self, timing: &RowTiming) -> FloatImage {
        self.image(|x, y| {
            let (a, b) = timing.row_window_us(y as u32);
            self.texture_mean(x as f64, y as f64, a as f64, b as f64)
        })
    }
}

/// PSNR (linear light, data range 1) over all rows and channels, columns [MARGIN, W − MARGIN).
fn psnr(a: &FloatImage, b: &FloatImage) -> f64 {
    let mut se = 0.0f64;
    let mut n = 0usize;
    for y in 0..H {
        for x in MARGIN..W - MARGIN {
            for c in 0..3 {
                se += ((a.pixel(x, y)[c] - b.pixel(x, y)[c]) as f64).powi(2);
                n += 1;
            }
        }
    }
    10.0 * (1.0 / (se / n as f64)).log10()
}

fn run(seq: &GsSequence, interpolation: Interpolation) -> Simulation {
    run_with(seq, interpolation, FlowParams::default())
}

fn run_with(seq: &GsSequence, interpolation: Interpolation, flow: FlowParams) -> Simulation {
    let settings = RsSimSettings {
        readout_us: 4 * FRAME_US,
        exposure_us: FRAME_US / 2,
        interpolation,
        frames: RsFrames::Every {
            period_us: 2 * FRAME_US,
        },
        t_refs: vec![RefTime::MiddleRow],
        flow,
    };
    simulate_rs_from_gs(seq, &settings).unwrap()
}

/// Mean PSNR of (sharp, blurry, GS at t_ref) against the exact renders.
fn score(scene: &Scene, sim: &Simulation) -> (f64, f64, f64) {
    let n = sim.frames.len() as f64;
    let mut s = (0.0, 0.0, 0.0);
    for f in &sim.frames {
        s.0 += psnr(&f.sharp, &scene.exact_sharp(&f.sharp_timing));
        s.1 += psnr(
            f.blurry.as_ref().unwrap(),
            &scene.exact_blurry(&f.blurry_timing),
        );
        let (t_ref, gt) = &f.gt[0];
        s.2 += psnr(gt, &scene.gs(*t_ref));
    }
    (s.0 / n, s.1 / n, s.2 / n)
}

#[test]
fn adaptive_interpolation_beats_a_fixed_factor_at_equal_cost() {
    let scene = Scene::new();
    let frames = (0..scene.frames())
        .map(|k| (k as i64 * FRAME_US, scene.gs(k as i64 * FRAME_US)))
        .collect();
    let seq = GsSequence::from_images(frames).unwrap();

    let adaptive = run(&seq, Interpolation::default());
    let stats = &adaptive.stats;
    assert!(adaptive.frames.len() >= 3);
    for p in &stats.pairs {
        let v = VELOCITY[p.index];
        if v > 10.0 {
            assert!(p.steps >= 24 && p.steps <= 27, "{p:?}");
        } else {
            assert!(p.steps <= 3, "{p:?}");
        }
        assert!(!p.capped);
    }
    // Equal average cost: the fixed factor is the adaptive mean rounded up, so the fixed run
    // interpolates at least as many frames.
    let factor = stats.mean_steps().ceil() as u32;
    let fixed = run(&seq, Interpolation::Fixed { factor });
    assert_eq!(fixed.stats.pairs.len(), stats.pairs.len());
    assert!(fixed.stats.interpolated_frames >= stats.interpolated_frames);

    let (a_sharp, a_blur, a_gt) = score(&scene, &adaptive);
    let (f_sharp, f_blur, f_gt) = score(&scene, &fixed);
    eprintln!(
        "adaptive (≤ 1 px, {} interpolated frames over {} pairs, mean N {:.2}): sharp RS {a_sharp:.2} dB, blurry RS {a_blur:.2} dB, GS at t_ref {a_gt:.2} dB",
        stats.interpolated_frames,
        stats.pairs.len(),
        stats.mean_steps()
    );
    eprintln!(
        "fixed ×{factor} ({} interpolated frames): sharp RS {f_sharp:.2} dB, blurry RS {f_blur:.2} dB, GS at t_ref {f_gt:.2} dB",
        fixed.stats.interpolated_frames
    );
    assert!(
        a_sharp > 45.0 && a_blur > 45.0 && a_gt > 45.0,
        "{a_sharp} {a_blur} {a_gt}"
    );
    // Fixed ×N puts 24/N px between latent frames in the fast pairs: a sharp RS row there is
    // a cross-fade of two visibly shifted frames (the aliasing of Fig. 7); blur hides part of
    // it.
    assert!(
        a_sharp > f_sharp + 5.0,
        "sharp: adaptive {a_sharp} vs fixed {f_sharp}"
    );
    assert!(
        a_blur > f_blur + 1.5,
        "blurry: adaptive {a_blur} vs fixed {f_blur}"
    );
}

/// A hand-held camera over a colour-noise plane: the horizontal velocity jumps at every 160 fps
/// frame time (a jerky profile whose knots are the frame times, so the motion is linear
/// within each frame interval, as interpolation assumes), between ≈ 0 and 26 px per frame.
const JERKY_PAN: &str = r#"
name = "jerky-pan-160fps"
width = 192
height = 128
seed = 15
[background]
texture = { kind = "noise", size = 512, cell = 48, octaves = 5 }
[background.motion]
tx = { profile = "jerky", velocity = 0, amplitude = 15, segment_s = 0.00625 }
"#;

#[test]
fn adaptive_beats_fixed_on_the_scene_renderer() {
    let scene = parse_scene(JERKY_PAN, "JERKY_PAN", &BuildOptions::default()).unwrap();
    assert_eq!((scene.width, scene.height), (W, H));
    let pairs = 12;
    let frames = (0..=pairs)
        .map(|k| {
            let t = k as i64 * FRAME_US;
            (t, evshutter::sim::render_gs(&scene, t))
        })
        .collect();
    let seq = GsSequence::from_images(frames).unwrap();
    // The exact motion per frame interval: slow and fast intervals both present.
    let exact: Vec<f64> = (0..pairs as i64)
        .map(|k| scene.max_displacement_px(k * FRAME_US, (k + 1) * FRAME_US))
        .collect();
    assert!(exact.iter().any(|&d| d >= 20.0), "{exact:?}");
    assert!(
        exact.iter().filter(|&&d| d <= 5.0).count() >= 4,
        "{exact:?}"
    );

    let adaptive = run(&seq, Interpolation::default());
    let stats = &adaptive.stats;
    // Only the pairs some RS image needs are computed.
    assert!(stats.pairs.len() >= pairs - 2, "{}", stats.pairs.len());
    assert!(adaptive.frames.len() >= 3);
    for p in &stats.pairs {
        let d = exact[p.index];
        // The flow's displacement decides N: within a pixel (and a step) of the exact one.
        assert!(
            (p.max_displacement_px as f64 - d).abs() < 1.5 && !p.capped,
            "{p:?} vs exact {d:.2} px"
        );
    }
    let factor = stats.mean_steps().ceil() as u32;
    let fixed = run(&seq, Interpolation::Fixed { factor });
    assert!(fixed.stats.interpolated_frames >= stats.interpolated_frames);

    let score_exact = |sim: &Simulation| {
        let n = sim.frames.len() as f64;
        let mut s = (0.0, 0.0, 0.0);
        for f in &sim.frames {
            s.0 += psnr(&f.sharp, &render_rs(&scene, &f.sharp_timing).unwrap());
            s.1 += psnr(
                f.blurry.as_ref().unwrap(),
                &render_rs(&scene, &f.blurry_timing).unwrap(),
            );
            let (t_ref, gt) = &f.gt[0];
            s.2 += psnr(gt, &evshutter::sim::render_gs(&scene, *t_ref));
        }
        (s.0 / n, s.1 / n, s.2 / n)
    };
    let (a_sharp, a_blur, a_gt) = score_exact(&adaptive);
    let (f_sharp, f_blur, f_gt) = score_exact(&fixed);
    let shown: Vec<String> = exact.iter().map(|d| format!("{d:.1}")).collect();
    eprintln!(
        "scene renderer, jerky pan ({} px per frame interval), {} RS frames:",
        shown.join(" "),
        adaptive.frames.len()
    );
    eprintln!(
        "  adaptive (≤ 1 px, {} interpolated frames over {} pairs, mean N {:.2}): sharp RS {a_sharp:.2} dB, blurry RS {a_blur:.2} dB, GS at t_ref {a_gt:.2} dB",
        stats.interpolated_frames,
        stats.pairs.len(),
        stats.mean_steps()
    );
    eprintln!(
        "  fixed ×{factor} ({} interpolated frames): sharp RS {f_sharp:.2} dB, blurry RS {f_blur:.2} dB, GS at t_ref {f_gt:.2} dB",
        fixed.stats.interpolated_frames
    );
    // Measured: sharp 56.0 vs 51.3 dB, blurry 61.8 vs 59.0 dB (fixed ×10 puts 2.6 px between
    // latent frames in the 26 px interval and wastes steps in the slow ones).
    assert!(a_sharp > 50.0, "adaptive sharp RS {a_sharp}");
    assert!(
        a_sharp > f_sharp + 2.0,
        "sharp: adaptive {a_sharp} vs fixed {f_sharp}"
    );
    assert!(
        a_blur > f_blur,
        "blurry: adaptive {a_blur} vs fixed {f_blur}"
    );
}
