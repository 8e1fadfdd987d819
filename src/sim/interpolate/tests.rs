//! Simulator behaviour on scenes whose answer is known exactly.
use super::*;
use crate::image::FloatImage;
use crate::sim::flow::FlowParams;

/// A linear-light horizontal+vertical wave pattern shifted right by `shift` px.
fn waves(w: usize, h: usize, shift: f32) -> FloatImage {
    FloatImage::from_fn(w, h, 1, |x, y, p| {
        let (x, y) = (x as f32 - shift, y as f32);
        p[0] = 0.5
            + 0.15 * (0.21 * x + 0.05 * y).sin()
            + 0.1 * (0.07 * x - 0.31 * y + 1.0).sin()
            + 0.08 * (0.5 * x + 0.4 * y + 2.0).sin();
    })
    .unwrap()
}

fn psnr(a: &FloatImage, b: &FloatImage, x0: usize, x1: usize) -> f64 {
    let (w, h, c) = a.dims();
    let mut se = 0.0f64;
    let mut n = 0usize;
    for y in 0..h {
        for x in x0..x1.min(w) {
            for ch in 0..c {
                let d = (a.pixel(x, y)[ch] - b.pixel(x, y)[ch]) as f64;
                se += d * d;
                n += 1;
            }
        }
    }
    10.0 * (1.0 / (se / n as f64)).log10()
}

fn settings(readout: i64, exposure: i64, frames: RsFrames) -> RsSimSettings {
    RsSimSettings {
        readout_us: readout,
        exposure_us: exposure,
        interpolation: Interpolation::default(),
        frames,
        t_refs: vec![RefTime::MiddleRow],
        flow: FlowParams::default(),
    }
}

#[test]
fn global_shutter_at_a_frame_time_is_that_frame() {
    let frames: Vec<_> = (0..3)
        .map(|k| (k * 6250, waves(64, 48, 2.6 * k as f32)))
        .collect();
    let seq = GsSequence::from_images(frames.clone()).unwrap();
    let sim = simulate_rs_from_gs(&seq, &settings(0, 0, RsFrames::At(vec![6250, 12500]))).unwrap();
    assert_eq!(sim.frames.len(), 2);
    assert_eq!(sim.frames[0].sharp, frames[1].1);
    assert_eq!(sim.frames[0].gt, vec![(6250, frames[1].1.clone())]);
    // The last frame time belongs to the last pair.
    assert_eq!(sim.frames[1].sharp, frames[2].1);
    assert!(sim.frames[0].blurry.is_none());
    // A 2.6 px shift needs 3 steps (vid2e rule on the estimated flow).
    assert_eq!(sim.stats.pairs.len(), 2);
    for p in &sim.stats.pairs {
        assert!((p.max_displacement_px - 2.6).abs() < 0.3, "{p:?}");
        assert_eq!(p.steps, 3, "{p:?}");
    }
    assert_eq!(sim.stats.interpolated_frames, 4);
}

#[test]
fn eq1_averages_the_piecewise_linear_latent_video() {
    // Flat frames (no motion, N = 1): the latent video is the linear blend of the frames, so
    // a blurry row's value is the exact mean of a piecewise-linear brightness curve.
    let flat = |v: f32| FloatImage::filled(16, 20, 3, v).unwrap();
    let seq = GsSequence::from_images(vec![(0, flat(0.0)), (1000, flat(1.0)), (2000, flat(0.5))])
        .unwrap();
    let mut s = settings(0, 1000, RsFrames::At(vec![1000]));
    s.t_refs = vec![RefTime::OffsetUs(-250), RefTime::OffsetUs(500)];
    let sim = simulate_rs_from_gs(&seq, &s).unwrap();
    let f = &sim.frames[0];
    // Window [500, 1500): mean of 0.5→1 and 1→0.75 = 0.8125.
    let blurry = f.blurry.as_ref().unwrap();
    assert!(
        blurry.data().iter().all(|&v| (v - 0.8125).abs() < 1e-6),
        "{:?}",
        &blurry.data()[..3]
    );
    assert!(f.sharp.data().iter().all(|&v| v == 1.0));
    assert_eq!(f.gt[0].0, 750);
    assert!(f.gt[0].1.data().iter().all(|&v| (v - 0.75).abs() < 1e-6));
    assert!(f.gt[1].1.data().iter().all(|&v| (v - 0.75).abs() < 1e-6));
    assert!(sim.stats.pairs.iter().all(|p| p.steps == 1));
}

#[test]
fn rolling_rows_follow_their_own_times() {
    // Brightness rises linearly in time, 1.0 per 10 ms: an RS image is a vertical ramp.
    let flat = |v: f32| FloatImage::filled(8, 11, 1, v).unwrap();
    let seq =
        GsSequence::from_images((0..3).map(|k| (k * 10_000, flat(k as f32))).collect()).unwrap();
    let sim =
        simulate_rs_from_gs(&seq, &settings(10_000, 2_000, RsFrames::At(vec![5_000]))).unwrap();
    let f = &sim.frames[0];
    for y in 0..11 {
        let want = 0.5 + y as f32 * 0.1;
        assert!((f.sharp.pixel(3, y)[0] - want).abs() < 1e-5, "row {y}");
        // A linear signal's window mean is its value at the window centre (= t_y here).
        assert!(
            (f.blurry.as_ref().unwrap().pixel(3, y)[0] - want).abs() < 1e-5,
            "row {y}"
        );
    }
    assert_eq!(f.gt[0].0, 10_000);
    assert!((f.gt[0].1.pixel(0, 0)[0] - 1.0).abs() < 1e-6);
}

#[test]
fn interpolated_frame_matches_the_true_intermediate() {
    let (w, h) = (96, 64);
    let seq =
        GsSequence::from_images(vec![(0, waves(w, h, 0.0)), (6250, waves(w, h, 11.0))]).unwrap();
    let f0 = crate::sim::flow::FlowFrame::new(&seq.frame(0).unwrap(), &FlowParams::default());
    let f1 = crate::sim::flow::FlowFrame::new(&seq.frame(1).unwrap(), &FlowParams::default());
    let motion = PairMotion::estimate(&f0, &f1, &FlowParams::default()).unwrap();
    let mid = motion.synthesize(&seq.frame(0).unwrap(), &seq.frame(1).unwrap(), 0.5);
    let truth = waves(w, h, 5.5);
    let p = psnr(&mid, &truth, 8, w - 8);
    let naive = FloatImage::from_vec(
        w,
        h,
        1,
        seq.frame(0)
            .unwrap()
            .data()
            .iter()
            .zip(seq.frame(1).unwrap().data())
            .map(|(a, b)| 0.5 * (a + b))
            .collect(),
    )
    .unwrap();
    let p_naive = psnr(&naive, &truth, 8, w - 8);
    eprintln!("interpolation at t = 0.5: {p:.1} dB (plain cross-fade {p_naive:.1} dB)");
    assert!(p > 38.0, "{p}");
    assert!(p > p_naive + 15.0);
}

#[test]
fn planning_and_range_errors() {
    let flat = FloatImage::filled(4, 5, 1, 0.2).unwrap();
    let seq = GsSequence::from_images((0..5).map(|k| (k * 1000, flat.clone())).collect()).unwrap();
    // Span of one image: [m − 100, m + 3000 − 100 + 200) with exposure 200.
    let s = settings(3000, 200, RsFrames::Every { period_us: 500 });
    assert_eq!(plan_rs_frames(&seq, &s).unwrap(), vec![100, 600]);
    let e = plan_rs_frames(&seq, &settings(3000, 200, RsFrames::At(vec![50]))).unwrap_err();
    assert!(
        e.to_string()
            .contains("first row at 50 µs needs frames over [-50, 3150]"),
        "{e}"
    );
    let e =
        plan_rs_frames(&seq, &settings(5000, 0, RsFrames::Every { period_us: 10 })).unwrap_err();
    assert!(matches!(e, SimError::OutOfRange { .. }), "{e}");
    let e = plan_rs_frames(&seq, &settings(100, 0, RsFrames::Every { period_us: 0 })).unwrap_err();
    assert!(e.to_string().contains("period"), "{e}");
    let mut bad = settings(100, 0, RsFrames::At(vec![0]));
    bad.t_refs = vec![RefTime::Row(5)];
    assert!(plan_rs_frames(&seq, &bad)
        .unwrap_err()
        .to_string()
        .contains("row 5"));
    bad.t_refs = vec![];
    bad.interpolation = Interpolation::Fixed { factor: 0 };
    assert!(plan_rs_frames(&seq, &bad).is_err());
    let one = GsSequence::from_images(vec![(0, flat)]).unwrap();
    assert!(matches!(
        plan_rs_frames(&one, &settings(0, 0, RsFrames::At(vec![0]))),
        Err(SimError::TooShort(1))
    ));
    // Streaming hands frames over in time order, and stops on the sink's error.
    let mut seen = Vec::new();
    let stats = simulate_rs_streaming(&seq, &s, |f| {
        seen.push(f.sharp_timing.first_row_mid_us);
        Ok::<_, SimError>(())
    })
    .unwrap();
    assert_eq!(seen, vec![100, 600]);
    assert_eq!(stats.pairs.len(), 4);
    let r = simulate_rs_streaming(&seq, &s, |_| Err(SimError::Settings("sink full".into())));
    assert!(r.unwrap_err().to_string().contains("sink full"));
}

#[test]
fn folder_sequence_end_to_end() {
    use crate::image::io::save_png;
    use crate::image::Transfer;
    let dir = tempfile::tempdir().unwrap();
    let mut times = String::from("# vid2e-style, seconds\n");
    for k in 0..4 {
        let img = waves(64, 40, 3.5 * k as f32).to_rgb();
        save_png(
            &dir.path().join(format!("{k:08}.png")),
            &img,
            16,
            Transfer::Srgb,
        )
        .unwrap();
        times += &format!("{:.9}\n", 1.0 + k as f64 * 0.00625);
    }
    std::fs::write(dir.path().join("timestamps.txt"), times).unwrap();
    let seq = GsSequence::load_folder(dir.path(), &FolderOptions::default()).unwrap();
    assert_eq!(
        seq.times().collect::<Vec<_>>(),
        vec![1_000_000, 1_006_250, 1_012_500, 1_018_750]
    );
    let mut s = settings(12_500, 3_000, RsFrames::Every { period_us: 2_000 });
    s.t_refs = vec![
        RefTime::MiddleRow,
        RefTime::Row(0),
        RefTime::OffsetUs(5_250),
    ];
    let sim = simulate_rs_from_gs(&seq, &s).unwrap();
    // Span [m − 1500, m + 14 000): m from 1 001 500 while m + 14 000 ≤ 1 018 750.
    let starts: Vec<i64> = sim
        .frames
        .iter()
        .map(|f| f.sharp_timing.first_row_mid_us)
        .collect();
    assert_eq!(starts, vec![1_001_500, 1_003_500]);
    let f = &sim.frames[1];
    assert_eq!(f.sharp.dims(), (64, 40, 3));
    assert_eq!(f.blurry_timing.exposure_us, 3_000);
    // Row 19 of 40 is the middle: 1 003 500 + round(19 · 12 500 / 39).
    assert_eq!(
        f.gt.iter().map(|g| g.0).collect::<Vec<_>>(),
        vec![1_009_590, 1_003_500, 1_008_750]
    );
    // Row 0 of the sharp RS image and row 0 of the GS image at row 0's time are the same
    // samples of the latent video.
    assert_eq!(f.sharp.row(0), f.gt[1].1.row(0));
    // 3.5 px per frame: 4 steps per pair, 3 pairs.
    assert!(
        sim.stats.pairs.iter().all(|p| p.steps == 4),
        "{:?}",
        sim.stats.pairs
    );
    assert_eq!(sim.stats.interpolated_frames, 9);
    assert!(sim.stats.synthesized_rows > 0);
}

#[test]
fn visibility_blending_handles_occlusions() {
    use crate::image::Transfer;
    use crate::sim::flow::exact_pair::WaveTexture;
    use crate::sim::flow::FlowField;
    // A textured square moves 16 px right over a background moving 1 px left; the middle
    // frame is rendered exactly.
    let (w, h) = (128usize, 96usize);
    let (back, front) = (WaveTexture::new(3, 40), WaveTexture::new(11, 40));
    let in_square =
        |x: f32, y: f32, dx: f32| (30.0 + dx..70.0 + dx).contains(&x) && (28.0..68.0).contains(&y);
    let render = |t: f32| {
        FloatImage::from_fn(w, h, 1, |x, y, p| {
            let (x, y) = (x as f32, y as f32);
            let v = if in_square(x, y, 16.0 * t) {
                front.eval(x - 16.0 * t, y)
            } else {
                back.eval(x + t, y)
            };
            p[0] = Transfer::Srgb.to_linear(v);
        })
        .unwrap()
    };
    let (i0, i1, truth) = (render(0.0), render(1.0), render(0.5));
    let blind = |m: &PairMotion| {
        let mut b = m.clone();
        b.occluded0.iter_mut().for_each(|v| *v = 0.0);
        b.occluded1.iter_mut().for_each(|v| *v = 0.0);
        b
    };

    // With the true flows the scheme must get the occlusions right: the square's trajectories
    // are seen in both frames and win; the background it uncovers comes from frame 1 only and
    // the background it covers from frame 0 only.
    let forward = FlowField::from_fn(w, h, |x, y| {
        if in_square(x as f32, y as f32, 0.0) {
            (16.0, 0.0)
        } else {
            (-1.0, 0.0)
        }
    });
    let backward = FlowField::from_fn(w, h, |x, y| {
        if in_square(x as f32, y as f32, 16.0) {
            (-16.0, 0.0)
        } else {
            (1.0, 0.0)
        }
    });
    let ideal = PairMotion::from_flows(forward, backward);
    let with = psnr(&ideal.synthesize(&i0, &i1, 0.5), &truth, 4, w - 4);
    let without = psnr(&blind(&ideal).synthesize(&i0, &i1, 0.5), &truth, 4, w - 4);
    eprintln!("occluding square, true flows, t = 0.5: {with:.1} dB with visibility, {without:.1} dB without");
    assert!(with > 35.0, "{with}");
    assert!(with > without + 5.0, "{with} vs {without}");

    // With estimated flows the bands the square uncovers and covers (seen in one frame only,
    // so their flow is not measured, only extrapolated) are the weak spot; the rest is sharp.
    let params = FlowParams::default();
    let f0 = crate::sim::flow::FlowFrame::new(&i0, &params);
    let f1 = crate::sim::flow::FlowFrame::new(&i1, &params);
    let motion = PairMotion::estimate(&f0, &f1, &params).unwrap();
    let mid = motion.synthesize(&i0, &i1, 0.5);
    let all = psnr(&mid, &truth, 4, w - 4);
    let away = psnr(&mid, &truth, 96, w - 4).min(psnr(&mid, &truth, 4, 24));
    eprintln!(
        "occluding square, estimated flows: {all:.1} dB overall, {away:.1} dB away from the square"
    );
    assert!(all > 20.0, "{all}");
    assert!(away > 35.0, "{away}");
}

#[test]
fn sweep_with_latents_hands_over_the_whole_latent_video_and_the_same_images() {
    // Shifts 0, 1.5, 6.5, 7 px: steps 2, 5, 1 (the flow's max displacement may round up by
    // one step; the checks below use the steps the sweep reports).
    let frames: Vec<_> = [0.0, 1.5, 6.5, 7.0]
        .iter()
        .enumerate()
        .map(|(k, &s)| (10_000 + k as i64 * 6250, waves(48, 32, s)))
        .collect();
    let seq = GsSequence::from_images(frames.clone()).unwrap();
    let s = settings(4000, 1000, RsFrames::At(vec![16_000]));
    let plain = simulate_rs_from_gs(&seq, &s).unwrap();
    let mut latents: Vec<(i64, usize, FloatImage)> = Vec::new();
    let mut rs = Vec::new();
    let mut done = Vec::new();
    let stats = simulate_rs_sweep(&seq, &s, true, |item| {
        match item {
            SweepItem::Latent { t_us, image, pair } => latents.push((t_us, pair, image.clone())),
            SweepItem::Rs(f) => {
                // Every latent up to the end of the pair that completed the image came first.
                assert!(latents.last().unwrap().0 >= f.blurry_timing.span_us().1 - 1);
                rs.push(f)
            }
            SweepItem::PairDone { index, pairs } => done.push((index, pairs)),
        }
        Ok::<_, SimError>(())
    })
    .unwrap();
    // Every pair, not only the two the RS image needs; each latent once, in time order, from
    // the first frame to the last, the GS frames themselves at their times.
    assert_eq!(stats.pairs.len(), 3);
    assert_eq!(plain.stats.pairs.len(), 2);
    assert_eq!(done, vec![(0, 3), (1, 3), (2, 3)]);
    let total: u32 = stats.pairs.iter().map(|p| p.steps).sum();
    assert_eq!(latents.len(), 1 + total as usize);
    assert!(latents.windows(2).all(|w| w[0].0 < w[1].0));
    assert_eq!(latents[0].0, 10_000);
    assert_eq!(latents.last().unwrap().0, 10_000 + 3 * 6250);
    for (t, img) in &frames {
        let l = latents.iter().find(|l| l.0 == *t).unwrap();
        assert_eq!(l.2.data(), img.data(), "GS frame at {t}");
    }
    // An interpolated latent is the motion-compensated frame: close to the true shift.
    let p1 = &stats.pairs[1];
    let mid = latents
        .iter()
        .find(|l| l.1 == 1 && l.0 > p1.t0_us && l.0 < p1.t1_us)
        .unwrap();
    let frac = (mid.0 - p1.t0_us) as f32 / 6250.0;
    let truth = waves(48, 32, 1.5 + 5.0 * frac);
    assert!(psnr(&mid.2, &truth, 8, 40) > 35.0);
    // The RS images do not depend on whether latents were asked for.
    assert_eq!(rs.len(), 1);
    assert_eq!(rs[0].sharp.data(), plain.frames[0].sharp.data());
    assert_eq!(
        rs[0].blurry.as_ref().unwrap().data(),
        plain.frames[0].blurry.as_ref().unwrap().data()
    );
}
