fn main() {
    let name = std::env::args().nth(1).unwrap();
    let img = image::open(format!("/work/shared/data/calibration/opencv_stereo_chessboard/{name}")).unwrap().to_luma8();
    img.save(format!("/tmp/{name}.png")).unwrap();
}
