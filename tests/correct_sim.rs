//! Correction methods on the real simulator's output (exact scene renderer, ESIM-style events,
//! sequence files read back), not on hand-made events: the accuracy claims of the correction
//! issue, on small frames so they run in the test profile.
use evshutter::bench::evaluate::{evaluate, summarise, EvalCase, InputKind};
use evshutter::bench::suite::{simulate, Recording};
use evshutter::correct::{Denoise, Method, Options};
use evshutter::sim::builtin;
use evshutter::sim::spec::{parse_scene, BuildOptions};

/// Mean PSNR (dB, sRGB-encoded, whole frame: no margin excluded) of each case on one simulated
/// frame, GS ground truth at the central row's mid-exposure.
fn psnr(name: &str, spec: &str, width: usize, rec: &Recording, cases: &[EvalCase]) -> Vec<f64> {
    psnr_with(name, spec, width, rec, cases, &Options::default())
}

fn psnr_with(
    name: &str,
    spec: &str,
    width: usize,
    rec: &Recording,
    cases: &[EvalCase],
    options: &Options,
) -> Vec<f64> {
    let build = BuildOptions {
        width: Some(width),
        ..BuildOptions::default()
    };
    let scene = parse_scene(spec, name, &build).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let seq = simulate(&scene, name, rec, &dir.path().join("seq")).unwrap();
    let rows = evaluate(&seq, cases, options, |_| {}).unwrap();
    let summary = summarise(&rows, cases);
    let psnr: Vec<f64> = summary.iter().map(|s| s.psnr_db).collect();
    let text: Vec<String> = summary
        .iter()
        .map(|s| format!("{} {:.2} dB", s.case.label(), s.psnr_db))
        .collect();
    eprintln!(
        "{name} {}×{}: {}",
        scene.width,
        scene.height,
        text.join(", ")
    );
    psnr
}

fn case(input: InputKind, method: Method) -> EvalCase {
    EvalCase { input, method }
}

/// A built-in scene with its colour noise made grey. The event sensor sees luminance only, so
/// `integrate` and `edi` (which scale all channels by one gain from the events) cannot move
/// chromaticity: on the colour `translate` scene `integrate` stays within 1 dB of the RS input
/// (34.0 vs 34.7 dB at C = 0.2, 35.4 at C = 0.05). A monochrome frame camera is the case the
/// events fully describe.
fn grey(name: &str) -> String {
    let spec = builtin::spec(name).unwrap();
    assert!(
        spec.contains("octaves = 6 }"),
        "{name}: texture spec changed"
    );
    spec.replace("octaves = 6 }", "octaves = 6, colour = false }")
}

/// Clean events (no mismatch, noise or refractory period) with C known from the sequence's
/// metadata: `integrate` ≥ 40 dB from the sharp RS image, `edi` ≥ 35 dB from the blurry one,
/// on camera translation and rotation.
///
/// C = 0.05: the error of event integration is the difference of two sub-threshold residuals
/// (at the row's time and at t_ref), each within one threshold, so it scales with C. At
/// C = 0.2 the same scenes give `integrate` 36.0 dB (translate) and 39.4 dB (rotate).
#[test]
fn integrate_and_edi_on_clean_simulated_events() {
    let cases = [
        case(InputKind::Sharp, Method::None),
        case(InputKind::Sharp, Method::Integrate),
        case(InputKind::Blurry, Method::None),
        case(InputKind::Blurry, Method::Edi),
    ];
    for name in ["translate", "rotate"] {
        let p = psnr(name, &grey(name), 200, &Recording::clean(0.05), &cases);
        assert!(p[1] >= 40.0, "{name}: integrate {:.2} dB < 40", p[1]);
        assert!(
            p[1] > p[0] + 5.0,
            "{name}: integrate {:.2} vs none {:.2}",
            p[1],
            p[0]
        );
        assert!(p[3] >= 35.0, "{name}: edi {:.2} dB < 35", p[3]);
        assert!(
            p[3] > p[2] + 5.0,
            "{name}: edi {:.2} vs none {:.2}",
            p[3],
            p[2]
        );
    }
}

/// 240×160 at scale 1 (no size override changes the motion), colour noise.
const OSCILLATE: &str = r#"
name = "vibration"
width = 240
height = 160
seed = 6
[background]
texture = { kind = "noise", size = 512, cell = 48, octaves = 6 }
motion = { tx = { profile = "oscillating", amplitude = 10, freq_hz = 8 } }
"#;

/// Speeds up from 150 to 450 px/s during the 30 ms readout (t = 0.5 s is row 0).
const ACCELERATE: &str = r#"
name = "accelerating pan"
width = 240
height = 160
seed = 5
[background]
texture = { kind = "noise", size = 512, cell = 48, octaves = 6 }
motion = { tx = { profile = "accelerating", velocity = -4850, acceleration = 10000 } }
"#;

/// Non-linear camera motion over the readout, clean events at the default C = 0.2: `warp`
/// (FnF events, quadratic-in-time model) beats `linear` (one velocity per tile from the whole
/// readout, the paper's baseline). The vibration departs from a line by pixels over the readout
/// (8 Hz, ±10 px: 0.24 of a period); the accelerating pan by about 1 px. The vibration margin
/// is 2.5 dB since the do-no-harm check (`correct::trust`, pixels the events do not confirm
/// keep the RS value) landed: 37.98 vs 35.26 dB, either motion search.
#[test]
fn warp_beats_linear_on_non_linear_motion() {
    let cases = [
        case(InputKind::Sharp, Method::None),
        case(InputKind::Sharp, Method::Warp),
        case(InputKind::Sharp, Method::Linear),
    ];
    let rec = Recording::clean(0.2);
    let p = psnr("vibration", OSCILLATE, 240, &rec, &cases);
    assert!(
        p[1] > p[2] + 2.5,
        "vibration: warp {:.2} vs linear {:.2}",
        p[1],
        p[2]
    );
    assert!(
        p[1] > p[0] + 10.0,
        "vibration: warp {:.2} vs none {:.2}",
        p[1],
        p[0]
    );
    let p = psnr("accelerating pan", ACCELERATE, 240, &rec, &cases);
    assert!(
        p[1] > p[2] + 0.5,
        "accelerating: warp {:.2} vs linear {:.2}",
        p[1],
        p[2]
    );
    assert!(
        p[1] > p[0] + 8.0,
        "accelerating: warp {:.2} vs none {:.2}",
        p[1],
        p[0]
    );
}

/// A mostly still view (one small moving object) with noisy events (σ = 0.03 mismatch, 5 Hz
/// shot noise, leak): most tiles hold nothing but noise. `warp` must not invent motion there
/// (before the significance test against zero motion it scored 20.8 dB against 52.5 for the
/// RS image at 320 px), and event denoising must keep `integrate` from turning every noise
/// event into a brightness step (38.4 dB without it at 320 px).
#[test]
fn still_content_with_noisy_events() {
    let cases = [
        case(InputKind::Sharp, Method::None),
        case(InputKind::Sharp, Method::Warp),
        case(InputKind::Sharp, Method::Linear),
        case(InputKind::Sharp, Method::Integrate),
    ];
    let rec = Recording::noisy(0.2, 1);
    let spec = builtin::spec("static-mostly").unwrap();
    let p = psnr_with(
        "static-mostly",
        spec,
        200,
        &rec,
        &cases,
        &Options {
            denoise: Denoise::Auto,
            ..Options::default()
        },
    );
    assert!(p[1] > p[0] - 0.5, "warp {:.2} vs none {:.2}", p[1], p[0]);
    let off = psnr_with(
        "static-mostly (no denoising)",
        spec,
        200,
        &rec,
        &cases[3..],
        &Options {
            denoise: Denoise::Off,
            ..Options::default()
        },
    );
    assert!(
        p[3] > off[0] + 5.0,
        "integrate: denoised {:.2} vs raw {:.2}",
        p[3],
        off[0]
    );
}
