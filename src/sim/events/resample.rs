//! An event sensor with its own resolution and pose: the RGB camera's image resampled onto the
//! event pixel grid through a homography, as a (misaligned) beamsplitter rig sees one scene.
//!
//! Pixel centres are at integer coordinates in both images (as
//! [`FloatImage::sample_bilinear`]). The homography maps event-sensor pixel coordinates to
//! frame (RGB) pixel coordinates.
use evshutter_calibration::Homography;
use rayon::prelude::*;

use super::error::EventSimError;
use crate::image::FloatImage;

/// Most samples per axis per event pixel: enough for a 8× smaller event sensor.
const MAX_SUPERSAMPLE: usize = 8;

/// The frame `luma_rgb_grid` (1 or 3 channels; 3 are reduced to luminance) as the event sensor
/// of `event_w × event_h` pixels sees it, where `homography_event_to_frame` maps event pixel
/// coordinates to frame pixel coordinates.
///
/// Each event pixel averages a k × k grid of bilinear samples over its footprint, with k from
/// the local scale of the homography (1 when the event sensor is finer than the frame, up to
/// 8): area-correct enough that a downsampling sensor does not alias texture into spurious
/// events. Points outside the frame take the nearest border value, so a misaligned sensor sees
/// no artificial edge at the frame boundary.
pub fn resample_to_event_sensor(
    luma_rgb_grid: &FloatImage,
    homography_event_to_frame: Homography,
    event_w: usize,
    event_h: usize,
) -> Result<FloatImage, EventSimError> {
    let h = checked_homography(homography_event_to_frame, event_w, event_h)?;
    let luma = luma_rgb_grid.luminance();
    let mut out = FloatImage::zeros(event_w, event_h, 1).map_err(|e| EventSimError::Geometry {
        width: event_w,
        height: event_h,
        reason: if matches!(e, crate::image::ImageSizeError::Empty { .. }) {
            "is empty"
        } else {
            "cannot make an image"
        },
    })?;
    out.data_mut()
        .par_chunks_mut(event_w)
        .enumerate()
        .for_each(|(y, row)| {
            for (x, v) in row.iter_mut().enumerate() {
                *v = footprint_mean(&luma, &h, x as f64, y as f64);
            }
        });
    Ok(out)
}

/// A similarity homography event → frame for a beamsplitter rig: the event sensor's centre
/// lands on the frame's centre shifted by `shift_frame_px`, one event pixel spans
/// `frame_px_per_event_px` frame pixels, and the event sensor is rotated by `rotation_rad`
/// (counter-clockwise in image coordinates, y down) relative to the frame.
pub fn centred_homography(
    (event_w, event_h): (usize, usize),
    (frame_w, frame_h): (usize, usize),
    frame_px_per_event_px: f64,
    rotation_rad: f64,
    shift_frame_px: (f64, f64),
) -> Homography {
    let (ecx, ecy) = ((event_w as f64 - 1.0) / 2.0, (event_h as f64 - 1.0) / 2.0);
    let (fcx, fcy) = (
        (frame_w as f64 - 1.0) / 2.0 + shift_frame_px.0,
        (frame_h as f64 - 1.0) / 2.0 + shift_frame_px.1,
    );
    let (s, c) = rotation_rad.sin_cos();
    let (a, b) = (frame_px_per_event_px * c, frame_px_per_event_px * s);
    // u = a·(x − ecx) − b·(y − ecy) + fcx, v = b·(x − ecx) + a·(y − ecy) + fcy.
    #[rustfmt::skip]
    let m = [
        a, -b, fcx - a * ecx + b * ecy,
        b, a, fcy - b * ecx - a * ecy,
        0.0, 0.0, 1.0,
    ];
    Homography::from_row_major(m)
}

/// Checks that `hom` is finite and maps the whole sensor (its pixel footprints) to finite
/// points; normalises the sign so the denominator is positive there.
fn checked_homography(hom: Homography, w: usize, h: usize) -> Result<Homography, EventSimError> {
    // Messages show the 9 entries row-major, as `--event-homography` and the manifest give them.
    let entries = hom.to_row_major();
    if !hom.is_finite() {
        return Err(EventSimError::Homography(format!(
            "{entries:?} has a non-finite entry"
        )));
    }
    let m = hom.matrix();
    let det = m.determinant();
    let scale = m.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    if det.abs() <= 1e-12 * scale.powi(3) {
        return Err(EventSimError::Homography(format!(
            "{entries:?} is singular"
        )));
    }
    // The denominator is affine in (x, y): its sign over the sensor is set by the corners.
    let (x1, y1) = (w as f64 - 0.5, h as f64 - 0.5);
    let denominators = [(-0.5, -0.5), (x1, -0.5), (-0.5, y1), (x1, y1)]
        .map(|(x, y)| m[(2, 0)] * x + m[(2, 1)] * y + m[(2, 2)]);
    let limit = 1e-9 * m.row(2).iter().fold(0.0f64, |a, v| a.max(v.abs()));
    if denominators.iter().all(|&d| d < -limit) {
        Ok(Homography::new(-m))
    } else if denominators.iter().all(|&d| d > limit) {
        Ok(hom)
    } else {
        Err(EventSimError::Homography(format!(
            "{entries:?} sends part of the {w}x{h} event sensor to infinity (the horizon crosses it)"
        )))
    }
}

/// Mean of the frame over the footprint of event pixel (x, y).
fn footprint_mean(luma: &FloatImage, h: &Homography, x: f64, y: f64) -> f32 {
    let (u, v, w) = h.project(x, y);
    let m = h.matrix();
    // Jacobian columns of (u, v) with respect to x and y at the pixel centre.
    let ux = (m[(0, 0)] - u * m[(2, 0)]) / w;
    let vx = (m[(1, 0)] - v * m[(2, 0)]) / w;
    let uy = (m[(0, 1)] - u * m[(2, 1)]) / w;
    let vy = (m[(1, 1)] - v * m[(2, 1)]) / w;
    let kx = samples_for(ux.hypot(vx));
    let ky = samples_for(uy.hypot(vy));
    if kx == 1 && ky == 1 {
        return luma.sample_bilinear(u as f32, v as f32, 0);
    }
    let mut sum = 0.0f64;
    for j in 0..ky {
        let oy = (j as f64 + 0.5) / ky as f64 - 0.5;
        for i in 0..kx {
            let ox = (i as f64 + 0.5) / kx as f64 - 0.5;
            let (su, sv, _) = h.project(x + ox, y + oy);
            sum += luma.sample_bilinear(su as f32, sv as f32, 0) as f64;
        }
    }
    (sum / (kx * ky) as f64) as f32
}

/// Samples per axis for a footprint `extent` frame pixels long.
#[inline]
fn samples_for(extent: f64) -> usize {
    (extent.ceil() as usize).clamp(1, MAX_SUPERSAMPLE)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp(w: usize, h: usize) -> FloatImage {
        FloatImage::from_fn(w, h, 1, |x, y, p| p[0] = 0.01 * x as f32 + 0.001 * y as f32).unwrap()
    }

    #[test]
    fn identity_reproduces_the_frame() {
        let frame = ramp(40, 30);
        let id = Homography::IDENTITY;
        let out = resample_to_event_sensor(&frame, id, 40, 30).unwrap();
        assert_eq!(out, frame);
        // The same homography scaled by −2 is the same map.
        let neg = Homography::new(id.matrix() * -2.0);
        assert_eq!(
            resample_to_event_sensor(&frame, neg, 40, 30).unwrap(),
            frame
        );
    }

    #[test]
    fn shift_and_downsampling_sample_the_right_place() {
        // A linear ramp is reproduced exactly by bilinear samples and by their mean.
        let frame = ramp(200, 100);
        let value = |u: f64, v: f64| 0.01 * u + 0.001 * v;
        let shifted = Homography::translation(3.25, -2.5);
        let out = resample_to_event_sensor(&frame, shifted, 50, 40).unwrap();
        assert!((out.pixel(10, 20)[0] as f64 - value(13.25, 17.5)).abs() < 1e-5);
        // Event sensor of half the resolution over the same field of view (centred).
        let h = centred_homography((100, 50), (200, 100), 2.0, 0.0, (0.0, 0.0));
        let out = resample_to_event_sensor(&frame, h, 100, 50).unwrap();
        // Event pixel (10, 20) covers frame [19.5, 21.5] × [39.5, 41.5], centred at (20.5, 40.5).
        assert!((out.pixel(10, 20)[0] as f64 - value(20.5, 40.5)).abs() < 1e-5);
    }

    #[test]
    fn downsampling_averages_fine_texture_instead_of_aliasing() {
        // A checkerboard of single pixels has mean 0.5; point samples at a 4× step would all
        // land on one colour.
        let frame =
            FloatImage::from_fn(400, 400, 1, |x, y, p| p[0] = ((x + y) % 2) as f32).unwrap();
        let h = Homography::from_row_major([4.0, 0.0, 1.5, 0.0, 4.0, 1.5, 0.0, 0.0, 1.0]);
        let out = resample_to_event_sensor(&frame, h, 90, 90).unwrap();
        for &v in out.data() {
            assert!((v - 0.5).abs() < 0.05, "{v}");
        }
    }

    #[test]
    fn rotation_maps_centres_as_designed() {
        let h = centred_homography(
            (11, 11),
            (21, 21),
            1.0,
            std::f64::consts::FRAC_PI_2,
            (1.0, 0.0),
        );
        // The event centre (5, 5) lands on frame (10 + 1, 10); event +x maps to frame +y.
        let (u, v) = h.apply(5.0, 5.0);
        assert!((u - 11.0).abs() < 1e-12 && (v - 10.0).abs() < 1e-12);
        let (u, v) = h.apply(6.0, 5.0);
        assert!((u - 11.0).abs() < 1e-12 && (v - 11.0).abs() < 1e-12);
    }

    #[test]
    fn degenerate_homographies_are_refused() {
        let frame = ramp(20, 20);
        let singular = Homography::from_row_major([1.0, 2.0, 0.0, 2.0, 4.0, 0.0, 0.0, 0.0, 1.0]);
        let nan = Homography::from_row_major([f64::NAN, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
        // The line x = 10 goes to infinity.
        let horizon = Homography::perspective(-0.1, 0.0);
        for m in [singular, nan, horizon] {
            assert!(matches!(
                resample_to_event_sensor(&frame, m, 20, 20),
                Err(EventSimError::Homography(_))
            ));
        }
    }
}
