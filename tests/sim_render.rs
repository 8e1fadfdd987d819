//! The simulator's scene renderer: exactness against closed-form images, occlusion, numerical
//! stability, determinism.
use crate::common;

use std::f64::consts::PI;

use evshutter::image::FloatImage;
use evshutter::sim::builtin;
use evshutter::sim::spec::{parse_scene, BuildOptions};
use evshutter::sim::texture::{Wave, Waves};
use evshutter::sim::{
    render, render_gs, render_luma, render_rs, Illumination, Layer, MotionPath, Object, Param,
    Profile, Scene, Shape, Texture, View,
};
use evshutter::timing::RowTiming;

/// PSNR in dB against a peak of 1 (a small local helper; the metrics module is elsewhere).
fn psnr(a: &FloatImage, b: &FloatImage) -> f64 {
    assert_eq!(a.dims(), b.dims());
    let mse = a
        .data()
        .iter()
        .zip(b.data())
        .map(|(x, y)| ((x - y) as f64).powi(2))
        .sum::<f64>()
        / a.data().len() as f64;
    10.0 * (1.0 / mse.max(1e-30)).log10()
}

fn all_finite(img: &FloatImage) -> bool {
    img.first_non_finite().is_none()
}

/// A smooth analytic texture: three plane waves in different directions and colours.
fn waves() -> Waves {
    Waves {
        offset: [0.5, 0.45, 0.4],
        waves: vec![
            Wave {
                freq: (1.0 / 37.0, 0.0),
                amplitude: [0.2, 0.15, 0.1],
                phase: 0.3,
            },
            Wave {
                freq: (1.0 / 23.0, 1.0 / 51.0),
                amplitude: [0.08, 0.1, 0.12],
                phase: 1.1,
            },
            Wave {
                freq: (-1.0 / 61.0, 1.0 / 29.0),
                amplitude: [0.06, 0.05, 0.09],
                phase: 2.0,
            },
        ],
    }
}

fn sinc(x: f64) -> f64 {
    if x == 0.0 {
        1.0
    } else {
        (PI * x).sin() / (PI * x)
    }
}

/// The closed form of a waves texture translated horizontally by `shift(y)` pixels and box
/// averaged over a horizontal blur of `blur(y)` pixels: each wave is attenuated by the pixel's
/// box filter (one sinc per axis) and the blur box (one sinc of the blur length).
fn analytic(
    w: &Waves,
    width: usize,
    height: usize,
    shift: impl Fn(usize) -> f64,
    blur: impl Fn(usize) -> f64,
) -> FloatImage {
    FloatImage::from_fn(width, height, 3, |x, y, p| {
        for (c, out) in p.iter_mut().enumerate() {
            let mut v = w.offset[c] as f64;
            for wave in &w.waves {
                let (fu, fv) = wave.freq;
                let u = x as f64 - shift(y);
                let att = sinc(fu) * sinc(fv) * sinc(fu * blur(y));
                v += wave.amplitude[c] as f64
                    * att
                    * (2.0 * PI * (fu * u + fv * y as f64) + wave.phase).cos();
            }
            *out = v as f32;
        }
    })
    .unwrap()
}

fn panning_waves(width: usize, height: usize, v_px_s: f64) -> Scene {
    let mut bg = Layer::still(Texture::Waves(waves()));
    bg.motion = MotionPath::translating(v_px_s, 0.0);
    Scene::new(
        "waves",
        width,
        height,
        bg,
        Vec::new(),
        Illumination::default(),
    )
}

#[test]
fn rs_skew_of_a_horizontal_pan_is_the_analytic_skew() {
    let (w, h, v) = (240, 160, 1500.0);
    let origin = 123_456_789;
    let scene = panning_waves(w, h, v).with_origin(origin);
    let timing = RowTiming::new(h as u32, origin + 40_000, 20_000, 0).unwrap();
    let rs = render_rs(&scene, &timing).unwrap();
    let reference = analytic(
        &waves(),
        w,
        h,
        |y| v * (timing.row_mid_us(y as u32) - origin) as f64 * 1e-6,
        |_| 0.0,
    );
    let p = psnr(&rs, &reference);
    assert!(p >= 50.0, "RS vs analytic skew: {p:.1} dB");
    // The skew is real (30 px over the image): a GS frame at row 0's time is far from it.
    let gs = render_gs(&scene, timing.row_mid_us(0));
    let p_gs = psnr(&gs, &reference);
    assert!(p_gs < 30.0, "GS vs RS reference: {p_gs:.1} dB");
    eprintln!("RS skew: {p:.1} dB (GS at row 0: {p_gs:.1} dB)");
}

#[test]
fn motion_blur_of_a_pan_is_the_analytic_box_blur() {
    let (w, h, v) = (200, 120, 1500.0);
    let scene = panning_waves(w, h, v);
    // Odd exposure: the window is [mid − 3 500, mid + 3 501) µs.
    let exposure = 7_001;
    for (readout, t0) in [(0, 50_000), (15_000, 90_000)] {
        let timing = RowTiming::new(h as u32, t0, readout, exposure).unwrap();
        let (blurry, stats) = render::<3>(&scene, &View::of(&scene), &timing).unwrap();
        let centre = |y: usize| {
            let (s, e) = timing.row_window_us(y as u32);
            (s + e) as f64 * 0.5 * 1e-6
        };
        let reference = analytic(
            &waves(),
            w,
            h,
            |y| v * centre(y),
            |_| v * exposure as f64 * 1e-6,
        );
        let p = psnr(&blurry, &reference);
        assert!(
            p >= 50.0,
            "readout {readout}: blur vs analytic box blur: {p:.1} dB"
        );
        assert!(stats.max_spacing_px <= 0.5 + 1e-9, "{stats:?}");
        // 10.5 px of blur at ≤ 0.5 px per sample.
        assert!(stats.max_samples_per_row >= 21, "{stats:?}");
        // The blur is real: the sharp RS image is far from it.
        let sharp = render_rs(
            &scene,
            &RowTiming {
                exposure_us: 0,
                ..timing
            },
        )
        .unwrap();
        assert!(psnr(&sharp, &reference) < 40.0);
        eprintln!("blur (readout {readout}): {p:.1} dB, {stats:?}");
    }
}

#[test]
fn illumination_change_is_integrated_over_the_exposure() {
    // Grey 0.5 brightening by 1 EV per second: 2^t·0.5.
    let scene = Scene::new(
        "flash",
        16,
        8,
        Layer::still(Texture::solid([0.5; 3])),
        Vec::new(),
        Illumination {
            ev: Param::linear(0.0, 1.0),
        },
    );
    let gs = render_gs(&scene, 1_000_000);
    assert!((gs.pixel(3, 3)[0] - 1.0).abs() < 1e-6);
    // Mean of 0.5·2^t over [0, 1 s] = 0.5/ln 2.
    let timing = RowTiming::global(8, 500_000, 1_000_000).unwrap();
    let blurry = render_rs(&scene, &timing).unwrap();
    let want = 0.5 / std::f64::consts::LN_2;
    for v in blurry.data() {
        assert!((*v as f64 - want).abs() < 1e-4, "{v} vs {want}");
    }
}

fn solid_rect(name: &str, colour: [f32; 3], at: (f64, f64), half: f64, depth: f64) -> Object {
    Object {
        name: name.into(),
        layer: Layer::still(Texture::solid(colour)),
        position: at,
        shape: Shape::Rect {
            half_w: half,
            half_h: half,
        },
        depth,
    }
}

#[test]
fn nearer_objects_occlude_farther_ones() {
    let red = [1.0, 0.0, 0.0];
    let green = [0.0, 1.0, 0.0];
    let bg = [0.1, 0.1, 0.1];
    let make = |red_depth: f64, green_depth: f64| {
        Scene::new(
            "occlusion",
            100,
            100,
            Layer::still(Texture::solid(bg)),
            vec![
                solid_rect("red", red, (40.0, 40.0), 20.0, red_depth),
                solid_rect("green", green, (60.0, 60.0), 20.0, green_depth),
            ],
            Illumination::default(),
        )
    };
    let front_red = render_gs(&make(1.0, 2.0), 0);
    assert_eq!(front_red.pixel(50, 50), &red[..], "overlap, red nearer");
    assert_eq!(front_red.pixel(30, 30), &red[..]);
    assert_eq!(front_red.pixel(70, 70), &green[..]);
    assert_eq!(front_red.pixel(5, 95), &bg[..]);
    let front_green = render_gs(&make(2.0, 1.0), 0);
    assert_eq!(
        front_green.pixel(50, 50),
        &green[..],
        "overlap, green nearer"
    );
    assert_eq!(front_green.pixel(30, 30), &red[..]);
    // An edge pixel is a blend (anti-aliasing): the rect edge at x = 20 passes through pixel
    // centre 20, half covered.
    let e = front_red.pixel(20, 40);
    assert!(
        (e[0] - 0.55).abs() < 1e-6 && (e[1] - 0.05).abs() < 1e-6,
        "{e:?}"
    );
    // A moving occluder: the red square slides right over the green one and stays in front.
    let mut moving = make(1.0, 2.0);
    let red_obj = moving.objects.iter_mut().find(|o| o.name == "red").unwrap();
    red_obj.layer.motion = MotionPath::translating(20_000.0, 0.0);
    let later = render_gs(&moving, 1_000); // 20 px to the right: centre (60, 40)
    assert_eq!(later.pixel(60, 55), &red[..]);
    assert_eq!(later.pixel(60, 65), &green[..]);
    assert_eq!(later.pixel(30, 30), &bg[..]);
}

#[test]
fn far_time_offsets_are_exact() {
    let opts = BuildOptions {
        width: Some(160),
        ..BuildOptions::default()
    };
    for name in ["demo", "jerky", "objects"] {
        let near = builtin::scene(name, &opts).unwrap();
        let far = near.clone().with_origin(1 << 40);
        let t = 37_777;
        let timing_near = RowTiming::new(near.height as u32, t, 6_000, 3_000).unwrap();
        let timing_far = RowTiming::new(near.height as u32, (1 << 40) + t, 6_000, 3_000).unwrap();
        assert_eq!(
            render_gs(&near, t),
            render_gs(&far, (1 << 40) + t),
            "{name}"
        );
        assert_eq!(
            render_rs(&near, &timing_near).unwrap(),
            render_rs(&far, &timing_far).unwrap(),
            "{name}"
        );
        // And a scene whose origin is 0 rendered 2^40 µs (12.7 days) later is still an image
        // (sharp and blurred; small, as an accelerating pan is fast by then).
        let small = builtin::scene(
            name,
            &BuildOptions {
                width: Some(40),
                ..BuildOptions::default()
            },
        )
        .unwrap();
        let late = RowTiming::new(small.height as u32, (1 << 40) + t, 6_000, 3_000).unwrap();
        for timing in [
            late,
            RowTiming {
                exposure_us: 0,
                ..late
            },
        ] {
            let img = render_rs(&small, &timing).unwrap();
            assert!(all_finite(&img), "{name}");
            assert!(img.data().iter().all(|&v| v >= 0.0), "{name}");
        }
    }
}

#[test]
fn hours_long_sequences_stay_finite() {
    let opts = BuildOptions {
        width: Some(48),
        ..BuildOptions::default()
    };
    let three_hours = 3 * 3600 * 1_000_000i64;
    for name in builtin::names() {
        let scene = builtin::scene(name, &opts).unwrap();
        for t in [three_hours, three_hours + 123_457] {
            let gs = render_gs(&scene, t);
            let luma = render_luma(&scene, t);
            let timing = RowTiming::new(scene.height as u32, t, 6_000, 500).unwrap();
            let blurry = render_rs(&scene, &timing).unwrap();
            for (what, img) in [("gs", &gs), ("luma", &luma), ("blurry", &blurry)] {
                assert!(
                    all_finite(img),
                    "{name} {what} at {t}: {:?}",
                    img.first_non_finite()
                );
                assert!(img.data().iter().all(|&v| v >= 0.0), "{name} {what}");
            }
            assert!(
                scene.max_displacement_px(t, t + 2_000).is_finite(),
                "{name}"
            );
        }
    }
}

#[test]
fn black_saturated_and_high_contrast_pixels_stay_exact_and_finite() {
    let spec = r#"
        width = 64
        height = 48
        [background]
        texture = { kind = "noise", size = 64, cell = 8, octaves = 4, range = [0.0, 1e4] }
        motion = { tx = { velocity = 3000 }, rotation = { profile = "oscillating", amplitude = 0.2, freq_hz = 9 } }
        [[objects]]
        position = [20, 24]
        shape = { kind = "circle", radius = 10 }
        texture = { kind = "solid", colour = 0 }
        motion = { ty = { velocity = -800 } }
        [[objects]]
        position = [45, 24]
        shape = { kind = "rect", width = 16, height = 16 }
        texture = { kind = "solid", colour = 3e30 }
        [illumination]
        ev = { profile = "oscillating", amplitude = 8, freq_hz = 20 }
    "#;
    let scene = parse_scene(spec, "contrast", &BuildOptions::default()).unwrap();
    for t in [0, 1_000, 12_345, 1 << 40] {
        let timing = RowTiming::new(48, t, 5_000, 4_000).unwrap();
        for img in [
            render_gs(&scene, t),
            render_luma(&scene, t),
            render_rs(&scene, &timing).unwrap(),
        ] {
            assert!(all_finite(&img), "{t}: {:?}", img.first_non_finite());
            assert!(img.data().iter().all(|&v| v >= 0.0));
        }
    }
    // At the origin (gain 1): the black disc is exactly 0 inside, the bright box exactly 3e30.
    let gs = render_gs(&scene, 0);
    assert_eq!(gs.pixel(20, 24), &[0.0; 3][..]);
    assert_eq!(gs.pixel(45, 24), &[3e30f32; 3][..]);
}

#[test]
fn equal_seeds_give_identical_renders_and_seeds_matter() {
    let build = |seed| {
        builtin::scene(
            "demo",
            &BuildOptions {
                width: Some(120),
                seed: Some(seed),
                ..BuildOptions::default()
            },
        )
        .unwrap()
    };
    let timing = RowTiming::new(build(1).height as u32, 20_000, 8_000, 4_000).unwrap();
    let a = render_rs(&build(5), &timing).unwrap();
    assert_eq!(a, render_rs(&build(5), &timing).unwrap());
    assert_ne!(a, render_rs(&build(6), &timing).unwrap());
    // Independent of the thread count.
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let single = one.install(|| render_rs(&build(5), &timing).unwrap());
    assert_eq!(a, single);
}

#[test]
fn each_rs_row_is_the_latent_row_at_its_own_time() {
    let scene = builtin::scene(
        "demo",
        &BuildOptions {
            width: Some(150),
            ..BuildOptions::default()
        },
    )
    .unwrap();
    let timing = RowTiming::new(scene.height as u32, 250_000, 9_000, 0).unwrap();
    let rs = render_rs(&scene, &timing).unwrap();
    for y in [0, 17, scene.height / 2, scene.height - 1] {
        let gs = render_gs(&scene, timing.row_mid_us(y as u32));
        assert_eq!(rs.row(y), gs.row(y), "row {y}");
    }
    // Luminance renders agree with the luminance of the colour render.
    let luma = render_luma(&scene, 250_000);
    let from_rgb = render_gs(&scene, 250_000).luminance();
    assert!(psnr(&luma, &from_rgb) > 100.0);
}

#[test]
fn displacement_bounds_follow_the_motion() {
    let pan = panning_waves(100, 50, 2_000.0);
    // 2000 px/s for 10 ms.
    assert!((pan.max_displacement_px(0, 10_000) - 20.0).abs() < 1e-9);
    assert!((pan.max_displacement_px(10_000, 0) - 20.0).abs() < 1e-9);
    let still = Scene::new(
        "still",
        10,
        10,
        Layer::still(Texture::solid([0.2; 3])),
        vec![],
        Illumination::default(),
    );
    assert_eq!(still.max_displacement_px(0, 1_000_000), 0.0);
    // Rotation: the corners are farthest from the centre; arc length = r·ω·t.
    let mut bg = Layer::still(Texture::solid([0.2; 3]));
    bg.motion.rotation = Param::linear(0.0, 1.0);
    let rot = Scene::new("rot", 101, 51, bg, vec![], Illumination::default());
    let r = (50.0f64).hypot(25.0);
    let d = rot.max_displacement_px(0, 100_000);
    assert!((d - r * 0.1).abs() < 1e-3 * r, "{d} vs {}", r * 0.1);
    // An oscillation that returns to its start over the window still travels: the bound is
    // the path length (4·amplitude per period), not the net displacement.
    let mut bg = Layer::still(Texture::solid([0.2; 3]));
    bg.motion.tx = Param {
        start: 0.0,
        profile: Profile::Oscillating {
            amplitude: 10.0,
            freq_hz: 10.0,
            phase: 0.0,
        },
    };
    let osc = Scene::new("osc", 50, 50, bg, vec![], Illumination::default());
    let d = osc.max_displacement_px(0, 100_000);
    assert!((d - 40.0).abs() < 0.2, "{d}");
    // Adaptive sub-sampling: an accelerating pan gets more samples where it is faster.
    let accel = builtin::scene(
        "accelerate",
        &BuildOptions {
            width: Some(200),
            ..BuildOptions::default()
        },
    )
    .unwrap();
    let slow = accel.schedule(0, 20_000, 0.5, 4096);
    let fast = accel.schedule(4_000_000, 4_020_000, 0.5, 4096);
    assert!(slow.spacing_px <= 0.5 && fast.spacing_px <= 0.5);
    assert!(
        fast.samples.len() > 10 * slow.samples.len(),
        "{} vs {}",
        fast.samples.len(),
        slow.samples.len()
    );
    let wsum: f64 = fast.samples.iter().map(|s| s.1).sum();
    assert!((wsum - 1.0).abs() < 1e-12);
}

#[test]
fn every_builtin_scene_renders() {
    for name in builtin::names() {
        let scene = builtin::scene(
            name,
            &BuildOptions {
                width: Some(194),
                ..BuildOptions::default()
            },
        )
        .unwrap();
        assert_eq!(scene.width, 194);
        let img = render_gs(&scene, 100_000);
        assert!(all_finite(&img));
        let (lo, hi) = img
            .data()
            .iter()
            .fold((f32::MAX, f32::MIN), |(l, h), &v| (l.min(v), h.max(v)));
        assert!(
            hi > lo + 0.1,
            "{name}: a textured image, not flat ({lo}..{hi})"
        );
        // Everything moves but a still board under blinking light (`calib-board`).
        let only_light = scene.background.motion.is_still()
            && scene.objects.iter().all(|o| o.layer.motion.is_still())
            && !scene.illumination.ev.is_fixed();
        if only_light {
            assert_eq!(scene.max_displacement_px(100_000, 110_000), 0.0, "{name}");
        } else {
            assert!(scene.max_displacement_px(100_000, 110_000) > 0.1, "{name}");
        }
    }
    let e = builtin::scene("nope", &BuildOptions::default()).unwrap_err();
    assert!(e.to_string().contains("demo"), "{e}");
}

#[test]
fn image_file_textures_render() {
    let Some(path) = common::shared_file("textures/coffee.png") else {
        return;
    };
    let spec = format!(
        "width = 120\nheight = 80\n[background]\ntexture = {{ kind = \"image\", path = \"{}\" }}\ntexels_per_px = 5\nmotion = {{ tx = {{ velocity = 700 }} }}\n",
        path.display()
    );
    let scene = parse_scene(&spec, "coffee", &BuildOptions::default()).unwrap();
    let img = render_gs(&scene, 10_000);
    assert!(all_finite(&img));
    // Shown at 1/5 scale (mip-mapped): the mean stays the photograph's mean.
    let photo = evshutter::image::io::load(&path, evshutter::image::Transfer::Srgb).unwrap();
    let mean =
        |i: &FloatImage| i.data().iter().map(|&v| v as f64).sum::<f64>() / i.data().len() as f64;
    assert!(
        (mean(&img) - mean(&photo)).abs() < 0.1 * mean(&photo),
        "{} vs {}",
        mean(&img),
        mean(&photo)
    );
}
