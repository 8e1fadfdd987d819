use evshutter_calibration::*;
use nalgebra::{Matrix2, Point2, Vector2};
fn interp_refine(img: &GrayImage, start: Point2<f64>, hw: usize) -> Option<Point2<f64>> {
    let hw_i = hw as isize; let side = 2 * hw + 3; let mut patch = vec![0.0; side * side]; let mut q = start;
    let sample = |x: f64, y: f64| { let x0 = x.floor() as usize; let y0 = y.floor() as usize; let fx = x - x0 as f64; let fy = y - y0 as f64; let w = img.width(); let d = img.data();
        let a = |xx: usize, yy: usize| d[yy * w + xx] as f64; (a(x0,y0)*(1.0-fx) + a(x0+1,y0)*fx)*(1.0-fy) + (a(x0,y0+1)*(1.0-fx)+a(x0+1,y0+1)*fx)*fy };
    for _ in 0..30 {
        for (k, v) in patch.iter_mut().enumerate() { let dx = (k % side) as f64 - (hw + 1) as f64; let dy = (k / side) as f64 - (hw + 1) as f64; *v = sample(q.x + dx, q.y + dy); }
        let mut a = Matrix2::<f64>::zeros(); let mut b = Vector2::<f64>::zeros();
        for j in -hw_i..=hw_i { for i in -hw_i..=hw_i {
            let px = (i + hw_i + 1) as usize; let py = (j + hw_i + 1) as usize;
            let gx = 0.5 * (patch[py * side + px + 1] - patch[py * side + px - 1]);
            let gy = 0.5 * (patch[(py + 1) * side + px] - patch[(py - 1) * side + px]);
            let (x, y) = (i as f64 / hw as f64, j as f64 / hw as f64); let wt = (-(x * x + y * y)).exp();
            a[(0,0)] += gx*gx*wt; a[(0,1)] += gx*gy*wt; a[(1,1)] += gy*gy*wt;
            b.x += (gx*gx*i as f64 + gx*gy*j as f64)*wt; b.y += (gx*gy*i as f64 + gy*gy*j as f64)*wt; } }
        a[(1,0)] = a[(0,1)]; let d = a.try_inverse()? * b; q += d; if d.norm() < 1e-4 { break; }
    }
    Some(q)
}
fn main() {
    let dir = std::path::Path::new("/work/shared/data/calibration/opencv_stereo_chessboard");
    let spec = BoardSpec::new(9, 6, 0.025).unwrap();
    let variant = std::env::args().nth(1).unwrap();
    let mut views = Vec::new();
    for i in [1,2,3,4,5,6,7,8,9,11,12,13,14] {
        let p = dir.join(format!("left{i:02}.jpg"));
        let img = GrayImage::load(&p).unwrap();
        let base = detect_chessboard(&img, &spec, &DetectorOptions { max_fit_residual_px: 100.0, subpixel: Some(subpixel::SubpixelOptions { max_iterations: 0, ..Default::default() }), ..Default::default() }).unwrap();
        let mut c = base.corners.clone();
        match variant.as_str() {
            "none" => {}
            "mine5" | "mine7" | "mine3" | "mine9" | "mine11" => { let hw = variant[4..].parse().unwrap(); subpixel::refine_grid(&img, &mut c, 9, 6, &subpixel::SubpixelOptions { max_half_window: hw, ..Default::default() }); }
            "interp5" | "interp3" | "interp7" | "interp9" | "interp11" => { let hw = variant[6..].parse().unwrap(); for q in c.iter_mut() { if let Some(r) = interp_refine(&img, *q, hw) { *q = r; } } }
            _ => panic!(),
        }
        views.push(PlanarView { object: spec.plane_points(), image: c });
    }
    for drop in 0..views.len() {
        let mut v2 = views.clone(); v2.remove(drop);
        let cal = calibrate_camera(&v2, (640, 480), &CalibrationOptions { fix_aspect_ratio: true, ..Default::default() }).unwrap();
        print!("-{drop}: {:.2} ", cal.camera.matrix.fx);
    }
    println!();
    for fix in [true] {
    let cal = calibrate_camera(&views, (640, 480), &CalibrationOptions { fix_aspect_ratio: fix, ..Default::default() }).unwrap();
    println!("{variant}: fx {:.3} cx {:.3} cy {:.3} D {:?} rms {:.4}", cal.camera.matrix.fx, cal.camera.matrix.cx, cal.camera.matrix.cy, cal.camera.distortion.to_array().map(|v| (v * 1e5).round() / 1e5), cal.rms_px);
    }
}
