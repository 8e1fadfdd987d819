//! Accuracy of the estimator on analytic scenes with known flow (endpoint errors are printed
//! with `--nocapture`).
use super::exact_pair::{layered_pair, similarity_pair, Similarity, WaveTexture};
use super::*;

const W: usize = 192;
const H: usize = 128;

/// Mean and 95th-percentile endpoint error over `mask`.
fn epe_stats(flow: &FlowField, truth: &FlowField, mask: &[bool]) -> (f64, f64) {
    let (mean, _, n) = flow.endpoint_error(truth, Some(mask));
    assert!(n > 0);
    let mut errs: Vec<f64> = (0..truth.u.len())
        .filter(|&i| mask[i])
        .map(|i| {
            let (du, dv) = (flow.u[i] - truth.u[i], flow.v[i] - truth.v[i]);
            ((du * du + dv * dv) as f64).sqrt()
        })
        .collect();
    errs.sort_by(f64::total_cmp);
    (mean, errs[errs.len() * 95 / 100])
}

fn similarity_epe(name: &str, motion: Similarity, params: &FlowParams) -> (f64, f64, f32) {
    let tex = WaveTexture::new(3, 40);
    let (i0, i1, truth, mask) = similarity_pair(&tex, W, H, motion);
    assert!(mask.iter().filter(|&&m| m).count() > W * H / 2);
    let flow = estimate_flow(&i0, &i1, params).unwrap();
    let (mean, p95) = epe_stats(&flow, &truth, &mask);
    let max = truth.max_magnitude();
    eprintln!("{name}: max motion {max:.1} px, EPE mean {mean:.3} px, p95 {p95:.3} px");
    (mean, p95, max)
}

fn shift(tx: f32, ty: f32) -> Similarity {
    Similarity {
        angle: 0.0,
        scale: 1.0,
        tx,
        ty,
    }
}

#[test]
fn large_translation() {
    let (mean, p95, max) = similarity_epe(
        "shift (23.4, -6.3)",
        shift(23.4, -6.3),
        &FlowParams::default(),
    );
    assert!(max > 24.0);
    assert!(mean < 0.05 && p95 < 0.1, "{mean} {p95}");
    // The fast setting (no full-resolution level) is still sub-pixel.
    let (mean, _, _) = similarity_epe(
        "shift (23.4, -6.3), fast",
        shift(23.4, -6.3),
        &FlowParams::fast(),
    );
    assert!(mean < 0.3, "{mean}");
}

#[test]
fn subpixel_translation() {
    let (mean, p95, _) =
        similarity_epe("shift (0.4, 0.2)", shift(0.4, 0.2), &FlowParams::default());
    assert!(mean < 0.05 && p95 < 0.1, "{mean} {p95}");
}

#[test]
fn rotation_and_zoom_with_large_motion() {
    let rot = Similarity {
        angle: 4f32.to_radians(),
        scale: 1.0,
        tx: 20.0,
        ty: 5.0,
    };
    let (mean, p95, max) = similarity_epe("rotation 4° + (20, 5)", rot, &FlowParams::default());
    assert!(max > 24.0);
    assert!(mean < 0.12 && p95 < 0.3, "{mean} {p95}");
    let zoom = Similarity {
        angle: 0.0,
        scale: 1.06,
        tx: -12.0,
        ty: 3.0,
    };
    let (mean, p95, _) = similarity_epe("zoom 1.06 + (-12, 3)", zoom, &FlowParams::default());
    assert!(mean < 0.12 && p95 < 0.3, "{mean} {p95}");
}

fn layered() -> (FloatImage, FloatImage, FlowField, Vec<bool>) {
    layered_pair(
        &WaveTexture::new(3, 40),
        &WaveTexture::new(11, 40),
        W,
        H,
        shift(2.0, 0.5),
        (50.0, 30.0, 110.0, 90.0),
        22.0,
        -4.0,
    )
}

#[test]
fn object_moving_far_over_a_slow_background() {
    let (i0, i1, truth, mask) = layered();
    let (fw, bw) = estimate_bidirectional(&i0, &i1, &FlowParams::default()).unwrap();
    let (mean, p95) = epe_stats(&fw, &truth, &mask);
    // The object's inside (≥ 6 px from its edges) must carry the object's motion.
    let inner: Vec<bool> = (0..W * H)
        .map(|i| {
            let (x, y) = ((i % W) as f32, (i / W) as f32);
            (56.0..104.0).contains(&x) && (36.0..84.0).contains(&y)
        })
        .collect();
    let (obj, _) = epe_stats(&fw, &truth, &inner);
    eprintln!("object 22 px over background 2 px: EPE mean {mean:.3}, p95 {p95:.3}, object inside {obj:.3}");
    assert!(obj < 0.1, "{obj}");
    assert!(mean < 0.6, "{mean}");

    // Forward–backward consistency finds the background the object covers in frame 1.
    let occ = occlusion_mask(&fw, &bw);
    let (mut covered, mut flagged, mut visible, mut false_flags) = (0, 0, 0, 0);
    for i in 0..W * H {
        let (x, y) = ((i % W) as f32, (i / W) as f32);
        let (ax, ay) = (x + truth.u[i], y + truth.v[i]);
        let in_frame = ax >= 0.0 && ay >= 0.0 && ax <= (W - 1) as f32 && ay <= (H - 1) as f32;
        if !in_frame {
            continue;
        }
        // Clearly covered: ≥ 3 px inside the object's frame-1 rectangle, background pixel.
        let is_bg = !((50.0..110.0).contains(&x) && (30.0..90.0).contains(&y));
        let deep = (75.0..129.0).contains(&ax) && (29.0..83.0).contains(&ay);
        if is_bg && deep {
            covered += 1;
            flagged += (occ[i] > 0.5) as usize;
        } else if mask[i] {
            visible += 1;
            false_flags += (occ[i] > 0.5) as usize;
        }
    }
    let recall = flagged as f64 / covered as f64;
    let false_rate = false_flags as f64 / visible as f64;
    eprintln!("occlusion: {flagged}/{covered} covered pixels flagged, {false_flags}/{visible} visible pixels flagged");
    assert!(covered > 500 && recall > 0.8, "{recall}");
    assert!(false_rate < 0.05, "{false_rate}");
}

#[test]
fn both_directions_agree_and_bad_input_is_rejected() {
    let tex = WaveTexture::new(5, 30);
    let (i0, i1, truth, mask) = similarity_pair(&tex, 96, 64, shift(7.5, 2.0));
    let (fw, bw) = estimate_bidirectional(&i0, &i1, &FlowParams::default()).unwrap();
    assert!(fw.endpoint_error(&truth, Some(&mask)).0 < 0.05);
    let back_truth = FlowField::from_fn(96, 64, |_, _| (-7.5, -2.0));
    let back_mask: Vec<bool> = (0..96 * 64)
        .map(|i| (i % 96) >= 10 && (i / 96) >= 4)
        .collect();
    assert!(bw.endpoint_error(&back_truth, Some(&back_mask)).0 < 0.05);
    // Warping frame 1 by F_0→1 gives back frame 0 where the motion stays inside, as well as
    // the true flow does (bilinear resampling of the finest waves is the common error).
    let rms = |flow: &FlowField| {
        let w = warp_backward(&i1, flow);
        let mut se = 0.0f64;
        for y in 2..56 {
            for x in 2..84 {
                se += ((w.pixel(x, y)[0] - i0.pixel(x, y)[0]) as f64).powi(2);
            }
        }
        (se / (54.0 * 82.0)).sqrt()
    };
    let (est, ideal) = (rms(&fw), rms(&truth));
    assert!(est < ideal * 1.1 + 1e-4, "{est} vs {ideal}");

    let small = FloatImage::zeros(95, 64, 1).unwrap();
    assert!(matches!(
        estimate_flow(&i0, &small, &FlowParams::default()),
        Err(FlowError::SizeMismatch(96, 64, 95, 64))
    ));
    let bad = FlowParams {
        patch_stride: 0,
        ..FlowParams::default()
    };
    assert!(estimate_flow(&i0, &i1, &bad)
        .unwrap_err()
        .to_string()
        .contains("patch_stride 0"));
    // Tiny and flat images do not break it.
    let flat = FloatImage::filled(5, 3, 3, 0.4).unwrap();
    let f = estimate_flow(&flat, &flat, &FlowParams::default()).unwrap();
    assert!(f.u.iter().chain(&f.v).all(|v| v.abs() < 1e-3));
}
