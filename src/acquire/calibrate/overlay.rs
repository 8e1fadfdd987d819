//! An overlay a person can check a calibration with: the frame in grey, the events of a window
//! around it mapped into the frame (ON red, OFF blue), and the board corners found in both
//! sensors (frame corners green, event corners mapped through the homography magenta). When the
//! calibration is right, the event edges sit on the frame's edges and the crosses coincide.
use evshutter_rig::events::EventSlice;
use nalgebra::Point2;

use super::file::EventToFrameCalibration;
use crate::image::{FloatImage, Transfer};

/// The overlay as a linear RGB image (see the module doc for the colours); `calibrate` writes
/// it as an 8-bit sRGB PNG.
pub fn render_overlay(
    frame_luma: &FloatImage,
    transfer: Transfer,
    events: EventSlice<'_>,
    map: Option<&EventToFrameCalibration>,
    frame_corners: &[Point2<f64>],
    event_corners: &[Point2<f64>],
) -> FloatImage {
    let (w, h) = (frame_luma.width(), frame_luma.height());
    // Dim the frame so the coloured marks stand out; keep it in the frame's own look.
    let mut out = FloatImage::from_fn(w, h, 3, |x, y, p| {
        let v = transfer
            .from_linear(frame_luma.pixel(x, y)[0])
            .clamp(0.0, 1.0)
            * 0.6;
        let l = Transfer::Srgb.to_linear(v);
        p.fill(l);
    })
    .expect("the frame has a size");
    let map = map.map(EventToFrameCalibration::to_homography);
    let to_frame = |x: f64, y: f64| match &map {
        Some(m) => m.apply(x, y),
        None => (x, y),
    };
    for i in 0..events.len() {
        let (fx, fy) = to_frame(events.x[i] as f64, events.y[i] as f64);
        let (xi, yi) = (fx.round(), fy.round());
        if xi < 0.0 || yi < 0.0 || xi >= w as f64 || yi >= h as f64 {
            continue;
        }
        let p = out.pixel_mut(xi as usize, yi as usize);
        if events.on[i] {
            p.copy_from_slice(&[1.0, 0.05, 0.05]);
        } else {
            p.copy_from_slice(&[0.05, 0.2, 1.0]);
        }
    }
    for c in frame_corners {
        cross(&mut out, c.x, c.y, [0.05, 1.0, 0.05]);
    }
    for c in event_corners {
        let (x, y) = to_frame(c.x, c.y);
        cross(&mut out, x, y, [1.0, 0.05, 1.0]);
    }
    out
}

/// A 7 px cross centred on (x, y).
fn cross(img: &mut FloatImage, x: f64, y: f64, colour: [f32; 3]) {
    if !(x.is_finite() && y.is_finite()) {
        return;
    }
    let (cx, cy) = (x.round() as i64, y.round() as i64);
    for d in -3i64..=3 {
        for (px, py) in [(cx + d, cy), (cx, cy + d)] {
            if px >= 0 && py >= 0 && (px as usize) < img.width() && (py as usize) < img.height() {
                img.pixel_mut(px as usize, py as usize)
                    .copy_from_slice(&colour);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use evshutter_rig::events::EventBuffer;

    #[test]
    fn events_land_where_the_map_puts_them() {
        let frame = FloatImage::filled(20, 10, 1, 0.5).unwrap();
        let mut ev = EventBuffer::default();
        ev.push(1, 1, 0, true);
        ev.push(2, 1, 0, false);
        let map = EventToFrameCalibration {
            homography: vec![2.0, 0.0, 3.0, 0.0, 2.0, 1.0, 0.0, 0.0, 1.0],
            event_width: 10,
            event_height: 5,
            frame_width: 20,
            frame_height: 10,
            views: 1,
            points: 4,
            rms_px: 0.0,
            max_px: 0.0,
        };
        let img = render_overlay(&frame, Transfer::Srgb, ev.as_slice(), Some(&map), &[], &[]);
        assert_eq!(img.pixel(5, 3), &[1.0, 0.05, 0.05]); // (1,1) → (5,3) ON
        assert_eq!(img.pixel(7, 3), &[0.05, 0.2, 1.0]); // (2,1) → (7,3) OFF
        let grey = img.pixel(0, 0)[0];
        assert!(grey > 0.0 && grey < 0.5, "{grey}");
    }
}
