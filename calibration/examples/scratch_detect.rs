use evshutter_calibration::*;
use std::time::Instant;
fn main() {
    let dir = std::path::Path::new("/work/shared/data/calibration/opencv_stereo_chessboard");
    let spec = BoardSpec::new(9, 6, 0.025).unwrap();
    for sub in [false, true] {
        let _ = sub;
        let opts = DetectorOptions { subpixel: Some(if sub { SubpixelOptions::default() } else { SubpixelOptions::opencv_compatible() }), ..Default::default() };
        let mut views = Vec::new();
        for i in [1,2,3,4,5,6,7,8,9,11,12,13,14] {
            let p = dir.join(format!("left{i:02}.jpg"));
            let t = Instant::now();
            match detect_chessboard_file(&p, &spec, &opts) {
                Ok(d) => {
                    println!("left{i:02} {:?} labelled {} order {:?} board rms {:.3} max {:.3} local rms {:.3} max {:.3} c0 {:?}", t.elapsed(), d.labelled, d.order, d.board_fit.rms, d.board_fit.max, d.local_fit.rms, d.local_fit.max, d.corners[0]);
                    views.push(PlanarView { object: spec.plane_points(), image: d.corners.clone() });
                }
                Err(e) => println!("left{i:02}: {e}"),
            }
        }
        let t = Instant::now();
        let cal = calibrate_camera(&views, (640, 480), &CalibrationOptions { fix_aspect_ratio: true, ..Default::default() }).unwrap();
        println!("sub {sub}: {:?} K {:?} D {:?} rms {:.4} per view {:?} init {:?} {:?} iters {} {:?}", t.elapsed(), cal.camera.matrix, cal.camera.distortion, cal.rms_px, cal.per_view_rms_px.iter().map(|v| format!("{v:.3}")).collect::<Vec<_>>(), cal.initial, cal.init_method, cal.iterations, cal.termination);
    }
}
