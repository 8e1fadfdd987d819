//! Event count images for board detection.
use evshutter_rig::events::EventSlice;

/// Events per pixel over a slice (both polarities), as `f32`, row-major `width × height`,
/// smoothed by a 3×3 box so that a sparse blinking board has solid squares. Events outside the
/// image are ignored (the caller validated the geometry).
pub fn count_image(events: EventSlice<'_>, width: usize, height: usize) -> Vec<f32> {
    let mut counts = vec![0f32; width * height];
    for i in 0..events.len() {
        let (x, y) = (events.x[i] as usize, events.y[i] as usize);
        if x < width && y < height {
            counts[y * width + x] += 1.0;
        }
    }
    box3(&counts, width, height)
}

/// 3×3 box filter with the border replicated.
fn box3(src: &[f32], width: usize, height: usize) -> Vec<f32> {
    let mut out = vec![0f32; src.len()];
    for y in 0..height {
        for x in 0..width {
            let mut s = 0.0;
            for dy in [-1i64, 0, 1] {
                let yy = (y as i64 + dy).clamp(0, height as i64 - 1) as usize;
                for dx in [-1i64, 0, 1] {
                    let xx = (x as i64 + dx).clamp(0, width as i64 - 1) as usize;
                    s += src[yy * width + xx];
                }
            }
            out[y * width + x] = s / 9.0;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use evshutter_rig::events::EventBuffer;

    #[test]
    fn counts_and_smooths() {
        let mut b = EventBuffer::default();
        for _ in 0..9 {
            b.push(2, 2, 10, true);
        }
        b.push(100, 100, 11, false); // outside: ignored
        let img = count_image(b.as_slice(), 5, 5);
        assert_eq!(img[2 * 5 + 2], 1.0);
        assert_eq!(img[5 + 1], 1.0);
        assert_eq!(img[0], 0.0);
        assert!((img.iter().sum::<f32>() - 9.0).abs() < 1e-5);
    }
}
