//! `evshutter simulate`: a simulated RS-ERGB sequence from a built-in scene, a scene spec, or
//! a folder of real GS frames (`--frames DIR`).
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;
use evshutter::acquire::convert::{convert, ConvertOptions};
use evshutter::image::Transfer;
use evshutter::rig::sequence::{Durability, SequenceReader, WriterOptions};
use evshutter::rig::Geometry;
use evshutter::sim::builtin;
use evshutter::sim::events::{AdaptiveConfig, EventSimConfig};
use evshutter::sim::flow::FlowParams;
use evshutter::sim::frame_timing::{check_frame_timing, periodic_rs_frames, FrameTimingError};
use evshutter::sim::from_frames::{simulate_frames, FramesSimSettings};
use evshutter::sim::interpolate::{
    FolderOptions, GsSequence, Interpolation, RsSimSettings, TimeUnit,
};
use evshutter::sim::pipeline::{simulate_scene, EventSensorGrid, RefPoint, SceneSimSettings};
use evshutter::sim::spec::BuildOptions;
use evshutter::sim::strobe::FrameStrobe;
use indicatif::{ProgressBar, ProgressStyle};

#[derive(Args)]
pub struct SimulateArgs {
    /// Built-in scene name (see --list-scenes) or a scene spec file (.toml); default demo.
    #[arg(long, conflicts_with = "frames")]
    scene: Option<String>,
    /// Simulate from a folder of real GS frames (.png/.jpg/.exr, in natural name order) instead
    /// of a scene: flow-based interpolation, Eq. 1 per row, events from the latent video.
    #[arg(long, value_name = "DIR")]
    frames: Option<PathBuf>,
    /// Timestamps of the GS frames, one per line (default DIR/timestamps.txt; integers = µs,
    /// decimals = seconds, `# unit: us|s` overrides).
    #[arg(long, requires = "frames")]
    timestamps: Option<PathBuf>,
    /// Unit of the timestamps file: auto, us or s.
    #[arg(long, default_value = "auto", requires = "frames")]
    time_unit: TimeUnit,
    /// How PNG/JPEG codes of the GS frames encode light: srgb or linear (EXR is linear).
    #[arg(long, default_value = "srgb", requires = "frames")]
    transfer: Transfer,
    /// Frames inserted per GS pair: adaptive (≤ 1 px between latent frames, vid2e),
    /// adaptive:PX, fixed:N (N steps per pair), optionally `,max_steps=N` for adaptive.
    #[arg(long, default_value = "adaptive", requires = "frames")]
    interpolation: Interpolation,
    /// Coarser, faster optical flow (skips the full-resolution level).
    #[arg(long, requires = "frames")]
    fast_flow: bool,
    /// List the built-in scenes and exit.
    #[arg(long)]
    list_scenes: bool,
    /// Output sequence folder (new or empty).
    #[arg(short, long, required_unless_present = "list_scenes")]
    out: Option<PathBuf>,
    /// RS frames to simulate (default 4 from a scene; from GS frames, all that fit).
    #[arg(short = 'n', long)]
    count: Option<usize>,
    /// RS frame rate, Hz.
    #[arg(long, default_value_t = 30.0)]
    fps: f64,
    /// Row 0's mid-exposure of the first frame, µs (any event-clock time, e.g. 1099511627776);
    /// default 100000 for a scene, the earliest that fits the GS frames for --frames.
    #[arg(long)]
    start_us: Option<i64>,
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
    #[arg(long, conflicts_with = "frames")]
    width: Option<usize>,
    #[arg(long, conflicts_with = "frames")]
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
    #[arg(long, conflicts_with = "frames")]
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
    /// Largest log-intensity change between event-simulator samples of a scene (from GS
    /// frames the samples are the latent frames).
    #[arg(long, default_value_t = 0.1, conflicts_with = "frames")]
    max_log_step: f64,
    /// Skip fdatasync (faster; not power-cut safe).
    #[arg(long)]
    no_fsync: bool,
    /// Also write the simulated events (and triggers) to this file, in the format of its
    /// extension (.h5 with the hdf5 feature, .raw, .dat, .csv); checked by digests.
    #[arg(long, value_name = "FILE")]
    events_out: Option<PathBuf>,
}

pub fn run(a: SimulateArgs) -> Result<()> {
    if a.list_scenes {
        for n in builtin::names() {
            outln!("{n}");
        }
        return Ok(());
    }
    let out = a.out.clone().context("--out is required")?;
    check_frame_timing(a.readout_us, a.exposure_us, a.fps, &a.t_ref).map_err(flag_error)?;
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
    let writer = WriterOptions {
        durability: if a.no_fsync {
            Durability::Flush
        } else {
            Durability::Fsync
        },
        ..WriterOptions::default()
    };
    match a.frames.clone() {
        Some(dir) => run_frames(&a, &dir, &out, events, writer)?,
        None => run_scene(&a, &out, events, writer)?,
    }
    if let Some(path) = &a.events_out {
        export_events(&out, path)?;
    }
    Ok(())
}

/// Converts the sequence's `events/events.raw` to `path` (verified by reading it back).
fn export_events(sequence: &Path, path: &Path) -> Result<()> {
    let reader = SequenceReader::open(sequence)?;
    let options = ConvertOptions {
        verify: true,
        ..ConvertOptions::default()
    };
    let report = convert(&reader.events_path(), path, &options, None)
        .with_context(|| format!("--events-out {}", path.display()))?;
    outln!(
        "  events also in {} ({}, {} events, {} triggers, digests verified)",
        path.display(),
        report.to,
        report.events,
        report.triggers
    );
    Ok(())
}

/// The event sensor of `--event-geometry` and friends over a `frame` = (width, height) image.
fn event_sensor(a: &SimulateArgs, frame: (usize, usize)) -> Result<Option<EventSensorGrid>> {
    let g = match (a.event_geometry, &a.event_homography) {
        (None, None) => return Ok(None),
        (None, Some(_)) => anyhow::bail!("--event-homography needs --event-geometry WxH"),
        (Some(g), Some(h)) => {
            let m: [f64; 9] = h.as_slice().try_into().map_err(|_| {
                anyhow::anyhow!(
                    "--event-homography has {} numbers: expected 9 (row-major 3×3)",
                    h.len()
                )
            })?;
            return Ok(Some(EventSensorGrid::from_row_major(g, m)));
        }
        (Some(g), None) => g,
    };
    let shift = match a.event_shift.as_slice() {
        [x, y] => (*x, *y),
        other => anyhow::bail!("--event-shift {other:?}: expected DX,DY"),
    };
    Ok(Some(EventSensorGrid::centred(
        g,
        frame,
        a.event_scale,
        a.event_rotation_deg.to_radians(),
        shift,
    )))
}

/// A frame-timing error named by the flag that set the field.
fn flag_error(e: FrameTimingError) -> anyhow::Error {
    let flag = match e.field {
        "readout_us" => "--readout-us",
        "exposure_us" => "--exposure-us",
        "frame_rate_hz" => "--fps",
        "t_ref" => "--t-ref",
        other => other,
    };
    anyhow::anyhow!("{flag} {}: {}", e.value, e.reason)
}

fn progress_bar(len: usize, unit: &str) -> ProgressBar {
    let bar = ProgressBar::new(len as u64);
    bar.set_style(
        ProgressStyle::with_template(&format!(
            "simulating [{{bar:40}}] {{pos}}/{{len}} {unit}, eta {{eta}}"
        ))
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    bar
}

fn run_scene(
    a: &SimulateArgs,
    out: &Path,
    events: EventSimConfig,
    writer: WriterOptions,
) -> Result<()> {
    let scene_name = a.scene.clone().unwrap_or_else(|| "demo".into());
    let build = BuildOptions {
        width: a.width,
        height: a.height,
        seed: Some(a.seed),
        ..BuildOptions::default()
    };
    let scene = builtin::scene_or_file(&scene_name, &build)?;
    let frames = a.count.unwrap_or(4);
    let settings = SceneSimSettings {
        frames,
        frame_rate_hz: a.fps,
        start_us: a.start_us.unwrap_or(100_000),
        readout_us: a.readout_us,
        blurry_exposure_us: a.exposure_us,
        t_refs: a.t_ref.clone(),
        events,
        adaptive: AdaptiveConfig {
            max_log_step: a.max_log_step,
            ..AdaptiveConfig::default()
        },
        event_sensor: event_sensor(a, (scene.width, scene.height))?,
        scene_name,
        strobe: a.strobe_channel.map(|channel| FrameStrobe {
            channel,
            exposure_us: a.strobe_exposure_us.unwrap_or(a.exposure_us),
            offset_us: a.frame_clock_offset_us,
            drift_ppm: a.frame_clock_drift_ppm,
        }),
        writer,
    };
    let bar = progress_bar(frames, "frames");
    let report = simulate_scene(&scene, &settings, out, |done, _| {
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
        let m = g.event_to_frame.to_row_major();
        outln!(
            "  event → frame homography: [{:.6} {:.6} {:.4}; {:.6} {:.6} {:.4}; {:.3e} {:.3e} {:.4}]",
            m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7], m[8]
        );
    }
    outln!(
        "{}: {} frames {}×{} {}",
        out.display(),
        report.frames,
        scene.width,
        scene.height,
        written(a, report.events, &report.manifest, report.elapsed)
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

/// What a simulation wrote besides its RS frames, for its summary line: the images per frame,
/// the events and their sensor, the time it took.
fn written(
    a: &SimulateArgs,
    events: impl std::fmt::Display,
    manifest: &evshutter_rig::sequence::Manifest,
    elapsed: std::time::Duration,
) -> String {
    format!(
        "(sharp RS, blurry RS {} µs, GS at {} t_ref), {} events on {}×{}, in {:.1} s",
        a.exposure_us,
        a.t_ref.len(),
        events,
        manifest.event_sensor.width,
        manifest.event_sensor.height,
        elapsed.as_secs_f64()
    )
}

fn run_frames(
    a: &SimulateArgs,
    dir: &Path,
    out: &Path,
    events: EventSimConfig,
    writer: WriterOptions,
) -> Result<()> {
    let folder = FolderOptions {
        timestamps: a.timestamps.clone(),
        unit: a.time_unit,
        transfer: a.transfer,
    };
    let seq = GsSequence::load_folder(dir, &folder)?;
    let h = seq.height() as u32;
    let first = match a.start_us {
        None => None,
        Some(t0) => Some((
            t0,
            a.count
                .context("--start-us with --frames needs --count (how many RS frames)")?,
        )),
    };
    let rs_frames = periodic_rs_frames(a.fps, first).map_err(flag_error)?;
    let t_refs = a.t_ref.iter().map(|r| r.as_ref_time(h)).collect();
    let timestamps = folder.timestamps_file(dir);
    let settings = FramesSimSettings {
        rs: RsSimSettings {
            readout_us: a.readout_us,
            exposure_us: a.exposure_us,
            interpolation: a.interpolation,
            frames: rs_frames,
            t_refs,
            flow: if a.fast_flow {
                FlowParams::fast()
            } else {
                FlowParams::default()
            },
        },
        max_frames: a.count,
        frame_rate_hz: Some(a.fps),
        events,
        event_sensor: event_sensor(a, (seq.width(), seq.height()))?,
        source_folder: dir.display().to_string(),
        source_timestamps: timestamps.display().to_string(),
        writer,
    };
    let bar = progress_bar(seq.len() - 1, "frame pairs");
    let report = simulate_frames(&seq, &settings, out, |done, _| {
        bar.set_position(done as u64)
    });
    bar.finish_and_clear();
    let report = report?;
    let stats = &report.stats;
    outln!(
        "{}: {} RS frames {}×{} from {} GS frames {}",
        out.display(),
        report.frames,
        seq.width(),
        seq.height(),
        seq.len(),
        written(a, report.events, &report.manifest, report.elapsed)
    );
    outln!(
        "  interpolation {}: {} pairs, mean N {:.2}, {} interpolated frames ({} pairs hit the step cap); flow {:.1} s, synthesis {:.1} s; event simulator {:.1} s over {} latent frames",
        a.interpolation,
        stats.pairs.len(),
        stats.mean_steps(),
        stats.interpolated_frames,
        stats.capped_pairs(),
        stats.flow_seconds,
        stats.synthesis_seconds,
        report.event_time.as_secs_f64(),
        report.latent_frames
    );
    Ok(())
}
