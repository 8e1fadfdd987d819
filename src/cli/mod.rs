//! Argument parsing (clap) and dispatch; each command lives in its own file and calls library
//! functions, so tests exercise the library directly.

/// `print!` that returns an error instead of panicking when stdout is closed (`| head`).
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        write!(std::io::stdout().lock(), $($arg)*)?
    }};
}

/// `println!` counterpart of [`out!`].
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout().lock(), $($arg)*)?
    }};
}
mod bench;
mod bench_correct;
mod bench_decode;
mod bench_driver;
mod bench_events;
mod bench_flow;
mod bench_net;
mod bench_preview;
mod bench_record;
mod bench_render;
mod calibrate;
mod calibrate_camera;
mod capture;
mod convert;
mod correct;
mod demo;
mod devices;
mod doctor;
mod eval;
mod eval_net;
mod guard;
mod info;
mod inspect;
mod preview;
mod record;
mod render;
mod replay;
mod simulate;
mod train;

use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};
use evshutter::rig::formats::file::OpenOptions;
use evshutter::rig::formats::{EventFormat, TimePolicy};
use evshutter::rig::Geometry;
use indicatif::{ProgressBar, ProgressStyle};

#[derive(Parser)]
#[command(
    name = "evshutter",
    version,
    about = "Event-assisted rolling-shutter correction and rig tooling"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Show what an event file holds: format, geometry, counts, time range, triggers, digests.
    Inspect(inspect::InspectArgs),
    /// Convert an event file to another format, losslessly (digests are checked).
    Convert(convert::ConvertArgs),
    /// Run time against error of every correction method and its settings (C, tile size,
    /// skipping) on simulated benchmark scenes with clean and noisy events: a table and a plot.
    Bench(bench::BenchArgs),
    /// Measure decode throughput (Mev/s on one core) on files and a dense synthetic stream.
    BenchDecode(bench_decode::BenchDecodeArgs),
    /// Run the main pipeline on built-in synthetic data (no files or hardware needed).
    Demo(demo::DemoArgs),
    /// Record devices (mock replays, an EVK4 over USB or emulated) into a sequence, with trigger
    /// sync at the end.
    Record(record::RecordArgs),
    /// Play a sequence back through the mock devices; print counts, digests and trigger stats.
    Replay(replay::ReplayArgs),
    /// Show what a sequence holds: manifest, recovery, counts, frames, triggers, losses.
    Info(info::InfoArgs),
    /// Benchmark recording to disk (vs. dd) and window reads from a long recording.
    BenchRecord(bench_record::BenchRecordArgs),
    /// Correct RS images to GS images at t_ref with their events (a sequence or one image).
    Correct(correct::CorrectArgs),
    /// Score every correction method against a simulated sequence's ground truth.
    Eval(eval::EvalArgs),
    /// Simulate an RS-ERGB sequence (sharp and blurry RS, GS ground truth, events) from a scene.
    Simulate(simulate::SimulateArgs),
    /// Calibrate a sequence: event→frame homography from a chessboard, clock offset and drift.
    Calibrate(calibrate::CalibrateArgs),
    /// Calibrate a frame camera (intrinsics, lens distortion) from a folder of chessboard
    /// photos; writes camera.toml, which `calibrate SEQ --camera` takes.
    CalibrateCamera(calibrate_camera::CalibrateCameraArgs),
    /// Check a rig before the first recording: USB permissions, cameras, Aravis, the strobe
    /// wire (live) and the clock drift; each check passes or says what to do.
    Doctor(doctor::DoctorArgs),
    /// Benchmark dense optical flow (the RS simulator's cost per frame pair).
    BenchFlow(bench_flow::BenchFlowArgs),
    /// Time each RS correction method on synthetic frames (dense, and mostly static with and
    /// without skipping).
    BenchCorrect(bench_correct::BenchCorrectArgs),
    /// Benchmark the simulator's renderer: frames/s of GS, RS, blurry RS and luminance renders.
    BenchRender(bench_render::BenchRenderArgs),
    /// Render one simulator image (GS, sharp or blurry RS) of a scene to a PNG.
    Render(render::RenderArgs),
    /// Benchmark the event simulator (Mev/s) on a procedural moving texture.
    BenchEvents(bench_events::BenchEventsArgs),
    /// List the Prophesee cameras connected over USB.
    Devices(devices::DevicesArgs),
    /// Benchmark the EVK4 driver path: emulated camera → transfer ring → decoder (no disk).
    BenchDriver(bench_driver::BenchDriverArgs),
    /// Capture a synchronised sequence from a rig description (or mock devices with --mock).
    Capture(capture::CaptureArgs),
    /// Train the EvShutter network on simulator scenes made on the fly (checkpoints, --resume).
    Train(train::TrainArgs),
    /// Time the network's inference per frame (event tensor, forward pass), memory and FLOPs.
    BenchNet(bench_net::BenchNetArgs),
    /// Score the network against the model-free methods on held-out validation scenes.
    EvalNet(eval_net::EvalNetArgs),
    /// A live page of a replay or a rig: RS frame, its correction and the events side by side,
    /// counters; --record records at the same time.
    Preview(preview::PreviewArgs),
    /// The preview pipeline's sustained frame rate and latency per method.
    BenchPreview(bench_preview::BenchPreviewArgs),
}

/// How to read an input whose header does not say everything.
#[derive(Args, Clone, Debug)]
pub struct InputArgs {
    /// Input format for headerless streams or to override detection: evt2, evt21, evt21-legacy, evt3, dat, csv, hdf5.
    #[arg(long)]
    format: Option<EventFormat>,
    /// Sensor geometry WIDTHxHEIGHT for files that do not carry it.
    #[arg(long)]
    geometry: Option<Geometry>,
    /// Report the sensor's times as they are, even when they step backwards (default: hold the
    /// time at its running maximum and count each step).
    #[arg(long)]
    raw_time: bool,
}

impl InputArgs {
    fn open_options(&self) -> OpenOptions {
        OpenOptions {
            format: self.format,
            geometry: self.geometry,
            time_policy: if self.raw_time {
                TimePolicy::Raw
            } else {
                TimePolicy::Monotonic
            },
        }
    }
}

/// A byte-progress bar on stderr; indicatif hides it when stderr is not a terminal.
fn byte_progress(path: &std::path::Path) -> ProgressBar {
    let bar = ProgressBar::new(0);
    bar.set_style(
        ProgressStyle::with_template(
            "{msg} [{bar:40}] {bytes}/{total_bytes} {bytes_per_sec} eta {eta}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    bar.set_message(
        path.file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default(),
    );
    bar
}

pub fn run() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .with_writer(std::io::stderr)
        .with_target(false)
        .init();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Inspect(args) => inspect::run(args),
        Command::Convert(args) => convert::run(args),
        Command::Bench(args) => bench::run(args),
        Command::BenchDecode(args) => bench_decode::run(args),
        Command::Demo(args) => demo::run(args),
        Command::Record(args) => record::run(args),
        Command::Replay(args) => replay::run(args),
        Command::Info(args) => info::run(args),
        Command::BenchRecord(args) => bench_record::run(args),
        Command::Calibrate(args) => calibrate::run(args),
        Command::CalibrateCamera(args) => calibrate_camera::run(args),
        Command::Doctor(args) => doctor::run(args),
        Command::Simulate(args) => simulate::run(args),
        Command::Correct(args) => correct::run(args),
        Command::Eval(args) => eval::run(args),
        Command::BenchFlow(args) => bench_flow::run(args),
        Command::BenchCorrect(args) => bench_correct::run(args),
        Command::BenchRender(args) => bench_render::run(args),
        Command::Render(args) => render::run(args),
        Command::BenchEvents(args) => bench_events::run(args),
        Command::Devices(args) => devices::run(args),
        Command::BenchDriver(args) => bench_driver::run(args),
        Command::Capture(args) => capture::run(args),
        Command::Train(args) => train::run(args),
        Command::BenchNet(args) => bench_net::run(args),
        Command::EvalNet(args) => eval_net::run(args),
        Command::Preview(args) => preview::run(args),
        Command::BenchPreview(args) => bench_preview::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        // The reader of our output went away (`evshutter inspect … | head`): not an error,
        // also when a library error carries it as a cause (the demo's progress callback).
        Err(err)
            if err.chain().any(|e| {
                e.downcast_ref::<std::io::Error>()
                    .is_some_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe)
            }) =>
        {
            ExitCode::SUCCESS
        }
        Err(err) => {
            eprintln!("error: {err:#}");
            ExitCode::FAILURE
        }
    }
}
