//! Flow benchmark (`evshutter bench-flow`) on a pair of [`exact_pair`](crate::sim::flow::exact_pair) images: a textured plane
//! under a known similarity motion, so the endpoint error measures the estimator alone.
use std::time::Instant;

use serde::Serialize;

use crate::sim::flow::exact_pair::{similarity_pair, Similarity, WaveTexture};
use crate::sim::flow::{
    estimate_bidirectional, estimate_flow_frames, FlowField, FlowFrame, FlowParams,
};

/// What `bench-flow` measured.
#[derive(Clone, Debug, Serialize)]
pub struct BenchFlowReport {
    pub width: usize,
    pub height: usize,
    pub threads: usize,
    pub repeats: usize,
    /// Preparing one frame (luminance, pyramid, gradients), median ms.
    pub prepare_ms: f64,
    /// One direction between prepared frames, median ms.
    pub flow_ms: f64,
    /// Both directions from raw images (what the simulator pays per frame pair), median ms.
    pub bidirectional_ms: f64,
    /// Process CPU time (all threads) of one direction, median ms — unlike wall time this
    /// barely moves when other processes share the cores. `None` off Linux.
    pub flow_cpu_ms: Option<f64>,
    /// Mean endpoint error of the measured motion over the valid pixels, px.
    pub epe_mean: f64,
    /// Largest true displacement, px.
    pub max_motion_px: f32,
}

/// CPU time of this process so far, ms.
fn cpu_ms() -> Option<f64> {
    crate::cpu_time::process().map(|d| d.as_secs_f64() * 1e3)
}

/// Times the estimator on a `width × height` textured pair moving by 24 px with a 2° rotation
/// about the centre (up to 41 px at the corners of 970×625).
pub fn bench_flow(
    width: usize,
    height: usize,
    repeats: usize,
    params: &FlowParams,
) -> Result<BenchFlowReport, crate::sim::flow::FlowError> {
    let texture = WaveTexture::new(7, 48);
    let motion = Similarity {
        angle: 2f32.to_radians(),
        scale: 1.0,
        tx: 24.0,
        ty: -5.0,
    };
    let (i0, i1, truth, mask) = similarity_pair(&texture, width, height, motion);
    let repeats = repeats.max(1);
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let mut prep = Vec::new();
    let mut one = Vec::new();
    let mut both = Vec::new();
    let mut cpu = Vec::new();
    let mut flow = FlowField::zeros(width, height);
    for _ in 0..repeats {
        let t = Instant::now();
        let f0 = FlowFrame::new(&i0, params);
        prep.push(t.elapsed().as_secs_f64() * 1e3);
        let f1 = FlowFrame::new(&i1, params);
        let (t, c) = (Instant::now(), cpu_ms());
        flow = estimate_flow_frames(&f0, &f1, params)?;
        one.push(t.elapsed().as_secs_f64() * 1e3);
        if let (Some(a), Some(b)) = (c, cpu_ms()) {
            cpu.push(b - a);
        }
        let t = Instant::now();
        let _ = estimate_bidirectional(&i0, &i1, params)?;
        both.push(t.elapsed().as_secs_f64() * 1e3);
    }
    let (epe_mean, _, _) = flow.endpoint_error(&truth, Some(&mask));
    Ok(BenchFlowReport {
        width,
        height,
        threads: rayon::current_num_threads(),
        repeats,
        prepare_ms: median(prep),
        flow_ms: median(one),
        bidirectional_ms: median(both),
        flow_cpu_ms: (!cpu.is_empty()).then(|| median(cpu)),
        epe_mean,
        max_motion_px: truth.max_magnitude(),
    })
}
