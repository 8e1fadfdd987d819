//! `evshutter bench-net`: the network's inference time per frame (event tensor, forward pass,
//! whole correction), peak memory, parameters and FLOPs, on a simulated frame with noisy
//! events — by default 970×625, the RS-ERGB size the budget is stated at.
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use serde::Serialize;

use crate::correct::model::input::{event_tensor, Encoding};
use crate::correct::model::network::EvShutterNet;
use crate::correct::model::train::data::{simulate_frame, Sample};
use crate::correct::model::weights::{fresh, load_file, parameter_count, LoadedNet};
use crate::correct::model::{ModelError, NetCorrector};
use crate::sim::events::EventSimConfig;
use crate::sim::spec::BuildOptions;
use crate::timing::RowTiming;

#[derive(Clone, Debug)]
pub struct NetBenchOptions {
    pub scene: String,
    pub width: usize,
    pub height: usize,
    pub readout_us: i64,
    pub repeats: usize,
}

impl Default for NetBenchOptions {
    fn default() -> Self {
        Self {
            scene: "translate".into(),
            width: 970,
            height: 625,
            readout_us: 30_000,
            repeats: 3,
        }
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct NetBenchReport {
    pub scene: String,
    pub width: usize,
    pub height: usize,
    pub events: usize,
    pub fnf_events: usize,
    pub parameters: usize,
    pub gflop: f64,
    pub threads: usize,
    /// Medians over the repeats, ms.
    pub event_tensor_ms: f64,
    pub forward_ms: f64,
    pub total_ms: f64,
    /// One modulated deformable convolution at the finest level's size (24 → 24 channels at
    /// ¼ resolution), forward, median ms.
    pub dcn_ms: f64,
    /// The plain 3×3 convolution of the same size, for comparison, ms.
    pub conv_ms: f64,
    /// Peak resident memory of the process (VmHWM), MiB.
    pub peak_rss_mib: Option<f64>,
    pub weights: String,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// The process's peak resident set size, MiB (Linux).
pub fn peak_rss_mib() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

/// A simulated frame of a built-in scene at the given size (noisy events, t_ref mid-readout).
pub fn bench_frame(o: &NetBenchOptions, encoding: Encoding) -> Result<Sample, ModelError> {
    let scene = crate::sim::builtin::scene_or_file(
        &o.scene,
        &BuildOptions {
            width: Some(o.width),
            height: Some(o.height),
            ..Default::default()
        },
    )
    .map_err(|e| ModelError::Input(e.to_string()))?;
    let t0 = 500_000;
    let timing = RowTiming::new(o.height as u32, t0, o.readout_us, 0)
        .map_err(|e| ModelError::Input(e.to_string()))?;
    simulate_frame(
        &scene,
        o.scene.clone(),
        timing,
        t0 + o.readout_us / 2,
        &EventSimConfig::noisy().with_seed(7),
        encoding,
        true,
    )
}

/// Which network `bench-net` times.
#[derive(Clone, Debug, PartialEq)]
pub enum NetChoice {
    /// The weights shipped in the binary.
    Builtin,
    /// A weights file.
    File(PathBuf),
    /// Freshly initialised weights of this encoding: the cost of the architecture alone,
    /// before any training.
    Untrained(Encoding),
}

/// The corrector of `choice`.
pub fn load_net(choice: &NetChoice) -> Result<Arc<NetCorrector>, ModelError> {
    Ok(match choice {
        NetChoice::Builtin => NetCorrector::builtin()?,
        NetChoice::File(path) => Arc::new(NetCorrector::new(load_file(path)?)),
        NetChoice::Untrained(encoding) => {
            let varmap = candle_nn::VarMap::new();
            Arc::new(NetCorrector::new(LoadedNet {
                net: fresh(*encoding, &varmap)?,
                metadata: Default::default(),
                source: "untrained".into(),
            }))
        }
    })
}

pub fn bench_net(o: &NetBenchOptions, net: &NetCorrector) -> Result<NetBenchReport, ModelError> {
    let encoding = net.encoding();
    let sample = bench_frame(o, encoding)?;
    let lin = sample.linear.as_ref().expect("kept");
    let (w, h) = (sample.width, sample.height);
    let alignment = lin.alignment()?;
    let input = lin.input(&alignment);
    let mut ev_ms = Vec::new();
    let mut fwd_ms = Vec::new();
    let mut total_ms = Vec::new();
    let mut fnf = 0;
    let dev = candle_core::Device::Cpu;
    let rs = candle_core::Tensor::from_vec(sample.rs.clone(), (1, 3, h, w), &dev)?;
    let evt =
        candle_core::Tensor::from_vec(sample.events.clone(), (1, encoding.channels(), h, w), &dev)?;
    for _ in 0..o.repeats.max(1) {
        let t = Instant::now();
        let ev = event_tensor(&input, encoding)?;
        ev_ms.push(t.elapsed().as_secs_f64() * 1e3);
        fnf = ev.events;
        let t = Instant::now();
        let out = net.loaded().net.forward(&rs, &evt)?;
        let _ = out.image.flatten_all()?.to_vec1::<f32>()?;
        fwd_ms.push(t.elapsed().as_secs_f64() * 1e3);
        let t = Instant::now();
        net.correct(&input)?;
        total_ms.push(t.elapsed().as_secs_f64() * 1e3);
    }
    let (dcn_ms, conv_ms) = time_dcn(w / 4, h / 4, 24, o.repeats.max(1))?;
    Ok(NetBenchReport {
        scene: o.scene.clone(),
        width: w,
        height: h,
        events: lin.events.len(),
        fnf_events: fnf,
        parameters: parameter_count(encoding)?,
        gflop: 2.0 * EvShutterNet::macs(encoding, w, h) as f64 * 1e-9,
        threads: rayon::current_num_threads(),
        event_tensor_ms: median(ev_ms),
        forward_ms: median(fwd_ms),
        total_ms: median(total_ms),
        dcn_ms,
        conv_ms,
        peak_rss_mib: peak_rss_mib(),
        weights: net.loaded().source.clone(),
    })
}

/// Median ms of a DCN and a plain 3×3 convolution on a (1, c, h, w) tensor with random
/// fractional offsets.
fn time_dcn(w: usize, h: usize, c: usize, repeats: usize) -> Result<(f64, f64), ModelError> {
    use candle_core::{Device, Tensor};
    let dev = Device::Cpu;
    let x = Tensor::rand(0f32, 1.0, (1, c, h, w), &dev)?;
    let off = Tensor::rand(-1.5f32, 1.5, (1, 18, h, w), &dev)?;
    let mask = Tensor::rand(0f32, 1.0, (1, 9, h, w), &dev)?;
    let wt = Tensor::rand(-0.1f32, 0.1, (c, c, 3, 3), &dev)?;
    let (mut d, mut k) = (Vec::new(), Vec::new());
    for _ in 0..repeats {
        let t = Instant::now();
        crate::correct::model::dcn::deform_conv2d(&x, &off, &mask, &wt, None)?
            .sum_all()?
            .to_scalar::<f32>()?;
        d.push(t.elapsed().as_secs_f64() * 1e3);
        let t = Instant::now();
        crate::correct::model::conv::conv3x3(&x, &wt, None, 1)?
            .sum_all()?
            .to_scalar::<f32>()?;
        k.push(t.elapsed().as_secs_f64() * 1e3);
    }
    Ok((median(d), median(k)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_untrained_network_loads_and_a_missing_file_is_named() {
        let net = load_net(&NetChoice::Untrained(Encoding::Fnf)).unwrap();
        assert_eq!(net.loaded().source, "untrained");
        let e = load_net(&NetChoice::File("/nonexistent/weights.safetensors".into()))
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("/nonexistent/weights.safetensors"), "{e}");
    }
}
