//! Hand-computed cases, bad input, and analytic scenes with exact ground truth.
use evshutter_calibration::Homography;
use evshutter_rig::{EventBuffer, Geometry};

use super::analytic_scene::{AnalyticLayer, AnalyticScene, AnalyticTexture, Disc, Motion};
use super::*;
use crate::correct::alignment::EventToFrame;
use crate::correct::metrics::{for_metrics, psnr};
use crate::image::Transfer;
use crate::timing::RowTiming;

const EPS: f32 = 0.001;

fn hand_events() -> EventBuffer {
    let mut b = EventBuffer::new();
    for (x, y, t, on) in [
        (0, 0, 100, true),
        (1, 2, 102, false),
        (0, 1, 105, true),
        (1, 0, 108, false),
        (0, 2, 110, true),
        (1, 1, 110, false),
        (0, 0, 115, true),
        (1, 2, 119, true),
        (0, 2, 120, false),
    ] {
        b.push(x, y, t, on);
    }
    b
}

fn hand_input<'a>(
    rs: &'a FloatImage,
    events: &'a EventBuffer,
    align: &'a EventToFrame,
    t_ref_us: i64,
) -> CorrectionInput<'a> {
    CorrectionInput {
        rs,
        timing: RowTiming::new(3, 100, 20, 0).unwrap(),
        events: events.as_slice(),
        t_ref_us,
        contrast: Contrast { pos: 0.2, neg: 0.3 },
        log_eps: 0.01,
        alignment: align,
    }
}

#[test]
fn methods_parse_by_name() {
    for m in Method::ALL {
        assert_eq!(m.name().parse::<Method>().unwrap(), m);
    }
    assert_eq!("EDI".parse::<Method>().unwrap(), Method::Edi);
    let e = "flow".parse::<Method>().unwrap_err();
    assert!(
        e.to_string().contains("\"flow\"") && e.to_string().contains("integrate"),
        "{e}"
    );
}

#[test]
fn tiles_with_too_few_events_keep_the_rs_image_and_are_counted() {
    let rs = FloatImage::filled(2, 3, 1, 0.5).unwrap();
    let ev = hand_events();
    let align = EventToFrame::identity(Geometry::new(2, 3), 2, 3).unwrap();
    let input = hand_input(&rs, &ev, &align, 110);
    for method in [Method::Integrate, Method::Edi] {
        let with = |min_tile_events| {
            let o = Options {
                min_tile_events,
                denoise: Denoise::Off,
                ..Options::default()
            };
            correct(method, &input, &o).unwrap()
        };
        // Four FnF events in the one tile: a minimum of 5 leaves it alone, 4 acts on them.
        let weak = with(5);
        assert_eq!(weak.image, rs, "{method}");
        assert_eq!(weak.stats.tiles_weak_evidence, 1, "{method}");
        assert_eq!(weak.stats.tiles_active, 0, "{method}");
        assert_eq!(weak.stats.pixels_changed, 0, "{method}");
        let trusted = with(4);
        assert_ne!(trusted.image, rs, "{method}");
        assert_eq!(trusted.stats.tiles_weak_evidence, 0, "{method}");
        assert_eq!(trusted.stats.tiles_active, 1, "{method}");
    }
}

#[test]
fn integrate_applies_the_fnf_log_change_per_pixel() {
    let rs = FloatImage::filled(2, 3, 1, 0.5).unwrap();
    let ev = hand_events();
    let align = EventToFrame::identity(Geometry::new(2, 3), 2, 3).unwrap();
    // Four events: below the default evidence a tile needs (a test of its own below).
    let every_event = Options {
        min_tile_events: 1,
        shrink_single_events: false,
        ..Options::default()
    };
    let c = correct(
        Method::Integrate,
        &hand_input(&rs, &ev, &align, 110),
        &every_event,
    )
    .unwrap();
    // t_ref = 110: row 0 keeps e0 (ON, flipped) and e3 (OFF, flipped); row 2 keeps e4, e7 (ON).
    // Δ = L(t_y) − L(t_ref): (0,0) −C+ = −0.2, (1,0) +C− = +0.3, (0,2) and (1,2) +0.2.
    let v = |g: f32| (0.5 + 0.01) * g - 0.01;
    let expect = [
        v(0.2f32.exp()),
        v((-0.3f32).exp()),
        0.5,
        0.5,
        v((-0.2f32).exp()),
        v((-0.2f32).exp()),
    ];
    for (got, want) in c.image.data().iter().zip(expect) {
        assert!(
            (got - want).abs() < 1e-6,
            "{:?} vs {expect:?}",
            c.image.data()
        );
    }
    assert_eq!(c.stats.events_fnf, 4);
    assert_eq!(c.stats.events_flipped, 2);
    assert_eq!(c.stats.pixels_changed, 4);
    // t_ref at the first row: row 1 keeps e2 (ON), row 2 keeps e1 (OFF), e4, e7 (ON):
    // (0,1) +0.2; (1,2) −0.3 + 0.2; (0,2) +0.2.
    let c = correct(
        Method::Integrate,
        &hand_input(&rs, &ev, &align, 100),
        &every_event,
    )
    .unwrap();
    let expect = [
        0.5,
        0.5,
        v((-0.2f32).exp()),
        0.5,
        v((-0.2f32).exp()),
        v(0.1f32.exp()),
    ];
    for (got, want) in c.image.data().iter().zip(expect) {
        assert!((got - want).abs() < 1e-6, "{:?}", c.image.data());
    }
    // With no exposure, edi is integrate.
    let e = correct(
        Method::Edi,
        &hand_input(&rs, &ev, &align, 100),
        &every_event,
    )
    .unwrap();
    assert_eq!(e.image, c.image);
    assert_eq!(
        e.stats.deblur.unwrap().decision,
        "sharp input (zero exposure)"
    );
}

#[test]
fn bad_input_gives_clear_errors() {
    let rs = FloatImage::filled(2, 3, 3, 0.5).unwrap();
    let ev = hand_events();
    let align = EventToFrame::identity(Geometry::new(2, 3), 2, 3).unwrap();
    let opts = Options::default();
    let msg = |m: Method, i: &CorrectionInput<'_>| correct(m, i, &opts).unwrap_err().to_string();
    for m in Method::ALL {
        // Image vs alignment size.
        let wide = FloatImage::filled(3, 3, 3, 0.5).unwrap();
        let e = msg(m, &hand_input(&wide, &ev, &align, 110));
        assert!(e.contains("3x3") && e.contains("2x3"), "{m}: {e}");
        // Timing height.
        let mut i = hand_input(&rs, &ev, &align, 110);
        i.timing = RowTiming::new(4, 100, 20, 0).unwrap();
        assert!(msg(m, &i).contains("row timing"), "{m}");
        // NaN / inf pixels.
        let mut bad = rs.clone();
        bad.pixel_mut(1, 2)[0] = f32::INFINITY;
        let e = msg(m, &hand_input(&bad, &ev, &align, 110));
        assert!(e.contains("inf") && e.contains("(1, 2)"), "{m}: {e}");
        // t_ref outside the frame's window.
        let e = msg(m, &hand_input(&rs, &ev, &align, 130));
        assert!(
            e.contains("t_ref 130") && e.contains("[100, 120]"),
            "{m}: {e}"
        );
        // Bad thresholds and ε.
        let mut i = hand_input(&rs, &ev, &align, 110);
        i.contrast.neg = 0.0;
        assert!(msg(m, &i).contains("contrast_neg"), "{m}");
        let mut i = hand_input(&rs, &ev, &align, 110);
        i.log_eps = f32::NAN;
        assert!(msg(m, &i).contains("log_eps"), "{m}");
    }
    for m in [Method::Integrate, Method::Edi, Method::Warp, Method::Linear] {
        let empty = EventBuffer::new();
        assert!(
            msg(m, &hand_input(&rs, &empty, &align, 110)).contains("empty"),
            "{m}"
        );
        let mut outside = hand_events();
        outside.x[2] = 2;
        let e = msg(m, &hand_input(&rs, &outside, &align, 110));
        assert!(
            e.contains("event 2 at (2, 1)") && e.contains("2x3"),
            "{m}: {e}"
        );
        let mut unsorted = hand_events();
        unsorted.t.swap(0, 1);
        assert!(msg(m, &hand_input(&rs, &unsorted, &align, 110)).contains("not sorted"));
    }
    // `none` needs no events.
    let empty = EventBuffer::new();
    let c = correct(Method::None, &hand_input(&rs, &empty, &align, 110), &opts).unwrap();
    assert_eq!(c.image, rs);
    // Options.
    assert!(Corrector::new(Options {
        tile: 0,
        ..Options::default()
    })
    .is_err());
}

#[test]
fn auto_denoising_is_off_only_on_a_stream_recorded_as_noise_free() {
    let model = |extra: &str| {
        let t: toml::Table = toml::from_str(&format!(
            "contrast_pos = 0.2\ncontrast_neg = 0.2\nlog_eps = 0.001\n{extra}"
        ))
        .unwrap();
        EventModel::from_simulation(&t).unwrap()
    };
    assert!(model("shot_noise_hz = 0.0\nleak_hz = 0").noise_free);
    // Noise in either, or no record of it (a real recording): not known to be clean.
    assert!(!model("shot_noise_hz = 5.0\nleak_hz = 0.0").noise_free);
    assert!(!model("shot_noise_hz = 0.0\nleak_hz = 0.1").noise_free);
    assert!(!model("").noise_free);
    assert_eq!(Denoise::Auto.for_stream(true), Denoise::Off);
    assert_eq!(Denoise::Auto.for_stream(false), Denoise::Auto);
    // An explicit filter is what the user asked for, clean stream or not.
    let baf = Denoise::Baf { dt_us: 300 };
    assert_eq!(baf.for_stream(true), baf);
}

#[test]
fn missing_metadata_is_named() {
    let t: toml::Table =
        toml::from_str("contrast_pos = 0.2\ncontrast_neg = 0.25\nlog_eps = 0.001").unwrap();
    let m = EventModel::from_simulation(&t).unwrap();
    assert_eq!(
        m.contrast,
        Contrast {
            pos: 0.2,
            neg: 0.25
        }
    );
    assert_eq!(m.log_eps, 0.001);
    let t: toml::Table = toml::from_str("contrast_pos = 0.2\nlog_eps = 0.001").unwrap();
    let e = EventModel::from_simulation(&t).unwrap_err().to_string();
    assert!(e.contains("simulation.contrast_neg"), "{e}");
    let t: toml::Table =
        toml::from_str("contrast_pos = 0.2\ncontrast_neg = \"x\"\nlog_eps = 0").unwrap();
    assert!(EventModel::from_simulation(&t)
        .unwrap_err()
        .to_string()
        .contains("not a number"));
    let t: toml::Table =
        toml::from_str("contrast_pos = -0.2\ncontrast_neg = 0.2\nlog_eps = 0").unwrap();
    assert!(EventModel::from_simulation(&t).is_err());

    use evshutter_rig::sequence::{FrameSensor, Manifest};
    let mut manifest: Manifest = toml::from_str(
        "format = \"evshutter-sequence\"\nformat_version = 1\n[event_sensor]\nwidth = 2\nheight = 3\n",
    )
    .unwrap_or_else(|e| panic!("manifest: {e}"));
    let e = frame_transfer(&manifest).unwrap_err().to_string();
    assert!(
        e.contains("frame_sensor.transfer") && e.contains("unknown transfer"),
        "{e}"
    );
    let mut fs = FrameSensor::new(2, 3, evshutter_rig::device::PixelFormat::Rgb8);
    fs.transfer = Some("gamma".into());
    manifest.frame_sensor = Some(fs.clone());
    assert!(frame_transfer(&manifest)
        .unwrap_err()
        .to_string()
        .contains("gamma"));
    fs.transfer = Some("srgb".into());
    manifest.frame_sensor = Some(fs);
    assert_eq!(frame_transfer(&manifest).unwrap(), Transfer::Srgb);
}

/// A rendered analytic case.
struct Case {
    timing: RowTiming,
    rs: FloatImage,
    events: EventBuffer,
    align: EventToFrame,
    contrast: Contrast,
    scene: AnalyticScene,
}

impl Case {
    fn new(scene: AnalyticScene, timing: RowTiming, contrast: Contrast) -> Self {
        let rs = scene.render_rs(&timing, 24);
        let (s, e) = timing.span_us();
        let events = scene.events(s - 500, e + 500, contrast, EPS, 20);
        let align = EventToFrame::identity(
            Geometry::new(scene.width as u16, scene.height as u16),
            scene.width,
            scene.height,
        )
        .unwrap();
        Self {
            timing,
            rs,
            events,
            align,
            contrast,
            scene,
        }
    }

    fn input(&self, t_ref_us: i64) -> CorrectionInput<'_> {
        CorrectionInput {
            rs: &self.rs,
            timing: self.timing,
            events: self.events.as_slice(),
            t_ref_us,
            contrast: self.contrast,
            log_eps: EPS,
            alignment: &self.align,
        }
    }

    /// PSNR (sRGB-encoded, [0, 1]) of `method` against the GS truth at `t_ref`.
    fn score(&self, method: Method, t_ref: i64, opts: &Options) -> (f64, Correction) {
        let c = correct(method, &self.input(t_ref), opts).unwrap();
        let truth = for_metrics(&self.scene.render_gs(t_ref), Transfer::Srgb);
        (
            psnr(&for_metrics(&c.image, Transfer::Srgb), &truth, 1.0).unwrap(),
            c,
        )
    }
}

fn moving(v: [f64; 2], a: [f64; 2], t0_us: i64) -> Motion {
    Motion {
        velocity: v,
        acceleration: a,
        t0_us,
    }
}

#[test]
fn integrate_and_warp_correct_a_translating_texture() {
    let timing = RowTiming::new(64, 10_000, 4_000, 0).unwrap();
    let scene = AnalyticScene::translating(96, 64, 7, moving([1500.0, 500.0], [0.0; 2], 12_000));
    let case = Case::new(scene, timing, Contrast::symmetric(0.15));
    let opts = Options::default();
    for t_ref in [
        timing.row_mid_us(0),
        timing.middle_mid_us(),
        timing.last_row_mid_us(),
    ] {
        let (none, _) = case.score(Method::None, t_ref, &opts);
        let (integ, c) = case.score(Method::Integrate, t_ref, &opts);
        let (warp, w) = case.score(Method::Warp, t_ref, &opts);
        let (lin, _) = case.score(Method::Linear, t_ref, &opts);
        eprintln!("t_ref {t_ref}: none {none:.2} integrate {integ:.2} warp {warp:.2} linear {lin:.2}; {}; {}", c.stats, w.stats);
        assert!(integ > none + 12.0, "integrate {integ} vs none {none}");
        assert!(warp > none + 12.0, "warp {warp} vs none {none}");
        // Constant velocity is the truth here: the baseline does as well.
        assert!(lin > none + 12.0, "linear {lin} vs none {none}");
    }
}

#[test]
fn warp_follows_acceleration_that_linear_cannot() {
    // d(τ) = 4.5 px/ms·τ + 0.75 px/ms²·τ² around t_ref: the rows above move 6 px, the rows
    // below 12 px — a constant velocity fits neither half.
    let timing = RowTiming::new(64, 10_000, 4_000, 0).unwrap();
    let t_ref = timing.middle_mid_us();
    let scene = AnalyticScene::translating(96, 64, 11, moving([4500.0, 0.0], [1.5e6, 0.0], t_ref));
    let case = Case::new(scene, timing, Contrast::symmetric(0.15));
    let opts = Options::default();
    let (none, _) = case.score(Method::None, t_ref, &opts);
    let (warp, w) = case.score(Method::Warp, t_ref, &opts);
    let (lin, l) = case.score(Method::Linear, t_ref, &opts);
    eprintln!(
        "none {none:.2} warp {warp:.2} linear {lin:.2}\n{}\n{}",
        w.stats, l.stats
    );
    assert!(warp > lin + 8.0, "warp {warp} vs linear {lin}");
    assert!(warp > none + 15.0, "warp {warp} vs none {none}");
}

#[test]
fn edi_deblurs_a_blurry_rs_image() {
    // 3 ms exposure at 2000 px/s: 6 px of blur.
    let timing = RowTiming::new(64, 10_000, 4_000, 3_000).unwrap();
    let scene = AnalyticScene::translating(96, 64, 5, moving([2000.0, 0.0], [0.0; 2], 12_000));
    let case = Case::new(scene, timing, Contrast::symmetric(0.15));
    let opts = Options::default();
    let t_ref = timing.middle_mid_us();
    let (none, _) = case.score(Method::None, t_ref, &opts);
    let (integ, _) = case.score(Method::Integrate, t_ref, &opts);
    let (edi, e) = case.score(Method::Edi, t_ref, &opts);
    eprintln!(
        "blurry: none {none:.2} integrate {integ:.2} edi {edi:.2}; {}",
        e.stats
    );
    assert!(edi > integ + 8.0, "edi {edi} vs integrate {integ}");
    assert!(edi > none + 12.0, "edi {edi} vs none {none}");
    let d = e.stats.deblur.unwrap();
    assert_eq!(d.tiles_deblurred, e.stats.tiles);
}

/// A static textured background with a textured disc moving across it: most tiles see no
/// events.
fn mostly_static(width: usize, height: usize) -> AnalyticScene {
    AnalyticScene {
        width,
        height,
        background: AnalyticLayer {
            texture: AnalyticTexture::new(3),
            motion: Motion::still(),
        },
        disc: Some(Disc {
            layer: AnalyticLayer {
                texture: AnalyticTexture::new(4),
                motion: moving([2500.0, 0.0], [0.0; 2], 12_000),
            },
            centre: [width as f64 * 0.4, height as f64 * 0.5],
            radius: 12.0,
        }),
    }
}

#[test]
fn skipping_changes_nothing_but_the_work() {
    let timing = RowTiming::new(96, 10_000, 4_000, 2_000).unwrap();
    let case = Case::new(mostly_static(128, 96), timing, Contrast::symmetric(0.15));
    let t_ref = timing.middle_mid_us();
    let skip = Options {
        tile: 16,
        ..Options::default()
    };
    let full = Options {
        skip: false,
        ..skip.clone()
    };
    // The network is not exactly the identity where nothing moved, so for it skipping is a
    // decision (event-free tiles keep the RS image), checked below.
    for m in Method::MODEL_FREE {
        let a = correct(m, &case.input(t_ref), &skip).unwrap();
        let b = correct(m, &case.input(t_ref), &full).unwrap();
        assert!(a.image == b.image, "{m}: skipping changed the output");
        if m != Method::None {
            eprintln!("{}", a.stats);
            assert!(
                a.stats.tiles_skipped > a.stats.tiles / 2,
                "{m}: {}",
                a.stats
            );
            assert_eq!(b.stats.tiles_skipped, 0, "{m}");
            assert!(
                a.stats.pixels_changed > 0 && a.stats.pixels_changed == b.stats.pixels_changed,
                "{m}"
            );
        }
    }
    let n = correct(Method::Net, &case.input(t_ref), &skip).unwrap();
    assert!(n.stats.tiles_skipped > n.stats.tiles / 2, "{}", n.stats);
    assert_eq!(n.image.pixel(120, 5), case.rs.pixel(120, 5));
    // Static pixels far from the disc are untouched.
    let c = correct(Method::Edi, &case.input(t_ref), &skip).unwrap();
    assert_eq!(c.image.pixel(120, 5), case.rs.pixel(120, 5));
    let d = c.stats.deblur.unwrap();
    assert!(
        d.tiles_deblurred > 0 && d.tiles_sharp > d.tiles_deblurred,
        "{d:?}"
    );
}

#[test]
fn a_sweep_equals_separate_corrections() {
    let timing = RowTiming::new(48, 10_000, 3_000, 1_500).unwrap();
    let scene = AnalyticScene::translating(64, 48, 9, moving([1200.0, -400.0], [0.0; 2], 11_000));
    let case = Case::new(
        scene,
        timing,
        Contrast {
            pos: 0.15,
            neg: 0.2,
        },
    );
    let t_refs = [12_500, 10_000, 11_000, 13_000, 11_000, 9_400];
    for m in [Method::Integrate, Method::Edi, Method::Linear] {
        let mut corrector = Corrector::new(Options::default()).unwrap();
        let sweep = corrector.sweep(m, &case.input(0), &t_refs).unwrap();
        assert_eq!(sweep.len(), t_refs.len());
        for (c, &t) in sweep.iter().zip(&t_refs) {
            let single = correct(m, &case.input(t), &Options::default()).unwrap();
            assert!(c.image == single.image, "{m} at {t}");
            assert_eq!(c.stats.t_ref_us, t);
        }
    }
    let mut corrector = Corrector::default();
    let e = corrector
        .sweep(Method::Integrate, &case.input(0), &[11_000, 20_000])
        .unwrap_err();
    assert!(e.to_string().contains("t_ref 20000"), "{e}");
}

#[test]
fn homography_alignment_splats_sub_pixel() {
    // The event sensor sees the frame shifted by half a pixel: events at event pixel x land at
    // frame x + 0.5, half on each neighbour.
    let rs = FloatImage::filled(4, 3, 1, 0.5).unwrap();
    let mut ev = EventBuffer::new();
    ev.push(1, 2, 105, true);
    let align = EventToFrame::homography(
        Geometry::new(4, 3),
        4,
        3,
        Homography::from_row_major([1.0, 0.0, 0.5, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]),
    )
    .unwrap();
    let input = CorrectionInput {
        rs: &rs,
        timing: RowTiming::new(3, 100, 20, 0).unwrap(),
        events: ev.as_slice(),
        t_ref_us: 100,
        contrast: Contrast::symmetric(0.2),
        log_eps: 0.0,
        alignment: &align,
    };
    // One event has no neighbour: denoising would remove it (a test of its own, denoise.rs).
    let opts = Options {
        denoise: Denoise::Off,
        min_tile_events: 1,
        shrink_single_events: false,
        ..Options::default()
    };
    let c = correct(Method::Integrate, &input, &opts).unwrap();
    let g = (-0.1f32).exp() * 0.5;
    assert!((c.image.pixel(1, 2)[0] - g).abs() < 1e-6);
    assert!((c.image.pixel(2, 2)[0] - g).abs() < 1e-6);
    assert_eq!(c.image.pixel(0, 2)[0], 0.5);
}

#[test]
fn contrast_is_estimated_from_the_data() {
    let timing = RowTiming::new(64, 10_000, 6_000, 0).unwrap();
    let scene = AnalyticScene::translating(96, 64, 13, moving([1500.0, 600.0], [0.0; 2], 13_000));
    let truth = Contrast {
        pos: 0.15,
        neg: 0.15,
    };
    let case = Case::new(scene, timing, truth);
    let mut input = case.input(timing.middle_mid_us());
    input.contrast = Contrast::symmetric(1.0); // not used
    let est = estimate_contrast(&input, &Options::default()).unwrap();
    let (none, _) = case.score(Method::None, input.t_ref_us, &Options::default());
    let (warp, w) = case.score(Method::Warp, input.t_ref_us, &Options::default());
    eprintln!("{est:?} none {none:.2} warp {warp:.2} {}", w.stats);
    assert!((est.contrast.pos - 0.15).abs() < 0.03, "{est:?}");
    assert!((est.contrast.neg - 0.15).abs() < 0.03, "{est:?}");
}

#[test]
fn row_bands_do_not_change_the_result() {
    // Sub-pixel events (half a pixel down and right) on a frame of 8 tile rows: any split into
    // row bands must give the same image as one band.
    let timing = RowTiming::new(64, 10_000, 3_000, 1_000).unwrap();
    let scene = AnalyticScene::translating(48, 64, 17, moving([900.0, 700.0], [0.0; 2], 11_500));
    let mut case = Case::new(
        scene,
        timing,
        Contrast {
            pos: 0.15,
            neg: 0.2,
        },
    );
    case.align = EventToFrame::homography(
        Geometry::new(48, 64),
        48,
        64,
        Homography::from_row_major([1.0, 0.0, 0.5, 0.0, 1.0, 0.5, 0.0, 0.0, 1.0]),
    )
    .unwrap();
    let opts = Options {
        tile: 8,
        ..Options::default()
    };
    for m in [Method::Integrate, Method::Edi] {
        let run = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| correct(m, &case.input(11_000), &opts).unwrap())
        };
        let one = run(1);
        assert!(one.stats.pixels_changed > 1000, "{}", one.stats);
        for threads in [2, 3, 8] {
            let c = run(threads);
            assert!(c.image == one.image, "{m}: {threads} bands differ from one");
            assert_eq!(c.stats.events_fnf, one.stats.events_fnf, "{m}");
            assert_eq!(c.stats.events_exposure, one.stats.events_exposure, "{m}");
        }
    }
}

#[test]
fn warp_copes_with_sparse_events() {
    // Every sixth event only (as if the sensor missed most threshold crossings) of a slow
    // motion: integrate's per-pixel counts are wrong now, but the motion is still there to be
    // found — from about four tiles' worth of events per estimate.
    let timing = RowTiming::new(128, 10_000, 6_000, 0).unwrap();
    let t_ref = timing.middle_mid_us();
    let scene = AnalyticScene::translating(192, 128, 21, moving([400.0, 150.0], [0.0; 2], t_ref));
    let mut case = Case::new(scene, timing, Contrast::symmetric(0.2));
    let keep = case.events.len() / 6;
    let mut thin = EventBuffer::new();
    for k in 0..keep {
        let i = k * 6;
        thin.push(
            case.events.x[i],
            case.events.y[i],
            case.events.t[i],
            case.events.on[i],
        );
    }
    case.events = thin;
    let opts = Options::default();
    let (none, _) = case.score(Method::None, t_ref, &opts);
    let (integ, _) = case.score(Method::Integrate, t_ref, &opts);
    let (warp, w) = case.score(Method::Warp, t_ref, &opts);
    let (lin, _) = case.score(Method::Linear, t_ref, &opts);
    eprintln!("sparse ({keep} events): none {none:.2} integrate {integ:.2} warp {warp:.2} linear {lin:.2}; {}", w.stats);
    assert!(
        warp > none + 5.0 && warp > integ + 4.0,
        "warp {warp}, none {none}, integrate {integ}"
    );
    assert!(lin > none + 6.0);
}

/// Do no harm: the disc's motion must not move the still background around it. Without the
/// events' check the warp moved it (`static-mostly` lost 9 dB to `none` on the benchmark); the
/// pixels it reverts are counted.
#[test]
fn warp_falls_back_where_the_events_contradict_it() {
    let timing = RowTiming::new(96, 10_000, 4_000, 0).unwrap();
    let case = Case::new(mostly_static(128, 96), timing, Contrast::symmetric(0.15));
    let t_ref = timing.middle_mid_us();
    let opts = Options::default();
    let (none, _) = case.score(Method::None, t_ref, &opts);
    for method in [Method::Warp, Method::Linear] {
        let (got, c) = case.score(method, t_ref, &opts);
        let m = c.stats.motion.clone().unwrap();
        eprintln!("{method}: none {none:.2} → {got:.2}; {}", c.stats);
        assert!(got > none - 0.5, "{method} {got} vs none {none}");
        assert!(m.pixels_fallback > 0, "{method}: nothing fell back: {m:?}");
        assert!(m.pixels_fallback <= c.stats.tiles * 32 * 32);
    }
}

/// The fast search (the default) against the previous exhaustive one on a translating and an
/// accelerating texture: within 1 dB, with fewer evaluations.
#[test]
fn fast_search_matches_the_exhaustive_one() {
    let timing = RowTiming::new(64, 10_000, 4_000, 0).unwrap();
    let t_ref = timing.middle_mid_us();
    for (v, a) in [([1500.0, 500.0], [0.0; 2]), ([4500.0, 0.0], [1.5e6, 0.0])] {
        let scene = AnalyticScene::translating(96, 64, 11, moving(v, a, t_ref));
        let case = Case::new(scene, timing, Contrast::symmetric(0.15));
        let mut scores = Vec::new();
        for search in [Search::Fast, Search::Exhaustive] {
            let opts = Options {
                motion: MotionOptions {
                    search,
                    ..MotionOptions::default()
                },
                ..Options::default()
            };
            let (p, c) = case.score(Method::Warp, t_ref, &opts);
            scores.push((p, c.stats.motion.unwrap().evaluations));
        }
        let [(fast, n_fast), (exh, n_exh)] = scores[..] else {
            unreachable!()
        };
        eprintln!("v {v:?} a {a:?}: fast {fast:.2} dB / {n_fast} evaluations, exhaustive {exh:.2} / {n_exh}");
        assert!(fast > exh - 1.0, "fast {fast} vs exhaustive {exh}");
        assert!(n_fast * 10 < n_exh * 8, "{n_fast} vs {n_exh} evaluations");
    }
}

/// One frame of a live run: PSNR of the correction and of the RS input against the GS truth,
/// the motion search's evaluations and its warm-started tiles.
struct LiveFrame {
    psnr: f64,
    none: f64,
    evaluations: usize,
    tiles_warm: usize,
}

/// Corrects `frames` in order with one `Corrector` (`warm_start` on or off), as a preview does.
fn live_run(frames: &[Case], warm_start: bool) -> Vec<LiveFrame> {
    let mut corrector = Corrector::new(Options {
        warm_start,
        ..Options::default()
    })
    .unwrap();
    frames
        .iter()
        .map(|case| {
            let t_ref = case.timing.middle_mid_us();
            let c = corrector.correct(Method::Warp, &case.input(t_ref)).unwrap();
            let truth = for_metrics(&case.scene.render_gs(t_ref), Transfer::Srgb);
            let psnr_of =
                |img: &FloatImage| psnr(&for_metrics(img, Transfer::Srgb), &truth, 1.0).unwrap();
            let m = c.stats.motion.unwrap();
            LiveFrame {
                psnr: psnr_of(&c.image),
                none: psnr_of(&case.rs),
                evaluations: m.evaluations,
                tiles_warm: m.tiles_warm,
            }
        })
        .collect()
}

/// A live preview: consecutive frames of one accelerating sequence, corrected frame after frame
/// by one `Corrector`. With `warm_start` every frame after the first starts from the previous
/// one's trajectories: as accurate, fewer evaluations.
#[test]
fn warm_start_needs_fewer_evaluations_at_the_same_accuracy() {
    let frame_us = 5_000;
    let scene = AnalyticScene::translating(96, 64, 11, moving([3000.0, 800.0], [2e5, 0.0], 10_000));
    let frames: Vec<Case> = (0..3)
        .map(|i| {
            let t = RowTiming::new(64, 10_000 + i * frame_us, 4_000, 0).unwrap();
            Case::new(scene.clone(), t, Contrast::symmetric(0.15))
        })
        .collect();
    let runs = [live_run(&frames, false), live_run(&frames, true)];
    for (k, (cold, warm)) in runs[0].iter().zip(&runs[1]).enumerate() {
        eprintln!(
            "frame {k}: cold {:.2} dB / {} evaluations, warm {:.2} / {} ({} tiles warm)",
            cold.psnr, cold.evaluations, warm.psnr, warm.evaluations, warm.tiles_warm
        );
        // The first frame has nothing to start from; a live chain's cold searches keep the
        // ascent's straight lines (`Plan::live`), so it costs no more than a lone frame.
        let first = k == 0;
        assert_eq!(
            warm.tiles_warm == 0,
            first,
            "frame {k}: {} tiles warm",
            warm.tiles_warm
        );
        assert!(
            warm.evaluations < cold.evaluations + usize::from(first),
            "frame {k}: {} vs {} evaluations",
            warm.evaluations,
            cold.evaluations
        );
        assert!(
            warm.psnr > cold.psnr - 0.3,
            "frame {k}: warm {} vs cold {} dB",
            warm.psnr,
            cold.psnr
        );
    }
}

/// A live preview where motion appears suddenly: four frames of a texture drifting too slowly
/// to correct (tiles judged at rest), then eight of it moving fast. Warm-started tiles that were
/// at rest only take a quick look from rest (and are searched cold once every 4 frames), but a
/// tile whose event count changes by more than 2× is searched cold: the new motion is found in
/// the frame it appears, no frame is made worse than its RS input, and the sequence is as
/// accurate as with every frame searched cold, for far fewer evaluations.
#[test]
fn warm_start_finds_motion_that_appears_suddenly() {
    let frame_us = 5_000;
    let slow = AnalyticScene::translating(96, 64, 11, moving([60.0, 0.0], [0.0, 0.0], 10_000));
    let fast = AnalyticScene::translating(96, 64, 11, moving([2500.0, 700.0], [0.0, 0.0], 10_000));
    let frames: Vec<Case> = (0..12)
        .map(|i| {
            let t = RowTiming::new(64, 10_000 + i * frame_us, 4_000, 0).unwrap();
            let scene = if i < 4 { slow.clone() } else { fast.clone() };
            Case::new(scene, t, Contrast::symmetric(0.15))
        })
        .collect();
    let runs = [live_run(&frames, false), live_run(&frames, true)];
    let (mut cold_sum, mut warm_sum, mut cold_ev, mut warm_ev) = (0.0, 0.0, 0, 0);
    for (k, (cold, warm)) in runs[0].iter().zip(&runs[1]).enumerate() {
        eprintln!(
            "frame {k}: none {:.2} dB, cold {:.2} dB / {} evaluations, warm {:.2} / {}",
            cold.none, cold.psnr, cold.evaluations, warm.psnr, warm.evaluations
        );
        assert!(
            warm.psnr > warm.none - 0.5,
            "frame {k}: warm {} vs none {} dB",
            warm.psnr,
            warm.none
        );
        assert!(
            warm.psnr > cold.psnr - 0.5,
            "frame {k}: warm {} vs cold {} dB",
            warm.psnr,
            cold.psnr
        );
        cold_sum += cold.psnr;
        warm_sum += warm.psnr;
        cold_ev += cold.evaluations;
        warm_ev += warm.evaluations;
    }
    let n = frames.len() as f64;
    eprintln!(
        "mean: cold {:.2} dB / {cold_ev} evaluations, warm {:.2} / {warm_ev}",
        cold_sum / n,
        warm_sum / n
    );
    // (Since the cold search estimates only the anchor tiles, the warm start saves less:
    // measured 3,566 vs 5,680 evaluations; a lone frame's lines are on the lattice.)
    assert!(
        warm_ev * 4 < cold_ev * 3,
        "{warm_ev} vs {cold_ev} evaluations"
    );
    assert!(warm_sum / n > cold_sum / n - 0.3);
}
