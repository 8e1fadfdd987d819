use evshutter_calibration::*;
use evshutter_calibration::lm::*;
use nalgebra::{DVector, Point3, Vector3};
struct P<'a> { cam: Camera, obj: &'a [nalgebra::Point2<f64>], img: &'a [nalgebra::Point2<f64>] }
impl LeastSquaresProblem for P<'_> {
    fn num_residuals(&self) -> usize { 2 * self.obj.len() }
    fn residuals(&self, p: &DVector<f64>, out: &mut DVector<f64>) {
        let pose = Pose { rotation: Vector3::new(p[0], p[1], p[2]), translation: Vector3::new(p[3], p[4], p[5]) };
        for (i, (o, m)) in self.obj.iter().zip(self.img).enumerate() {
            match self.cam.project(&pose, &Point3::new(o.x, o.y, 0.0)) { Ok(q) => { out[2*i] = q.x - m.x; out[2*i+1] = q.y - m.y; } Err(_) => { out[2*i] = f64::NAN; out[2*i+1] = f64::NAN; } }
        }
    }
}
fn main() {
    let dir = std::path::Path::new("/work/shared/data/calibration/opencv_stereo_chessboard");
    let spec = BoardSpec::new(9, 6, 0.025).unwrap();
    let cam = Camera { matrix: CameraMatrix { fx: 535.91573396163199, fy: 535.91573396163199, cx: 342.28315473308373, cy: 235.57082909788173 }, distortion: Distortion::from_array([-2.6637260909660682e-01, -3.8588898922304653e-02, 1.7831947042852964e-03, -2.8122100441115472e-04, 2.3839153080878486e-01]) };
    let mut tot = 0.0; let mut n = 0.0;
    for i in [1,2,3,4,5,6,7,8,9,11,12,13,14] {
        let d = detect_chessboard_file(&dir.join(format!("left{i:02}.jpg")), &spec, &DetectorOptions { max_fit_residual_px: 100.0, ..Default::default() }).unwrap();
        let obj = spec.plane_points();
        let h = fit_dlt(&obj, &d.corners).unwrap();
        let pose = zhang::pose_from_homography(&cam.matrix, &h).unwrap();
        let p = P { cam, obj: &obj, img: &d.corners };
        let start = DVector::from_vec(vec![pose.rotation.x, pose.rotation.y, pose.rotation.z, pose.translation.x, pose.translation.y, pose.translation.z]);
        let rep = minimize(&p, start, &LmOptions::default()).unwrap();
        let rms = (2.0 * rep.cost / obj.len() as f64).sqrt();
        tot += 2.0 * rep.cost; n += obj.len() as f64;
        println!("left{i:02}: rms under OpenCV K,D = {rms:.3} pose {:?}", rep.params.as_slice());
    }
    println!("overall {:.4}", (tot / n).sqrt());
}
