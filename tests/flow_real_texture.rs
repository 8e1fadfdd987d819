//! Dense flow on real photographs (scikit-image test images in the shared data set) moved by
//! known shifts of 20+ px. Two crops of one photo at offsets that differ by an odd number of
//! pixels, each averaged down 2×2 (as a sensor integrates over its pixels), are an exact
//! frame pair with a half-pixel shift: the endpoint error measures the estimator on real
//! image statistics and sub-pixel motion.
use crate::common;

use evshutter::image::{io, FloatImage, Transfer};
use evshutter::sim::flow::{estimate_bidirectional, FlowField, FlowParams};

/// The `2w × 2h` crop at (x0, y0), averaged down 2×2 to `w × h`.
fn crop_half(img: &FloatImage, x0: usize, y0: usize, w: usize, h: usize) -> FloatImage {
    let c = img.channels();
    FloatImage::from_fn(w, h, c, |x, y, p| {
        for (ch, v) in p.iter_mut().enumerate() {
            let (fx, fy) = (x0 + 2 * x, y0 + 2 * y);
            *v = 0.25
                * (img.pixel(fx, fy)[ch]
                    + img.pixel(fx + 1, fy)[ch]
                    + img.pixel(fx, fy + 1)[ch]
                    + img.pixel(fx + 1, fy + 1)[ch]);
        }
    })
    .unwrap()
}

#[test]
fn real_photographs_with_large_shifts() {
    // Shifts in full-resolution pixels; the frames are at half resolution. (brick.png is left
    // out: its bricks repeat every ~27 px at this scale, so a 26 px shift is genuinely
    // ambiguous for any local method.)
    for (file, dx, dy) in [
        ("textures/astronaut.png", 43i64, 9i64),
        ("textures/coffee.png", -55, 19),
        ("textures/gravel.png", 47, -13),
        ("textures/grass.png", -41, -15),
    ] {
        let Some(path) = common::shared_file(file) else {
            return;
        };
        let photo = io::load(&path, Transfer::Srgb).unwrap();
        let (w, h) = (200usize, 150usize);
        let (ox, oy) = (60i64, 60i64);
        // Frame 1 shows the photo offset by −d, i.e. frame 0's content moved by d / 2.
        let i0 = crop_half(&photo, ox as usize, oy as usize, w, h);
        let i1 = crop_half(&photo, (ox - dx) as usize, (oy - dy) as usize, w, h);
        let d = (dx as f32 / 2.0, dy as f32 / 2.0);
        let (fw, bw) = estimate_bidirectional(&i0, &i1, &FlowParams::default()).unwrap();
        let check = |f: &FlowField, d: (f32, f32)| {
            let truth = FlowField::from_fn(w, h, |_, _| d);
            let mask: Vec<bool> = (0..w * h)
                .map(|i| {
                    let (x, y) = ((i % w) as f32 + d.0, (i / w) as f32 + d.1);
                    x >= 2.0 && y >= 2.0 && x < w as f32 - 3.0 && y < h as f32 - 3.0
                })
                .collect();
            let (mean, _, _) = f.endpoint_error(&truth, Some(&mask));
            let good = (0..w * h)
                .filter(|&i| mask[i])
                .filter(|&i| {
                    ((f.u[i] - truth.u[i]).powi(2) + (f.v[i] - truth.v[i]).powi(2)).sqrt() < 0.5
                })
                .count() as f64
                / mask.iter().filter(|&&m| m).count() as f64;
            (mean, good)
        };
        let (m_fw, g_fw) = check(&fw, d);
        let (m_bw, g_bw) = check(&bw, (-d.0, -d.1));
        eprintln!(
            "{file} shift ({}, {}): EPE forward {m_fw:.3} px ({:.1} % within 0.5 px), backward {m_bw:.3} px ({:.1} %)",
            d.0,
            d.1,
            100.0 * g_fw,
            100.0 * g_bw
        );
        assert!(m_fw < 0.25 && m_bw < 0.25, "{m_fw} {m_bw}");
        assert!(g_fw > 0.95 && g_bw > 0.95, "{g_fw} {g_bw}");
    }
}
