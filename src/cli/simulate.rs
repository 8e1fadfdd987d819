//! `evshutter simulate`: a simulated RS-ERGB sequence from a built-in scene or a scene spec.
use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use evshutter::rig::sequence::{Durability, WriterOptions};
use evshutter::rig::Geometry;
use evshutter::sim::builtin;
use evshutter::sim::events::{centred_homography, AdaptiveConfig, EventSimConfig};
use evshutter::sim::pipeline::{simulate_scene, EventSensorGrid, RefPoint, SceneSimSettings};
use evshutter::sim::spec::BuildOptions;
use evshutter::sim::strobe::FrameStrobe;
use indicatif::{ProgressBar, ProgressStyle};

#[derive(Args)]
pub struct SimulateArgs {
    /// Built-in scene name (see --list-scenes) or a scene spec file (.toml).
    #[arg(long, default_value = "demo")]
    scene: String,
    /// List the built-in scenes and exit.
    #[arg(long)]
    list_scenes: bool,
    /// Output sequence folder (new or empty).
    #[arg(short, long, required_unless_present = "list_scenes")]
    out: Option<PathBuf>,
    /// RS frames to simulate.
    #[arg(long, default_value_t = 4)]
    frames: usize,
    /// RS frame rate, Hz.
    #[arg(long, default_value_t = 30.0)]
    fps: f64,
    /// Row 0's mid-exposure of the first frame, µs (any event-clock time, e.g. 1099511627776).
    #[arg(long, default_value_t = 100_000)]
    start_us: i64,
    /// Readout: mid-exposure of the last row minus the first's, µs.
    #[arg(long, default_value_t = 20_000)]
    readout_us: i64,
    /// Exposure of the blurry RS images, µs.
    #[arg(long, default_value_t = 8_000)]
    exposure_us: i64,
    /// GS ground-truth times per frame: first, middle, last or µs after row 0 (comma-separated).
    #[arg(long, default_value = "middle", value_delimiter = ',')]
    t_ref: Vec<RefPoint>,
    /// Event sensor preset: clean (ideal) or noisy (v2e-like mismatch, noise, refractory).
    #[arg(long, default_value = "noisy")]
    events: String,
    /// Contrast threshold C (both polarities), log units.
    #[arg(long)]
    contrast: Option<f64>,
    /// Per-pixel threshold mismatch σ.
    #[arg(long)]
    sigma: Option<f64>,
    /// Seed of the scene's randomness and the event sensor.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Render at this width (pixel quantities of the scene scale with it).
    #[arg(long)]
    width: Option<usize>,
    #[arg(long)]
    height: Option<usize>,
    /// Event sensor of its own size WxH (a misaligned beamsplitter); default: the frame's grid.
    #[arg(long)]
    event_geometry: Option<Geometry>,
    /// Frame pixels per event pixel (with --event-geometry).
    #[arg(long, default_value_t = 1.0)]
    event_scale: f64,
    /// Rotation of the event sensor against the frame, degrees.
    #[arg(long, default_value_t = 0.0)]
    event_rotation_deg: f64,
    /// Shift of the event sensor's centre in the frame, pixels: DX,DY.
    #[arg(long, value_delimiter = ',', default_value = "0,0")]
    event_shift: Vec<f64>,
    /// The whole event → frame homography instead of scale/rotation/shift: nine numbers,
    /// row-major (with --event-geometry).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    event_homography: Option<Vec<f64>>,
    /// ε in the event pixel's log(I + ε), linear intensity (sets how a dark pixel responds).
    #[arg(long)]
    log_eps: Option<f64>,
    /// Wire the frame camera's exposure strobe to this trigger-in channel: rising edge at
    /// exposure start, falling at end, on the event clock (a calibration sequence).
    #[arg(long)]
    strobe_channel: Option<u8>,
    /// Exposure the strobe shows, µs (default: --exposure-us).
    #[arg(long)]
    strobe_exposure_us: Option<i64>,
    /// With --strobe-channel: event time = frame-camera time + this (µs, fractions allowed) …
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    frame_clock_offset_us: f64,
    /// … + this drift (ppm) × frame-camera time.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    frame_clock_drift_ppm: f64,
    /// Largest log-intensity change between event-simulator samples.
    #[arg(long, default_value_t = 0.1)]
    max_log_step: f64,
    /// Skip fdatasync (faster; not power-cut safe).
    #[arg(long)]
    no_fsync: bool,
}

pub fn run(a: SimulateArgs) -> Result<()> {
    if a.list_scenes {
        for n in builtin::names() {
            outln!("{n}");
        }
        return Ok(());
    }
    let out = a.out.clone().context("--out is required")?;
    let build = BuildOptions {
        width: a.width,
        height: a.height,
        seed: Some(a.seed),
        ..BuildOptions::default()
    };
    let scene = builtin::scene_or_file(&a.scene, &build).map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut events = match a.events.as_str() {
        "clean" => EventSimConfig::clean(),
        "noisy" => EventSimConfig::noisy(),
        other => anyhow::bail!("--events {other:?}: expected clean or noisy"),
    }
    .with_seed(a.seed);
    if let Some(c) = a.contrast {
        events.contrast_pos = c;
        events.contrast_neg = c;
    }
    if let Some(s) = a.sigma {
        events.threshold_sigma = s;
    }
    if let Some(e) = a.log_eps {
        events.log_eps = e;
    }
    let event_sensor = match (a.event_geometry, &a.event_homography) {
        (None, None) => None,
        (None, Some(_)) => anyhow::bail!("--event-homography needs --event-geometry WxH"),
        (Some(g), Some(h)) => {
            let m: [f64; 9] = h.as_slice().try_into().map_err(|_| {
                anyhow::anyhow!(
                    "--event-homography has {} numbers: expected 9 (row-major 3×3)",
                    h.len()
                )
            })?;
            Some(EventSensorGrid {
                geometry: g,
                event_to_frame: m,
            })
        }
        (Some(g), None) => {
            let shift = match a.event_shift.as_slice() {
                [x, y] => (*x, *y),
                other => anyhow::bail!("--event-shift {other:?}: expected DX,DY"),
            };
            let m = centred_homography(
                (g.width as usize, g.height as usize),
                (scene.width, scene.height),
                a.event_scale,
                a.event_rotation_deg.to_radians(),
                shift,
            );
            Some(EventSensorGrid {
                geometry: g,
                event_to_frame: [
                    m[0][0], m[0][1], m[0][2], m[1][0], m[1][1], m[1][2], m[2][0], m[2][1], m[2][2],
                ],
            })
        }
    };
    let settings = SceneSimSettings {
        frames: a.frames,
        frame_rate_hz: a.fps,
        start_us: a.start_us,
        readout_us: a.readout_us,
        blurry_exposure_us: a.exposure_us,
        t_refs: a.t_ref.clone(),
        events,
        adaptive: AdaptiveConfig {
            max_log_step: a.max_log_step,
            ..AdaptiveConfig::default()
        },
        event_sensor,
        scene_name: a.scene.clone(),
        strobe: a.strobe_channel.map(|channel| FrameStrobe {
            channel,
            exposure_us: a.strobe_exposure_us.unwrap_or(a.exposure_us),
            offset_us: a.frame_clock_offset_us,
            drift_ppm: a.frame_clock_drift_ppm,
        }),
        writer: WriterOptions {
            durability: if a.no_fsync {
                Durability::Flush
            } else {
                Durability::Fsync
            },
            ..WriterOptions::default()
        },
    };
    let bar = ProgressBar::new(a.frames as u64);
    bar.set_style(
        ProgressStyle::with_template("simulating [{bar:40}] {pos}/{len} frames, eta {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    let report = simulate_scene(&scene, &settings, &out, |done, _| {
        bar.set_position(done as u64)
    })?;
    bar.finish_and_clear();
    if let Some(s) = &settings.strobe {
        outln!(
            "  strobe on trigger channel {}: event time = frame time {:+.3} µs {:+.3} ppm × frame time",
            s.channel,
            s.offset_us,
            s.drift_ppm
        );
    }
    if let Some(g) = &settings.event_sensor {
        let m = g.event_to_frame;
        outln!(
            "  event → frame homography: [{:.6} {:.6} {:.4}; {:.6} {:.6} {:.4}; {:.3e} {:.3e} {:.4}]",
            m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7], m[8]
        );
    }
    outln!(
        "{}: {} frames {}×{} (sharp RS, blurry RS {} µs, GS at {} t_ref), {} events on {}×{}, in {:.1} s",
        out.display(),
        report.frames,
        scene.width,
        scene.height,
        a.exposure_us,
        a.t_ref.len(),
        report.events,
        report.manifest.event_sensor.width,
        report.manifest.event_sensor.height,
        report.elapsed.as_secs_f64()
    );
    outln!(
        "  event simulation: {} latent renders ({:.1} s), simulator {:.1} s; frames {:.1} s",
        report.samples_rendered,
        report.render_time.as_secs_f64(),
        report.event_time.as_secs_f64(),
        report.frame_time.as_secs_f64()
    );
    Ok(())
}
