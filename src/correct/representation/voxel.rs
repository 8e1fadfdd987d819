//! Voxel grids linear in time (Zhu et al. 2019): `V(x, y, b) = Σ p·max(0, 1 − |b − t*|)` with
//! `t* = (B − 1)·τ`, τ ∈ [0, 1] the event's normalised time.
use super::{Planes, RepresentationError, Spatial};
use crate::correct::fnf::FnfEvents;

/// What "time 0 to 1" means for an FnF stream — the paper does not say (method.md §1), so all
/// three readings are offered.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum TimeWindow {
    /// One window for the whole frame: `τ = (t' − t_ref) / max_y |t_y − t_ref|`. Bins mean the
    /// same time in every row; rows near t_ref fill only the first bins.
    #[default]
    Global,
    /// Each row's own span: `τ = (t' − t_ref) / |t_y − t_ref|` (SelfUnroll's per-row binning).
    /// Every row's stream fills all bins from GS (first bin) to RS (last bin).
    PerRow,
    /// First to last kept event, as E2VID (a zero-length range counts as 1 µs).
    EventRange,
}

/// Per-grid value normalisation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum ValueNorm {
    #[default]
    None,
    /// E2VID: the nonzero entries to mean 0 / standard deviation 1 (`mean = Σ/nnz`,
    /// `std = sqrt(Σv²/nnz − mean²)`); zeros stay zero.
    NonzeroMeanStd,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct VoxelOptions {
    pub bins: usize,
    pub window: TimeWindow,
    pub spatial: Spatial,
    pub norm: ValueNorm,
}

impl Default for VoxelOptions {
    /// TimeLens' 5 bins, global window, no normalisation.
    fn default() -> Self {
        Self {
            bins: 5,
            window: TimeWindow::Global,
            spatial: Spatial::Nearest,
            norm: ValueNorm::None,
        }
    }
}

/// The voxel grid of a transformed stream: `bins` planes, plane 0 at the GS time.
pub fn voxel_grid(events: &FnfEvents, opts: &VoxelOptions) -> Result<Planes, RepresentationError> {
    let bins = opts.bins;
    if bins == 0 {
        return Err(RepresentationError::NoBins(bins));
    }
    let mut out = Planes::zeros(events.frame_width, events.frame_height, bins);
    let t_ref = events.t_ref_us;
    let (lo, len) = match opts.window {
        TimeWindow::Global | TimeWindow::PerRow => (0, events.max_span_us),
        TimeWindow::EventRange => {
            let lo = events.t.iter().min().map_or(0, |t| t - t_ref);
            let hi = events.t.iter().max().map_or(0, |t| t - t_ref);
            (lo, hi - lo)
        }
    };
    let scale = (bins - 1) as f64;
    for i in 0..events.len() {
        let dt = events.t[i] - t_ref;
        let (num, den) = match opts.window {
            TimeWindow::PerRow => (dt, events.span_us[i]),
            _ => (dt - lo, len),
        };
        // A zero-length window puts everything at τ = 0 (as E2VID's ΔT := 1 does).
        let tau = if den > 0 {
            num as f64 / den as f64
        } else {
            0.0
        };
        let ts = (tau * scale).clamp(0.0, scale);
        let b0 = ts.floor() as usize;
        let frac = (ts - b0 as f64) as f32;
        let p = if events.on[i] { 1.0 } else { -1.0 };
        let (x, y) = (events.x[i], events.y[i]);
        out.splat(b0, x, y, p * (1.0 - frac), opts.spatial);
        if frac > 0.0 && b0 + 1 < bins {
            out.splat(b0 + 1, x, y, p * frac, opts.spatial);
        }
    }
    if opts.norm == ValueNorm::NonzeroMeanStd {
        normalise_nonzero(&mut out.data);
    }
    Ok(out)
}

fn normalise_nonzero(v: &mut [f32]) {
    let (mut n, mut s, mut s2) = (0usize, 0f64, 0f64);
    for &x in v.iter().filter(|x| **x != 0.0) {
        n += 1;
        s += x as f64;
        s2 += (x as f64) * (x as f64);
    }
    if n == 0 {
        return;
    }
    let mean = s / n as f64;
    let std = (s2 / n as f64 - mean * mean).max(0.0).sqrt();
    if std <= 0.0 {
        return;
    }
    for x in v.iter_mut().filter(|x| **x != 0.0) {
        *x = ((*x as f64 - mean) / std) as f32;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::correct::fnf::Side;
    use crate::correct::representation::{event_counts, polarity_sum};

    /// A 3×2 frame, t_ref = 1000, spans 40 (row 0) and 20 (row 1).
    fn stream() -> FnfEvents {
        let mut e = FnfEvents {
            t_ref_us: 1000,
            frame_width: 3,
            frame_height: 2,
            max_span_us: 40,
            ..Default::default()
        };
        for (x, y, dt, on, span) in [
            (0.0, 0.0, 0, true, 40),
            (1.0, 0.0, 10, false, 40),
            (1.0, 0.0, 40, true, 40),
            (2.0, 1.0, 10, true, 20),
            (0.5, 1.0, 20, false, 20),
        ] {
            e.x.push(x);
            e.y.push(y);
            e.t.push(1000 + dt);
            e.on.push(on);
            e.side.push(Side::After);
            e.span_us.push(span);
        }
        e
    }

    #[test]
    fn global_window_bins_by_frame_span() {
        // 5 bins over 40 µs: dt 0 → bin 0; 10 → 1.0; 40 → 4.0; 10 → 1.0; 20 → 2.0.
        let opts = VoxelOptions::default();
        let v = voxel_grid(&stream(), &opts).unwrap();
        assert_eq!(v.at(0, 0, 0), 1.0);
        assert_eq!(v.at(1, 1, 0), -1.0);
        assert_eq!(v.at(4, 1, 0), 1.0);
        assert_eq!(v.at(1, 2, 1), 1.0);
        // x = 0.5 rounds to pixel 1 (half away from zero).
        assert_eq!(v.at(2, 1, 1), -1.0);
        assert_eq!(v.data.iter().filter(|&&x| x != 0.0).count(), 5);
        // Total polarity is preserved per pixel across bins.
        let sum = polarity_sum(&stream(), Spatial::Nearest);
        for y in 0..2 {
            for x in 0..3 {
                let across: f32 = (0..5).map(|b| v.at(b, x, y)).sum();
                assert_eq!(across, sum.at(0, x, y));
            }
        }
    }

    #[test]
    fn per_row_window_and_linear_weights() {
        // 4 bins: row 1's span is 20, so dt 10 → t* = 1.5 and dt 20 → 3.
        let opts = VoxelOptions {
            bins: 4,
            window: TimeWindow::PerRow,
            ..Default::default()
        };
        let v = voxel_grid(&stream(), &opts).unwrap();
        assert_eq!(v.at(1, 2, 1), 0.5);
        assert_eq!(v.at(2, 2, 1), 0.5);
        assert_eq!(v.at(3, 1, 1), -1.0);
        // Row 0 (span 40): dt 10 → t* = 0.75.
        assert_eq!(v.at(0, 1, 0), -0.25);
        assert_eq!(v.at(1, 1, 0), -0.75);
    }

    #[test]
    fn event_range_bilinear_and_normalised() {
        let opts = VoxelOptions {
            bins: 2,
            window: TimeWindow::EventRange,
            spatial: Spatial::Bilinear,
            norm: ValueNorm::None,
        };
        let v = voxel_grid(&stream(), &opts).unwrap();
        // Range 0..40: dt 20 → t* = 0.5, split over bins; x = 0.5 splits over pixels 0 and 1.
        assert_eq!(v.at(0, 0, 1), -0.25);
        assert_eq!(v.at(1, 1, 1), -0.25);
        let n = voxel_grid(
            &stream(),
            &VoxelOptions {
                norm: ValueNorm::NonzeroMeanStd,
                ..opts
            },
        )
        .unwrap();
        let nz: Vec<f64> = n
            .data
            .iter()
            .filter(|x| **x != 0.0)
            .map(|&x| x as f64)
            .collect();
        let mean = nz.iter().sum::<f64>() / nz.len() as f64;
        let var = nz.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / nz.len() as f64;
        assert!(
            mean.abs() < 1e-6 && (var - 1.0).abs() < 1e-5,
            "{mean} {var}"
        );
        assert_eq!(
            voxel_grid(&stream(), &VoxelOptions { bins: 0, ..opts }),
            Err(RepresentationError::NoBins(0))
        );
    }

    #[test]
    fn counts_split_polarities() {
        let c = event_counts(&stream(), Spatial::Nearest);
        assert_eq!((c.at(0, 1, 0), c.at(1, 1, 0)), (1.0, 1.0));
        assert_eq!(c.plane(0).iter().sum::<f32>(), 3.0);
        assert_eq!(c.plane(1).iter().sum::<f32>(), 2.0);
    }
}
