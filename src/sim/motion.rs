//! Motion paths: a homography H(t) built from six scalar parameters, each with its own time
//! [`Profile`](super::Profile).
//!
//! Two compositions, chosen so that no parameter acts through a lever arm that grows with the
//! others (an hours-long pan must not turn a small roll into a huge displacement):
//! - **camera** (the background, a plane seen by a moving camera):
//!   `H(t) = T(c) · R(rotation) · S(2^zoom) · P(tilt / radius) · T(tx, ty) · T(−c)`: the plane
//!   slides under the camera (`tx`, `ty` in plane pixels, image pixels at the centre), is seen
//!   tilted about the image centre `c`, and the image is zoomed and rolled about its centre.
//! - **object** (a cut-out moving in the image):
//!   `H(t) = T(position + (tx, ty)) · R(rotation) · S(2^zoom) · P(tilt / radius)`: the object
//!   spins, scales and tilts about its own centre, which moves in the image.
use evshutter_calibration::Homography;

use super::param::{fold, Param};

/// Zoom is folded into `2^±4` (×16 in or out): beyond it textures are one mip texel per pixel
/// or a blur, and an unbounded exponential would overflow in an hours-long sequence.
pub const ZOOM_LIMIT_LOG2: f64 = 4.0;
/// Tilt is folded into ±0.6: at 1 the plane would be seen edge-on at the layer's radius.
pub const TILT_LIMIT: f64 = 0.6;

/// The six parameters of a layer's motion.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MotionPath {
    /// Translation, pixels (`start`) and pixels per second (velocities).
    pub tx: Param,
    pub ty: Param,
    /// Rotation, radians.
    pub rotation: Param,
    /// Scale as log2 (1 = twice as large), folded into ±[`ZOOM_LIMIT_LOG2`].
    pub zoom: Param,
    /// Perspective tilt about the vertical / horizontal axis, as the relative change of the
    /// projective denominator at `radius` pixels from the anchor (0.2 = the edge is 20 %
    /// nearer), folded into ±[`TILT_LIMIT`].
    pub tilt_x: Param,
    pub tilt_y: Param,
}

impl MotionPath {
    /// No motion at all.
    pub fn still() -> Self {
        Self::default()
    }

    /// Constant-velocity translation, pixels per second.
    pub fn translating(vx: f64, vy: f64) -> Self {
        Self {
            tx: Param::linear(0.0, vx),
            ty: Param::linear(0.0, vy),
            ..Self::default()
        }
    }

    /// Every parameter with the largest change per subdivision step that keeps the straight
    /// chord between steps close to the true path (see [`Param::max_step`]): translations are
    /// straight (no limit), rotation and zoom 1/32, tilt 1/64.
    pub fn params(&self) -> [(&Param, f64); 6] {
        [
            (&self.tx, f64::INFINITY),
            (&self.ty, f64::INFINITY),
            (&self.rotation, 1.0 / 32.0),
            (&self.zoom, 1.0 / 32.0),
            (&self.tilt_x, 1.0 / 64.0),
            (&self.tilt_y, 1.0 / 64.0),
        ]
    }

    pub fn is_still(&self) -> bool {
        self.params().iter().all(|(p, _)| p.is_fixed())
    }

    /// The longest time step over `[t0, t1]` (s) that keeps every parameter's chord close to
    /// its path.
    pub fn max_step(&self, t0: f64, t1: f64) -> f64 {
        self.params()
            .iter()
            .map(|(p, change)| p.max_step(t0, t1, *change))
            .fold(f64::INFINITY, f64::min)
    }

    /// The camera homography at `t` s: reference → image, about the image centre `centre`.
    pub fn camera(&self, t: f64, centre: (f64, f64), radius: f64) -> Homography {
        let v = self.values(t, radius);
        Homography::translation(centre.0, centre.1)
            .then_after(&Homography::rotation(v.rotation))
            .then_after(&Homography::scale(v.scale))
            .then_after(&Homography::perspective(v.px, v.py))
            .then_after(&Homography::translation(v.tx - centre.0, v.ty - centre.1))
    }

    /// The object homography at `t` s: local (centred) → image.
    pub fn object(&self, t: f64, position: (f64, f64), radius: f64) -> Homography {
        let v = self.values(t, radius);
        Homography::translation(position.0 + v.tx, position.1 + v.ty)
            .then_after(&Homography::rotation(v.rotation))
            .then_after(&Homography::scale(v.scale))
            .then_after(&Homography::perspective(v.px, v.py))
    }

    fn values(&self, t: f64, radius: f64) -> Values {
        Values {
            tx: self.tx.value(t),
            ty: self.ty.value(t),
            rotation: self.rotation.value(t),
            scale: fold(self.zoom.value(t), ZOOM_LIMIT_LOG2).exp2(),
            px: fold(self.tilt_x.value(t), TILT_LIMIT) / radius,
            py: fold(self.tilt_y.value(t), TILT_LIMIT) / radius,
        }
    }
}

/// The parameters at one time, folded and in homography units.
struct Values {
    tx: f64,
    ty: f64,
    rotation: f64,
    scale: f64,
    px: f64,
    py: f64,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::param::Profile;

    #[test]
    fn zoom_and_rotation_act_about_the_anchor() {
        let m = MotionPath {
            rotation: Param::fixed(0.5),
            zoom: Param::fixed(1.0),
            ..MotionPath::default()
        };
        let camera = m.camera(0.0, (50.0, 40.0), 50.0);
        let object = m.object(0.0, (50.0, 40.0), 50.0);
        let (x, y) = camera.apply_in_front(50.0, 40.0).unwrap();
        assert!((x - 50.0).abs() < 1e-12 && (y - 40.0).abs() < 1e-12);
        let (x, y) = object.apply_in_front(0.0, 0.0).unwrap();
        assert!((x - 50.0).abs() < 1e-12 && (y - 40.0).abs() < 1e-12);
        // 10 px to the right, doubled and rotated by 0.5 rad.
        let (x, y) = camera.apply_in_front(60.0, 40.0).unwrap();
        assert!((x - (50.0 + 20.0 * 0.5f64.cos())).abs() < 1e-9);
        assert!((y - (40.0 + 20.0 * 0.5f64.sin())).abs() < 1e-9);
        let (x2, y2) = object.apply_in_front(10.0, 0.0).unwrap();
        assert!((x2 - x).abs() < 1e-9 && (y2 - y).abs() < 1e-9);
    }

    #[test]
    fn a_long_pan_does_not_amplify_a_roll() {
        // After a 10⁶ px pan, a roll of 0.01 rad still moves image points by ≤ radius·0.01.
        let m = |theta| MotionPath {
            tx: Param::fixed(1e6),
            rotation: Param::fixed(theta),
            ..MotionPath::default()
        };
        let (a, b) = (
            m(0.0).camera(0.0, (50.0, 50.0), 50.0),
            m(0.01).camera(0.0, (50.0, 50.0), 50.0),
        );
        let step = b.then_after(&a.inverse().unwrap());
        let (x, y) = step.apply_in_front(0.0, 0.0).unwrap();
        assert!((x - 0.0).hypot(y - 0.0) <= 50.0 * 2f64.sqrt() * 0.0101);
    }

    #[test]
    fn unbounded_profiles_stay_valid_cameras() {
        let m = MotionPath {
            zoom: Param {
                start: 0.0,
                profile: Profile::Accelerating {
                    velocity: 1.0,
                    acceleration: 3.0,
                },
            },
            tilt_x: Param::linear(0.0, 0.5),
            ..MotionPath::default()
        };
        for t in [0.0, 10.0, 3600.0 * 5.0, 1.1e6] {
            for h in [
                m.camera(t, (0.0, 0.0), 100.0),
                m.object(t, (0.0, 0.0), 100.0),
            ] {
                assert!(h.is_finite(), "{t}");
                assert!(h.inverse().is_some(), "{t}");
            }
        }
    }
}
