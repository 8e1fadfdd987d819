//! Forward–backward consistency: which pixels of a frame have a visible match in the other.
use rayon::prelude::*;

use super::field::FlowField;

/// For each pixel `p` of frame a: 1 where it has **no** visible match in frame b (occluded
/// there, or moved out of the image), 0 where it does.
///
/// Test of Sundaram, Brox & Keutzer (2010): following `forward` (F_a→b) to `q = p + F(p)` and
/// `backward` (F_b→a) back should return to `p`; the allowed round-trip error grows with the
/// motion, `|F(p) + B(q)|² ≤ 0.01·(|F(p)|² + |B(q)|²) + 0.5`, because flow errors do too.
pub fn occlusion_mask(forward: &FlowField, backward: &FlowField) -> Vec<f32> {
    assert_eq!(
        (forward.width, forward.height),
        (backward.width, backward.height),
        "flow sizes differ"
    );
    let (w, h) = (forward.width, forward.height);
    let mut out = vec![0f32; w * h];
    out.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        for (x, o) in row.iter_mut().enumerate() {
            let (u, v) = forward.at(x, y);
            let (qx, qy) = (x as f32 + u, y as f32 + v);
            let outside = qx < -0.5 || qy < -0.5 || qx > w as f32 - 0.5 || qy > h as f32 - 0.5;
            let (bu, bv) = backward.sample(qx, qy);
            let (eu, ev) = (u + bu, v + bv);
            let err = eu * eu + ev * ev;
            let allowed = 0.01 * (u * u + v * v + bu * bu + bv * bv) + 0.5;
            *o = if outside || err > allowed { 1.0 } else { 0.0 };
        }
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn consistent_translation_and_an_occluder() {
        // Frame a → b: everything moves 3 px right.
        let (w, h) = (20, 6);
        let f = FlowField::from_fn(w, h, |_, _| (3.0, 0.0));
        let b = FlowField::from_fn(w, h, |_, _| (-3.0, 0.0));
        let m = occlusion_mask(&f, &b);
        for y in 0..h {
            for x in 0..w {
                // The last three columns leave the image.
                assert_eq!(
                    m[y * w + x],
                    if x >= w - 3 { 1.0 } else { 0.0 },
                    "({x},{y})"
                );
            }
        }
        // A backward flow that disagrees (static where forward moves) flags those pixels.
        let b2 = FlowField::from_fn(w, h, |x, _| if x >= 10 { (0.0, 0.0) } else { (-3.0, 0.0) });
        let m2 = occlusion_mask(&f, &b2);
        assert_eq!(m2[2 * w + 8], 1.0); // lands at 11, where B says static
        assert_eq!(m2[2 * w + 5], 0.0); // lands at 8, consistent
    }
}
