//! Helpers shared by the integration tests.
#![allow(dead_code)]
use std::path::Path;

mod rig;
pub use rig::*;

use evshutter::acquire::devices::DeviceSpec;
use evshutter::acquire::recorder::{record, RecordConfig, RecordReport, Recording};
use evshutter::rig::device::{EventCamera, FrameCamera};
use evshutter::rig::events::{EventBuffer, TriggerEvent};
use evshutter::rig::sequence::SequenceReader;

/// Runs the `evshutter` binary with `args`, fails the test (showing stdout and stderr) unless it
/// succeeds, and returns its stdout.
pub fn run_evshutter(args: &[&str]) -> String {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_evshutter"))
        .args(args)
        .output()
        .expect("running the evshutter binary");
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "evshutter {args:?} failed:\n{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    text
}

/// Runs the `evshutter` binary with `args`, fails the test (showing stdout) if it succeeds, and
/// returns its stderr.
pub fn run_evshutter_failing(args: &[&str]) -> String {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_evshutter"))
        .args(args)
        .output()
        .expect("running the evshutter binary");
    assert!(
        !out.status.success(),
        "evshutter {args:?} succeeded where it should fail:\n{}",
        String::from_utf8_lossy(&out.stdout)
    );
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// `simulate` arguments for a small calib-board sequence with strobe edges on trigger channel
/// 0: `count` frames `width` pixels wide, written to `out`. Callers may append more flags.
pub fn calib_board_args<'a>(count: &'a str, width: &'a str, out: &'a str) -> Vec<&'a str> {
    vec![
        "simulate",
        "--scene",
        "calib-board",
        "--strobe-channel",
        "0",
        "--count",
        count,
        "--width",
        width,
        "-o",
        out,
    ]
}

/// Do no harm: the most a method may lose against the RS image (`none`) on one frame, dB.
pub const HARM_DB: f64 = 0.5;

/// Methods the do-no-harm rule binds: all but `none` itself and the `linear` baseline (the
/// paper's constant-velocity strawman, kept to show what FnF is worth).
pub fn bound_by_do_no_harm(method: evshutter::correct::Method) -> bool {
    use evshutter::correct::Method;
    !matches!(method, Method::Linear | Method::None)
}

/// Frames (and t_refs) where a bound method is worse than `none` on the same input by more
/// than [`HARM_DB`], described.
pub fn harmful_frames(rows: &[evshutter::bench::evaluate::EvalRow]) -> Vec<String> {
    let none = |r: &evshutter::bench::evaluate::EvalRow| {
        rows.iter()
            .find(|n| {
                n.case.method == evshutter::correct::Method::None
                    && n.case.input == r.case.input
                    && n.frame == r.frame
                    && n.t_ref_us == r.t_ref_us
            })
            .expect("none is evaluated on every input")
            .scores
            .psnr_db
    };
    rows.iter()
        .filter(|r| bound_by_do_no_harm(r.case.method))
        .filter_map(|r| {
            let gain = r.scores.psnr_db - none(r);
            (gain < -HARM_DB).then(|| {
                format!(
                    "frame {} t_ref {} µs {}: {gain:+.2} dB",
                    r.frame,
                    r.t_ref_us,
                    r.case.label()
                )
            })
        })
        .collect()
}

/// A rig description of mock devices (Mono8 frames, strobe on Line2 wired to trigger-in 0)
/// for `capture --mock` and the library's `capture` in tests.
pub const MOCK_RIG: &str = r#"
[rig]
name = "bench"
description = "mock beamsplitter rig"

[event_camera]
device = "mock"

[frame_camera]
backend = "mock"
pixel_format = "Mono8"
exposure_us = 5000
frame_rate_hz = 30

[trigger]
strobe_line = "Line2"
event_channel = 0

[output]
fsync = false
"#;

/// A recording of the devices a [`DeviceSpec`] opens.
pub type SpecRecording = Recording<Box<dyn EventCamera>, Box<dyn FrameCamera>>;

/// Opens the devices `spec` names and records them into `out` with `config`.
pub fn record_spec(spec: DeviceSpec, out: &Path, config: &RecordConfig) -> SpecRecording {
    let devices = spec.open().unwrap();
    let manifest = devices.manifest();
    record(devices.events, devices.frames, &manifest, out, config).unwrap()
}

/// Checks what every recording must satisfy, faults or not: the sequence opens, it holds
/// exactly what the report says was written (nothing acknowledged is lost), and its
/// `losses.csv` is the report's loss list.
pub fn check_acknowledged(out: &Path, report: &RecordReport) -> (EventBuffer, Vec<TriggerEvent>) {
    let r = SequenceReader::open(out).unwrap();
    assert_eq!(r.recovery().complete, report.complete);
    let (events, triggers) = r.event_reader().unwrap().read_all().unwrap();
    assert_eq!(
        events.len() as u64,
        report.written.events,
        "acknowledged events"
    );
    assert_eq!(triggers.len() as u64, report.written.triggers);
    assert_eq!(
        r.triggers(),
        &triggers[..],
        "triggers.csv = events.raw edges"
    );
    assert_eq!(
        r.frames().len() as u64,
        report.written.frames,
        "acknowledged frames"
    );
    for i in 0..r.frames().len() {
        r.read_frame(i).unwrap();
    }
    let stored: Vec<(String, String, u64)> = r
        .losses()
        .iter()
        .map(|l| (l.source.clone(), l.kind.clone(), l.count))
        .collect();
    let reported: Vec<(String, String, u64)> = report
        .losses
        .iter()
        .map(|l| (l.source.clone(), l.kind.clone(), l.count))
        .collect();
    assert_eq!(stored, reported, "losses.csv = the report's losses");
    (events, triggers)
}

/// The report's lost count of `kind`, over all sources.
pub fn loss_total(report: &RecordReport, kind: &str) -> u64 {
    report
        .losses
        .iter()
        .filter(|l| l.kind == kind)
        .map(|l| l.count)
        .sum()
}

/// Limits `resource` (a `libc::RLIMIT_*`) of the calling process to `bytes`, soft and hard: for
/// a child's `pre_exec` (it only calls `setrlimit`, so it is safe there).
pub fn set_rlimit(resource: libc::__rlimit_resource_t, bytes: u64) -> std::io::Result<()> {
    let lim = libc::rlimit {
        rlim_cur: bytes,
        rlim_max: bytes,
    };
    // SAFETY: `lim` is a valid rlimit that outlives the call.
    if unsafe { libc::setrlimit(resource, &lim) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    Ok(())
}

/// Simulates the `demo` scene into `<dir>/seq` without fsync: `frames` frames of
/// `width`×`height`, with `extra` flags appended. Returns the sequence's folder.
pub fn simulate_demo(
    dir: &Path,
    frames: &str,
    width: &str,
    height: &str,
    extra: &[&str],
) -> std::path::PathBuf {
    let seq = dir.join("seq");
    let mut args = vec![
        "simulate",
        "--scene",
        "demo",
        "-o",
        seq.to_str().unwrap(),
        "-n",
        frames,
        "--width",
        width,
        "--height",
        height,
        "--no-fsync",
    ];
    args.extend_from_slice(extra);
    run_evshutter(&args);
    seq
}

/// Copies the folder `from` (a sequence, say) with everything below it to `to`.
pub fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let dst = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &dst);
        } else {
            std::fs::copy(e.path(), dst).unwrap();
        }
    }
}

/// The bytes of a file, less the lines that hold the time of writing: `created`/`finished`
/// in the manifest and the `% date` line of the EVT 3.0 header (the only parts allowed to
/// differ between two runs).
pub fn without_dates(path: &Path) -> Vec<u8> {
    let bytes = std::fs::read(path).unwrap();
    let mut out = Vec::with_capacity(bytes.len());
    let mut rest = &bytes[..];
    let is_raw = path.extension().is_some_and(|e| e == "raw");
    while !rest.is_empty() {
        let end = rest
            .iter()
            .position(|&b| b == b'\n')
            .map_or(rest.len(), |i| i + 1);
        let line = &rest[..end];
        rest = &rest[end..];
        if is_raw && !line.starts_with(b"%") {
            // Past the header: the binary stream, compared whole.
            out.extend_from_slice(line);
            out.extend_from_slice(rest);
            break;
        }
        let text = String::from_utf8_lossy(line);
        let dated = if is_raw {
            text.starts_with("% date ")
        } else {
            path.file_name().is_some_and(|n| n == "sequence.toml")
                && (text.starts_with("created ") || text.starts_with("finished "))
        };
        if !dated {
            out.extend_from_slice(line);
        }
    }
    out
}
