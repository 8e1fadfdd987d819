//! Motion paths: a homography H(t) built from six scalar parameters, each with its own time
//! [`Profile`](super::Profile).
//!
//! `H(t) = T(anchor + (tx, ty)) · R(rotation) · S(2^zoom) · P(tilt / radius) · T(−origin)` maps
//! a layer's reference coordinates (the background's view at the scene origin, or an object's
//! local frame) to image pixels. Rotation, zoom and tilt act about the anchor, so a zooming
//! camera zooms into the image centre and a spinning object spins about its own centre.
use super::homography::Homography;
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

    /// `H(t)`: reference → image, at `t` seconds after the scene origin.
    pub fn homography(
        &self,
        t: f64,
        anchor: (f64, f64),
        origin: (f64, f64),
        radius: f64,
    ) -> Homography {
        let tx = self.tx.value(t);
        let ty = self.ty.value(t);
        let theta = self.rotation.value(t);
        let zoom = fold(self.zoom.value(t), ZOOM_LIMIT_LOG2);
        let px = fold(self.tilt_x.value(t), TILT_LIMIT) / radius;
        let py = fold(self.tilt_y.value(t), TILT_LIMIT) / radius;
        Homography::translation(anchor.0 + tx, anchor.1 + ty)
            .then_after(&Homography::rotation(theta))
            .then_after(&Homography::scale(zoom.exp2()))
            .then_after(&Homography::perspective(px, py))
            .then_after(&Homography::translation(-origin.0, -origin.1))
    }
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
        let h = m.homography(0.0, (50.0, 40.0), (50.0, 40.0), 50.0);
        let (x, y) = h.apply(50.0, 40.0).unwrap();
        assert!((x - 50.0).abs() < 1e-12 && (y - 40.0).abs() < 1e-12);
        let (x, y) = h.apply(60.0, 40.0).unwrap();
        // 10 px to the right, doubled and rotated by 0.5 rad.
        assert!((x - (50.0 + 20.0 * 0.5f64.cos())).abs() < 1e-9);
        assert!((y - (40.0 + 20.0 * 0.5f64.sin())).abs() < 1e-9);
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
            let h = m.homography(t, (0.0, 0.0), (0.0, 0.0), 100.0);
            assert!(h.is_finite(), "{t}");
            assert!(h.inverse().is_some(), "{t}");
        }
    }
}
