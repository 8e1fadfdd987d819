//! Backward warping of colour images by a flow field.
use rayon::prelude::*;

use super::field::FlowField;
use crate::image::FloatImage;

/// `out(x) = img(x + flow(x))`, bilinear per channel, coordinates clamped to the image (border
/// replication). With `flow` = F_a→b and `img` = frame b this reconstructs frame a.
///
/// Panics if the sizes differ (callers hold both from the same frame pair).
pub fn warp_backward(img: &FloatImage, flow: &FlowField) -> FloatImage {
    let (w, h, c) = img.dims();
    assert_eq!(
        (w, h),
        (flow.width, flow.height),
        "image and flow sizes differ"
    );
    let mut out = FloatImage::zeros(w, h, c).expect("same size as a valid image");
    out.data_mut()
        .par_chunks_mut(w * c)
        .enumerate()
        .for_each(|(y, row)| {
            for x in 0..w {
                let (u, v) = flow.at(x, y);
                let (sx, sy) = (x as f32 + u, y as f32 + v);
                for ch in 0..c {
                    row[x * c + ch] = img.sample_bilinear(sx, sy, ch);
                }
            }
        });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integer_shift_is_exact_inside() {
        let img = FloatImage::from_fn(8, 5, 3, |x, y, p| {
            p.copy_from_slice(&[x as f32, y as f32, (x * y) as f32]);
        })
        .unwrap();
        let flow = FlowField::from_fn(8, 5, |_, _| (2.0, -1.0));
        let out = warp_backward(&img, &flow);
        for y in 1..5 {
            for x in 0..6 {
                assert_eq!(out.pixel(x, y), img.pixel(x + 2, y - 1));
            }
        }
        // Border replication outside.
        assert_eq!(out.pixel(7, 0), img.pixel(7, 0));
    }
}
