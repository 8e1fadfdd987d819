use calib_targets::chessboard::{default_chess_config, ChessboardDetector, ChessboardParams, GrayImageView, detect_corners};
fn main() {
    let name = std::env::args().nth(1).unwrap();
    let img = image::open(format!("/work/shared/data/calibration/opencv_stereo_chessboard/{name}")).unwrap().to_luma8();
    let view = GrayImageView { width: img.width() as usize, height: img.height() as usize, data: img.as_raw() };
    let corners = detect_corners(&view, &default_chess_config());
    for s in [33.0f32, 0.0] {
        let mut p = ChessboardParams::default(); p.min_corner_strength = s;
        let d = ChessboardDetector::new(p).unwrap().detect(&corners).unwrap();
        let mut v: Vec<_> = d.corners.iter().map(|c| (c.grid.v, c.grid.u, c.position.x, c.position.y, c.score)).collect();
        v.sort_by_key(|a| (a.0, a.1));
        println!("strength {s}: {}", v.len());
        for (gv, gu, x, y, sc) in v { print!("({gu},{gv}) {x:.1},{y:.1} s{sc:.0} | "); }
        println!();
    }
}
