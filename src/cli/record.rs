//! `evshutter record`: record devices into a sequence. Device selection is one group of flags
//! (`--mock`, `--mock-stream`, `--event-camera`), mapped to a library `DeviceSpec`; the EVK4's
//! settings (biases, trigger-in, ERC, ROI, clock) map to the driver's `CameraOptions`.
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context as _, Result};
use clap::Args;
use evshutter::acquire::devices::{pacing_for_speed, DeviceSpec};
use evshutter::acquire::recorder::{record, RecordConfig};
use evshutter::mock::prophesee::EmulatedPacing;
use evshutter::mock::{EventFaults, Pacing, ReplayOptions};
use evshutter::rig::prophesee::biases::parse_bias_file;
use evshutter::rig::prophesee::{CameraOptions, ClockMode, Roi};
use evshutter::rig::sequence::{Durability, WriterOptions};
use evshutter::rig::Geometry;

#[derive(Args)]
#[command(group(clap::ArgGroup::new("devices").required(true).args(["mock", "mock_stream", "event_camera"])))]
pub struct RecordArgs {
    /// The event camera: `usb` (the only Prophesee camera connected), `usb:SERIAL`, or
    /// `emulated:FILE` (the EVK4 driver on an emulated camera streaming the EVT 3.0 FILE; a
    /// `NAME.chunks.txt` beside `NAME.evt3` gives its packet sizes and times).
    #[arg(long, value_name = "usb[:SERIAL]|emulated:FILE")]
    event_camera: Option<String>,
    /// Bias offset from the factory value, NAME=OFFSET (repeatable; fo, hpf, diff_on, diff,
    /// diff_off, refr).
    #[arg(long = "bias", value_name = "NAME=OFFSET")]
    biases: Vec<String>,
    /// Bias offsets from a Metavision `.bias` file (`value % name` lines); --bias overrides.
    #[arg(long, value_name = "FILE.bias")]
    bias_file: Option<PathBuf>,
    /// Trigger-in channels to enable (IMX636: 0 = main, the GS strobe input), or `none`
    /// [default: 0].
    #[arg(long, value_name = "CHANNEL|none")]
    trigger_in: Vec<String>,
    /// Event-rate controller limit, CD events per second (e.g. 20e6) [default: off].
    #[arg(long, value_name = "EV/S")]
    erc_rate: Option<f64>,
    /// Region of interest X0,Y0,X1,Y1 (inclusive pixel bounds) [default: the whole sensor].
    #[arg(long, value_name = "X0,Y0,X1,Y1")]
    roi: Option<Roi>,
    /// Time-base clock: internal, master (drives Sync Out) or slave (follows Sync In).
    #[arg(long, value_name = "MODE", default_value = "internal")]
    clock: ClockMode,
    /// Byte rate of an `emulated:` camera, MB/s [default: its recorded packet times scaled by
    /// --speed; as fast as possible with --fast].
    #[arg(long, value_name = "MB/S")]
    emulated_rate: Option<f64>,
    /// Replay this sequence through the mock event and frame cameras.
    #[arg(long, value_name = "SEQ")]
    mock: Option<PathBuf>,
    /// Replay this raw EVT 3.0 stream through the mock event camera, cut at the USB packet
    /// boundaries of --chunks.
    #[arg(long, value_name = "FILE.evt3", requires = "chunks")]
    mock_stream: Option<PathBuf>,
    /// The packet list of --mock-stream: one `host_time_ns byte_count` line per packet.
    #[arg(long, value_name = "FILE.chunks.txt", requires = "mock_stream")]
    chunks: Option<PathBuf>,
    /// Sensor size of a headerless --mock-stream, WIDTHxHEIGHT.
    #[arg(long)]
    geometry: Option<Geometry>,
    /// The new sequence folder (must not exist or be empty).
    #[arg(short, long, value_name = "OUT")]
    out: PathBuf,
    /// Stop after this many seconds of event time from the first event (default: until the
    /// devices end).
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// Replay speed of mock devices: 1 = real time (paced by the recorded timestamps), 2 = twice
    /// as fast, 0 = as fast as possible.
    #[arg(long, value_name = "X", default_value_t = 1.0)]
    speed: f64,
    /// As fast as possible (same as --speed 0).
    #[arg(long, conflicts_with = "speed")]
    fast: bool,
    /// Hand writes to the OS without fdatasync (survives a killed process, not a power cut).
    #[arg(long)]
    no_fsync: bool,
    /// Store the four SHA3 event digests in the manifest (CPU per event).
    #[arg(long)]
    digests: bool,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
}

pub fn run(args: RecordArgs) -> Result<()> {
    if args.event_camera.is_none() {
        let camera_only = [
            ("--bias", !args.biases.is_empty()),
            ("--bias-file", args.bias_file.is_some()),
            ("--trigger-in", !args.trigger_in.is_empty()),
            ("--erc-rate", args.erc_rate.is_some()),
            ("--roi", args.roi.is_some()),
            ("--clock", args.clock != ClockMode::Internal),
            ("--emulated-rate", args.emulated_rate.is_some()),
        ];
        if let Some((flag, _)) = camera_only.iter().find(|f| f.1) {
            bail!("{flag} sets up an --event-camera; the mock devices replay what was recorded");
        }
    }
    let pacing = pacing_for_speed(if args.fast { 0.0 } else { args.speed })?;
    let spec = match (&args.mock, &args.mock_stream, &args.chunks) {
        (Some(dir), _, _) => DeviceSpec::MockSequence {
            dir: dir.clone(),
            replay: ReplayOptions {
                pacing,
                ..ReplayOptions::default()
            },
        },
        (None, Some(stream), Some(chunks)) => DeviceSpec::MockStream {
            stream: stream.clone(),
            chunks: chunks.clone(),
            geometry: args.geometry,
            pacing,
            faults: EventFaults::none(),
        },
        _ => match &args.event_camera {
            Some(spec) => event_camera_spec(spec, &args, pacing)?,
            None => bail!(
                "choose the devices: --mock SEQ, --mock-stream FILE --chunks FILE, or --event-camera"
            ),
        },
    };
    let duration_us = match args.duration {
        None => None,
        Some(s) if s.is_finite() && s > 0.0 => Some((s * 1e6).round() as i64),
        Some(s) => anyhow::bail!("--duration {s}: must be a positive number of seconds"),
    };
    let devices = spec.open()?;
    let manifest = devices.manifest();
    let interrupt = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let flag = interrupt.clone();
    ctrlc::set_handler(move || flag.store(true, std::sync::atomic::Ordering::Relaxed))
        .context("installing the handler of SIGINT, SIGTERM and SIGHUP")?;
    let config = RecordConfig {
        interrupt: Some(interrupt),
        writer: WriterOptions {
            durability: if args.no_fsync {
                Durability::Flush
            } else {
                Durability::Fsync
            },
            digests: args.digests,
            ..WriterOptions::default()
        },
        duration_us,
        progress: true,
        ..RecordConfig::default()
    };
    let rec = record(
        devices.events,
        devices.frames,
        &manifest,
        &args.out,
        &config,
    )?;
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&rec.report.to_json())?);
    } else {
        out!("{}", rec.report.to_text());
    }
    if let Some(e) = &rec.report.error {
        anyhow::bail!(
            "the recording stopped early: {e} ({} is {}readable; losses.csv says what was lost)",
            args.out.display(),
            if rec.report.complete {
                "complete and "
            } else {
                "incomplete but "
            }
        );
    }
    Ok(())
}

/// The `--event-camera` device and its settings.
fn event_camera_spec(spec: &str, args: &RecordArgs, pacing: Pacing) -> Result<DeviceSpec> {
    let options = camera_options(args)?;
    let mut device = DeviceSpec::event_camera(spec, options, EmulatedPacing::Unlimited)?;
    match &mut device {
        DeviceSpec::EmulatedCamera { config, .. } => {
            config.pacing = match (args.emulated_rate, pacing) {
                (Some(r), _) if r.is_finite() && r > 0.0 => EmulatedPacing::BytesPerSecond(r * 1e6),
                (Some(r), _) => bail!("--emulated-rate {r}: must be a positive number of MB/s"),
                (None, Pacing::AsFastAsPossible) => EmulatedPacing::Unlimited,
                (None, Pacing::RealTime { speed }) => EmulatedPacing::Recorded { speed },
            };
        }
        _ if args.emulated_rate.is_some() => {
            bail!("--emulated-rate is for an emulated: camera, not {spec}")
        }
        _ => {}
    }
    Ok(device)
}

fn camera_options(args: &RecordArgs) -> Result<CameraOptions> {
    let mut options = CameraOptions {
        clock: args.clock,
        roi: args.roi,
        ..CameraOptions::default()
    };
    let mut biases: BTreeMap<String, i32> = match &args.bias_file {
        Some(path) => read_bias_file(path)?,
        None => BTreeMap::new(),
    };
    for b in &args.biases {
        let (name, value) = b
            .split_once('=')
            .with_context(|| format!("--bias {b}: expected NAME=OFFSET, e.g. diff_on=10"))?;
        let v: i32 = value
            .trim()
            .parse()
            .with_context(|| format!("--bias {b}: offset `{value}` is not an integer"))?;
        biases.insert(name.trim().to_string(), v);
    }
    options.settings.biases = biases;
    if !args.trigger_in.is_empty() {
        options.trigger_in = Vec::new();
        for t in &args.trigger_in {
            if t == "none" {
                continue;
            }
            options.trigger_in.push(t.parse().with_context(|| {
                format!("--trigger-in {t}: expected a channel number or `none`")
            })?);
        }
    }
    options.settings.event_rate_limit = match args.erc_rate {
        None => None,
        Some(r) if r.is_finite() && r >= 1.0 => Some(r.round() as u64),
        Some(r) => bail!("--erc-rate {r}: must be a positive number of events per second"),
    };
    Ok(options)
}

fn read_bias_file(path: &Path) -> Result<BTreeMap<String, i32>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    parse_bias_file(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
}
