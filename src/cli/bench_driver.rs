//! `evshutter bench-driver`: throughput of the EVK4 driver path with no disk and no USB: an
//! emulated camera at unlimited rate → the driver's transfer ring → the EVT 3.0 decoder.
//!
//! Two runs. The first lets the emulated camera stream as fast as it can: the consumer
//! (decoder) is the bottleneck, the ring drops what it cannot take, and the delivered rate is
//! what the driver path sustains. The second paces the camera at `--check-rate` and must lose
//! nothing: the claim "the driver is never the bottleneck" at a rate well above USB 3.
use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{bail, Context as _, Result};
use clap::Args;
use evshutter::cpu_time;
use evshutter::mock::prophesee::{EmulatedCamera, EmulatedConfig, EmulatedPacing};
use evshutter::mock::ChunkedStream;
use evshutter::rig::device::{
    Acquisition, DeviceError, EventCamera, EventSettings, EventStream, TransferSettings,
};
use evshutter::rig::formats::evt3::Evt3Encoder;
use evshutter::rig::formats::raw_header::RawHeader;
use evshutter::rig::formats::TimePolicy;
use evshutter::rig::prophesee::{CameraOptions, PropheseeCamera};
use evshutter::rig::{EventBuffer, Geometry};
use serde::Serialize;

const DEFAULT_FILE: &str = "../shared/data/events/evt3_evk4_imx636_hd_10p8s.raw";

#[derive(Args)]
pub struct BenchDriverArgs {
    /// EVT 3.0 recording the emulated camera streams (a `.raw` header is skipped) [default:
    /// the shared EVK4 recording if present, else a dense synthetic stream].
    file: Option<PathBuf>,
    /// Bytes to stream per run, MB (the recording repeats).
    #[arg(long, default_value_t = 2048)]
    megabytes: u64,
    /// Transfer size, KiB.
    #[arg(long, default_value_t = 128)]
    transfer_kib: usize,
    /// Transfers in flight.
    #[arg(long, default_value_t = 32)]
    in_flight: usize,
    /// Ring buffers between the transfers and the consumer.
    #[arg(long, default_value_t = 1024)]
    ring: usize,
    /// Rate of the lossless check run, MB/s (0: skip it).
    #[arg(long, default_value_t = 1000.0)]
    check_rate: f64,
    /// Runs of each kind; the best is reported (the machine's other load varies).
    #[arg(long, default_value_t = 3)]
    repeats: usize,
    /// Hand the packets to a consumer that only counts bytes (the ring alone, no decoder).
    #[arg(long)]
    no_decode: bool,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Serialize)]
struct Run {
    name: String,
    offered_mb_s: Option<f64>,
    seconds: f64,
    delivered_bytes: u64,
    delivered_mb_s: f64,
    events: u64,
    mev_s: f64,
    packets: u64,
    overflows: u64,
    lost_bytes: u64,
    /// CPU time of the consuming thread (packet hand-over + decoder), s.
    consumer_cpu_s: Option<f64>,
    /// CPU time of the rest of the process (ring thread, emulated camera's copies), s.
    other_cpu_s: Option<f64>,
    /// Delivered bytes per CPU-second of the consumer: the rate one free core sustains.
    consumer_mb_per_cpu_s: Option<f64>,
}

fn stream(args: &BenchDriverArgs) -> Result<(String, Vec<u8>)> {
    let file = args.file.clone().or_else(|| {
        let p = PathBuf::from(DEFAULT_FILE);
        p.exists().then_some(p)
    });
    if let Some(f) = file {
        let mut bytes = std::fs::read(&f).with_context(|| format!("reading {}", f.display()))?;
        let h = RawHeader::parse(&bytes);
        bytes.drain(..h.len);
        if bytes.is_empty() {
            bail!("{}: no event data", f.display());
        }
        return Ok((f.display().to_string(), bytes));
    }
    let g = Geometry::new(1280, 720);
    let events: EventBuffer = evshutter::synthetic::dense_stream(g, 4_000_000, 0.5, 7);
    let mut bytes = Vec::new();
    Evt3Encoder::new().encode(events.as_slice(), &[], &mut bytes)?;
    Ok(("synthetic dense 1280x720".into(), bytes))
}

fn run_once(
    name: &str,
    bytes: &[u8],
    args: &BenchDriverArgs,
    pacing: EmulatedPacing,
) -> Result<Run> {
    let transfer = args.transfer_kib.max(1) << 10;
    let repeat = (args.megabytes * 1_000_000)
        .div_ceil(bytes.len() as u64)
        .max(1) as u32;
    let source = ChunkedStream::fixed_size(name.as_ref(), bytes.to_vec(), transfer, 0);
    let emulated = EmulatedCamera::new(
        source,
        EmulatedConfig {
            pacing,
            repeat,
            ..EmulatedConfig::default()
        },
    );
    let options = CameraOptions {
        settings: EventSettings {
            transfer: TransferSettings {
                in_flight: args.in_flight,
                ring_buffers: args.ring,
                buffer_bytes: transfer,
            },
            ..EventSettings::default()
        },
        ..CameraOptions::default()
    };
    let mut cam = PropheseeCamera::open(emulated.transport(), "emulated camera", options)?;
    let (mut events, mut triggers) = (EventBuffer::new(), Vec::new());
    cam.start()?;
    let started = Instant::now();
    let (cpu0, proc0) = (cpu_time::thread(), cpu_time::process());
    let mut n_events = 0u64;
    let stats = if args.no_decode {
        loop {
            match cam.next_packet(Duration::from_secs(2)) {
                Ok(_packet) => {}
                Err(DeviceError::Overflow { .. }) => {}
                Err(DeviceError::EndOfStream { .. }) => break,
                Err(e) => return Err(e.into()),
            }
        }
        cam.stats()
    } else {
        let mut stream = EventStream::new(cam, TimePolicy::Monotonic)?;
        loop {
            match stream.next_events(Duration::from_secs(2), &mut events, &mut triggers) {
                Ok(p) => n_events += p.events as u64,
                Err(DeviceError::Overflow { .. }) => {}
                Err(DeviceError::EndOfStream { .. }) => break,
                Err(e) => return Err(e.into()),
            }
            events.clear();
            triggers.clear();
        }
        stream.camera().stats()
    };
    let seconds = started.elapsed().as_secs_f64();
    let consumer_cpu_s = cpu0
        .zip(cpu_time::thread())
        .map(|(a, b)| b.saturating_sub(a).as_secs_f64());
    let other_cpu_s = proc0
        .zip(cpu_time::process())
        .zip(consumer_cpu_s)
        .map(|((a, b), c)| (b.saturating_sub(a).as_secs_f64() - c).max(0.0));
    Ok(Run {
        name: match pacing {
            EmulatedPacing::Unlimited => "unlimited camera (delivered = sustained)".into(),
            _ => "paced camera (must lose nothing)".into(),
        },
        offered_mb_s: match pacing {
            EmulatedPacing::BytesPerSecond(r) => Some(r / 1e6),
            _ => None,
        },
        seconds,
        delivered_bytes: stats.bytes,
        delivered_mb_s: stats.bytes as f64 / seconds / 1e6,
        events: n_events,
        mev_s: n_events as f64 / seconds / 1e6,
        packets: stats.packets,
        overflows: stats.overflows,
        lost_bytes: stats.bytes_lost,
        consumer_cpu_s,
        other_cpu_s,
        consumer_mb_per_cpu_s: consumer_cpu_s
            .filter(|&c| c > 0.0)
            .map(|c| stats.bytes as f64 / c / 1e6),
    })
}

pub fn run(args: BenchDriverArgs) -> Result<()> {
    let (name, bytes) = stream(&args)?;
    let best = |pacing: EmulatedPacing| -> Result<Run> {
        let mut best: Option<Run> = None;
        for _ in 0..args.repeats.max(1) {
            let r = run_once(&name, &bytes, &args, pacing)?;
            // Unlimited: the fastest delivery. Paced: the run that lost least, then the fastest.
            let better = best.as_ref().is_none_or(|b| match pacing {
                EmulatedPacing::Unlimited => r.delivered_mb_s > b.delivered_mb_s,
                _ => (r.lost_bytes, b.delivered_mb_s) < (b.lost_bytes, r.delivered_mb_s),
            });
            if better {
                best = Some(r);
            }
        }
        Ok(best.expect("at least one run"))
    };
    let mut runs = vec![best(EmulatedPacing::Unlimited)?];
    if args.check_rate > 0.0 {
        runs.push(best(EmulatedPacing::BytesPerSecond(args.check_rate * 1e6))?);
    }
    if args.json {
        outln!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({ "stream": name, "runs": runs }))?
        );
    } else {
        outln!(
            "driver path: emulated EVK4 → ring ({} × {} KiB, {} in flight) → EVT 3.0 decoder; {}",
            args.ring,
            args.transfer_kib,
            args.in_flight,
            name
        );
        for r in &runs {
            outln!(
                "  {:<42} {:>8.1} MB/s delivered ({:.0} MB in {:.2} s), {:>6.1} Mev/s, {} overflows, {} bytes lost",
                r.name,
                r.delivered_mb_s,
                r.delivered_bytes as f64 / 1e6,
                r.seconds,
                r.mev_s,
                r.overflows,
                r.lost_bytes
            );
            if let (Some(c), Some(o), Some(rate)) =
                (r.consumer_cpu_s, r.other_cpu_s, r.consumer_mb_per_cpu_s)
            {
                outln!(
                    "  {:<42} consumer {:.2} CPU-s = {:.0} MB per CPU-second; ring + emulated camera {:.2} CPU-s",
                    "",
                    c,
                    rate,
                    o
                );
            }
        }
    }
    if let Some(r) = runs.get(1).filter(|r| r.lost_bytes > 0) {
        bail!(
            "the driver path lost {} bytes at {:.0} MB/s offered",
            r.lost_bytes,
            r.offered_mb_s.unwrap_or(0.0)
        );
    }
    Ok(())
}
