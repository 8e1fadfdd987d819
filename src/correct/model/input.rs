//! What the network reads: the RS image sRGB-encoded, and an event tensor.
//!
//! - [`Encoding::Fnf`] (the paper's): the FnF events for the requested t_ref as a voxel grid of
//!   [`BINS`] bins, linear in time over one **global** window (bin 0 at t_ref, the last bin at
//!   the row farthest from t_ref, `τ = |t' − t_ref| / max_y |t_y − t_ref|`), so a bin means the
//!   same time in every row and the network can read how far each row moved; bilinear in space.
//! - [`Encoding::Linearised`] (the ablation, EvUnroll's way): every event of the frame's span
//!   binned over that whole span, unfiltered and unflipped, plus a row-time map
//!   `(t_y − t_ref) / span` so the network knows each row's time relative to t_ref.
//!
//! Both are divided by the root mean square of their nonzero entries: event counts scale with
//! the contrast threshold's inverse, and after this the network never needs C (it is never
//! given it).
use crate::correct::fnf::RowClock;
use crate::correct::representation::{
    voxel_grid, Planes, Spatial, TimeWindow, ValueNorm, VoxelOptions,
};
use crate::correct::CorrectionInput;
use crate::image::{linear_to_srgb, FloatImage};

use super::ModelError;

/// Time bins of either encoding.
pub const BINS: usize = 5;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Encoding {
    Fnf,
    Linearised,
}

impl Encoding {
    pub fn channels(self) -> usize {
        match self {
            Encoding::Fnf => BINS,
            Encoding::Linearised => BINS + 1,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Encoding::Fnf => "fnf",
            Encoding::Linearised => "linearised",
        }
    }

    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "fnf" => Some(Encoding::Fnf),
            "linearised" | "linearized" => Some(Encoding::Linearised),
            _ => None,
        }
    }
}

/// The event tensor of one frame and how many events went into it.
#[derive(Clone, Debug, PartialEq)]
pub struct EventTensor {
    /// `encoding.channels()` planes of the frame's size.
    pub planes: Planes,
    /// Events that entered the planes (FnF events for [`Encoding::Fnf`]).
    pub events: usize,
    /// FnF events before t_ref (flipped); 0 for the linearised encoding.
    pub flipped: usize,
    /// What the planes were divided by (1 when empty).
    pub scale: f32,
}

/// The event tensor of `input` in `encoding` (checks the frame as every method does).
pub fn event_tensor(
    input: &CorrectionInput<'_>,
    encoding: Encoding,
) -> Result<EventTensor, ModelError> {
    let frame = input.frame()?;
    let (w, h) = frame.frame_size();
    match encoding {
        Encoding::Fnf => {
            let fnf = frame.transform();
            let mut planes = voxel_grid(
                &fnf,
                &VoxelOptions {
                    bins: BINS,
                    window: TimeWindow::Global,
                    spatial: Spatial::Bilinear,
                    norm: ValueNorm::None,
                },
            )
            .map_err(|e| ModelError::Input(e.to_string()))?;
            let scale = divide_by_rms(&mut planes.data);
            Ok(EventTensor {
                planes,
                events: fnf.len(),
                flipped: fnf.counts.flipped,
                scale,
            })
        }
        Encoding::Linearised => {
            let clock = RowClock::new(&input.timing);
            let (lo, hi) = clock.exposure_span();
            let span = (hi - lo).max(1) as f64;
            let mut planes = Planes::zeros(w, h, BINS + 1);
            let scale_t = (BINS - 1) as f64;
            let mut events = 0usize;
            frame.for_each_mapped(lo, hi + 1, |e| {
                let ts = (((e.t - lo) as f64 / span) * scale_t).clamp(0.0, scale_t);
                let b0 = ts.floor() as usize;
                let frac = (ts - b0 as f64) as f32;
                let p = if e.on { 1.0 } else { -1.0 };
                planes.splat(b0, e.x, e.y, p * (1.0 - frac), Spatial::Bilinear);
                if frac > 0.0 && b0 + 1 < BINS {
                    planes.splat(b0 + 1, e.x, e.y, p * frac, Spatial::Bilinear);
                }
                events += 1;
            });
            let n = w * h;
            let scale = divide_by_rms(&mut planes.data[..BINS * n]);
            for y in 0..h {
                let v = ((clock.mid(y) - input.t_ref_us) as f64 / span) as f32;
                planes.data[BINS * n + y * w..BINS * n + (y + 1) * w].fill(v);
            }
            Ok(EventTensor {
                planes,
                events,
                flipped: 0,
                scale,
            })
        }
    }
}

/// Divides by the RMS of the nonzero entries; returns the divisor (1 when all are zero).
fn divide_by_rms(v: &mut [f32]) -> f32 {
    let (mut n, mut s2) = (0usize, 0f64);
    for &x in v.iter().filter(|x| **x != 0.0) {
        n += 1;
        s2 += (x as f64) * (x as f64);
    }
    if n == 0 {
        return 1.0;
    }
    let rms = (s2 / n as f64).sqrt() as f32;
    if rms > 0.0 {
        v.iter_mut().for_each(|x| *x /= rms);
        rms
    } else {
        1.0
    }
}

/// The RS image as the network reads it: 3 channels, sRGB-encoded, clamped to [0, 1],
/// channel-major (a grey image is repeated in all three).
pub fn srgb_planes(linear: &FloatImage) -> Vec<f32> {
    let rgb = if linear.channels() == 3 {
        linear.clone()
    } else {
        linear.to_rgb()
    };
    let (w, h, _) = rgb.dims();
    let mut out = vec![0f32; 3 * w * h];
    for (i, px) in rgb.data().chunks_exact(3).enumerate() {
        for c in 0..3 {
            out[c * w * h + i] = linear_to_srgb(px[c].clamp(0.0, 1.0));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rms_normalisation_removes_the_event_scale() {
        let mut a = vec![0.0, 2.0, -2.0, 0.0, 4.0];
        let mut b: Vec<f32> = a.iter().map(|v| v * 3.0).collect();
        divide_by_rms(&mut a);
        divide_by_rms(&mut b);
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).abs() < 1e-6);
        }
        let mut z = vec![0.0f32; 4];
        assert_eq!(divide_by_rms(&mut z), 1.0);
        assert!(z.iter().all(|v| *v == 0.0));
    }
}
