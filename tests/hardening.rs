//! Issue 17: each problem a new user's corruption campaign found, reproduced on the sequence
//! `evshutter simulate --scene calib-board --strobe-channel 0 --count 4 --width 320` makes, and
//! the behaviour the fix gives: a clear error naming what is wrong, or a correct result.
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use evshutter::rig::events::EventBuffer;
use evshutter::rig::rng::SplitMix64;
use evshutter::rig::sequence::SequenceReader;

use crate::common;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_evshutter"))
}

/// Runs `evshutter args`, killing it after 120 s (a hang fails the test instead of stalling it).
fn run(args: &[&str]) -> Output {
    let mut child = bin()
        .args(args)
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("running evshutter");
    let started = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if started.elapsed() > Duration::from_secs(120) {
            let _ = child.kill();
            let o = child.wait_with_output().unwrap();
            panic!(
                "evshutter {args:?} hung (killed after 120 s):\n{}",
                text(&o)
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// Runs and expects failure with a message containing every one of `needles`, and no panic.
fn fails(args: &[&str], needles: &[&str]) -> String {
    let o = run(args);
    let t = text(&o);
    assert!(!o.status.success(), "evshutter {args:?} succeeded:\n{t}");
    assert!(!t.contains("panicked"), "evshutter {args:?} panicked:\n{t}");
    for n in needles {
        assert!(t.contains(n), "evshutter {args:?}: no {n:?} in:\n{t}");
    }
    t
}

fn succeeds(args: &[&str]) -> String {
    let o = run(args);
    let t = text(&o);
    assert!(o.status.success(), "evshutter {args:?} failed:\n{t}");
    t
}

/// The sequence, simulated once per test binary.
fn sequence() -> &'static Path {
    static SEQ: OnceLock<PathBuf> = OnceLock::new();
    SEQ.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap().keep();
        let seq = dir.join("seq");
        let s = seq.to_str().unwrap();
        let mut args = common::calib_board_args("4", "320", s);
        args.push("--no-fsync");
        succeeds(&args);
        seq
    })
}

/// A copy of the sequence to damage.
fn copy() -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let to = dir.path().join("seq");
    common::copy_dir(sequence(), &to);
    (dir, to)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `correct` in its single-image form on frame `rs` of the test sequence with its `events`.
fn correct_single_image<'a>(rs: &'a Path, events: &'a Path, out: &'a Path) -> [&'a str; 15] {
    [
        "correct",
        "--rs",
        s(rs),
        "--events",
        s(events),
        "--row0-us",
        "133333",
        "--readout-us",
        "20000",
        "--transfer",
        "linear",
        "--contrast",
        "0.2",
        "-o",
        s(out),
    ]
}

/// Byte offset of a TIME_HIGH word near the middle of the EVT 3.0 stream.
fn time_high_near_middle(raw: &[u8]) -> usize {
    let header = raw.windows(6).position(|w| w == b"% end\n").unwrap() + 6;
    let mut i = header + (raw.len() - header) / 4 * 2;
    while u16::from_le_bytes([raw[i], raw[i + 1]]) >> 12 != 0x8 {
        i += 2;
    }
    i
}

fn set_manifest_key(seq: &Path, key: &str, value: &str) {
    let p = seq.join("sequence.toml");
    let t = std::fs::read_to_string(&p).unwrap();
    let out: Vec<String> = t
        .lines()
        .map(|l| {
            if l.starts_with(&format!("{key} = ")) {
                format!("{key} = {value}")
            } else {
                l.to_string()
            }
        })
        .collect();
    std::fs::write(&p, out.join("\n") + "\n").unwrap();
}

#[test]
fn video_counts_are_checked_up_front_and_images_are_written_as_made() {
    let seq = s(sequence());
    let out = tempfile::tempdir().unwrap();
    let o = s(out.path());
    // Issue 17 (2): `--video 100000` had no bound and kept every image in memory.
    fails(
        &["correct", seq, "--video", "100000", "-o", o],
        &["--video 100000", "10000"],
    );
    // Smaller: `--video 0` was silently no video.
    fails(&["correct", seq, "--video", "0", "-o", o], &["--video 0"]);
    // `demo --frames 0` is refused naming the flag, before anything is written.
    fails(&["demo", "--frames", "0", "-o", o], &["--frames 0"]);
    let t = succeeds(&["correct", seq, "--video", "3", "-o", o]);
    for id in 0..4 {
        for k in 0..3 {
            let p = out.path().join(format!("{id:06}_{k:03}.png"));
            assert!(p.is_file(), "{} missing:\n{t}", p.display());
        }
    }
    assert_eq!(std::fs::read_dir(out.path()).unwrap().count(), 12);
}

#[test]
fn a_corrupt_time_word_in_a_complete_sequence_is_an_error() {
    // Issue 17 (3): TIME_HIGH set to 0x8FFF left `info` saying "complete", `replay` reporting
    // 16.9 s instead of 0.128 s, and `correct` exiting 0 with a fraction of a frame's events.
    let (_keep, seq) = copy();
    let raw_path = seq.join("events.raw");
    let mut raw = std::fs::read(&raw_path).unwrap();
    let i = time_high_near_middle(&raw);
    raw[i..i + 2].copy_from_slice(&0x8FFFu16.to_le_bytes());
    std::fs::write(&raw_path, &raw).unwrap();
    let out = tempfile::tempdir().unwrap();
    fails(
        &["info", s(&seq), "--verify"],
        &["CRC-32", "verification failed"],
    );
    fails(
        &["replay", s(&seq), "--speed", "0"],
        &["CRC-32", "--salvage"],
    );
    fails(
        &["correct", s(&seq), "-o", s(out.path())],
        &["CRC-32", "--salvage"],
    );
    assert_eq!(std::fs::read_dir(out.path()).unwrap().count(), 0);
    // Without the sums (an older sequence) the decoded times give it away.
    std::fs::remove_file(seq.join("events.sums")).unwrap();
    fails(
        &["info", s(&seq), "--verify"],
        &["outside the recorded time range 96000 ..= 224000"],
    );
    fails(
        &["replay", s(&seq), "--speed", "0"],
        &["outside the recorded range"],
    );
}

#[test]
fn random_byte_flips_are_an_error_not_an_empty_correction() {
    // Issue 17 (3): after 200 random byte flips `correct` exited 0 having corrected nothing.
    let (_keep, seq) = copy();
    let raw_path = seq.join("events.raw");
    let mut raw = std::fs::read(&raw_path).unwrap();
    let mut rng = SplitMix64::new(17);
    for _ in 0..200 {
        let x = rng.next_u64();
        let at = 2000 + (x % (raw.len() as u64 - 2000)) as usize;
        raw[at] ^= 1 << (x >> 60 & 7);
    }
    std::fs::write(&raw_path, &raw).unwrap();
    let out = tempfile::tempdir().unwrap();
    fails(
        &["correct", s(&seq), "-o", s(out.path())],
        &["fail their CRC-32"],
    );
    fails(&["info", s(&seq), "--verify"], &["verification failed"]);
}

#[test]
fn manifest_counts_are_checked_against_the_files() {
    // Issue 17 (3): `info` printed `events = 999999999` as is.
    let (_keep, seq) = copy();
    set_manifest_key(&seq, "events", "999999999");
    let t = succeeds(&["info", s(&seq)]);
    assert!(t.contains("verified    no"), "{t}");
    fails(
        &["info", s(&seq), "--verify"],
        &["[status] events = 999999999, but the files hold 7"],
    );
    let (_keep2, seq2) = copy();
    set_manifest_key(&seq2, "events_raw_bytes", "12");
    fails(&["info", s(&seq2), "--verify"], &["events_raw_bytes = 12"]);
    // The untouched sequence verifies.
    let t = succeeds(&["info", s(sequence()), "--verify"]);
    assert!(t.contains("verified    ok: 26 blocks"), "{t}");
}

#[test]
fn a_missing_or_empty_frame_is_named_or_skipped_and_outputs_carry_frame_ids() {
    // Issue 17 (4): with frames/000000.png deleted `correct` exited 0 and OUT/000000_000.png
    // was really frame 1.
    for damage in ["delete", "empty", "garbage"] {
        let (_keep, seq) = copy();
        let frame = seq.join("frames/000000.png");
        match damage {
            "delete" => std::fs::remove_file(&frame).unwrap(),
            "empty" => std::fs::write(&frame, b"").unwrap(),
            _ => {
                // Same size, so only decoding can tell.
                let n = std::fs::metadata(&frame).unwrap().len() as usize;
                std::fs::write(&frame, vec![0x5Au8; n]).unwrap();
            }
        }
        let out = tempfile::tempdir().unwrap();
        let o = s(out.path());
        fails(
            &["correct", s(&seq), "-o", o],
            &["frame 0", "--skip-bad-frames"],
        );
        let t = succeeds(&["correct", s(&seq), "--skip-bad-frames", "-o", o]);
        assert!(!out.path().join("000000_000.png").exists(), "{damage}: {t}");
        for id in 1..4 {
            assert!(
                out.path().join(format!("{id:06}_000.png")).is_file(),
                "{damage}: {t}"
            );
        }
        let list = std::fs::read_to_string(out.path().join("skipped_frames.csv")).unwrap();
        assert!(
            list.lines()
                .nth(1)
                .unwrap()
                .starts_with("0,frames/000000.png,"),
            "{list}"
        );
        assert!(
            t.contains("3 frames corrected (3 images), 1 skipped"),
            "{damage}: {t}"
        );
    }
}

#[test]
fn a_header_only_frames_csv_is_an_error() {
    // Issue 17 (4): `correct` and `eval` exited 0 having done nothing.
    let (_keep, seq) = copy();
    let csv = seq.join("frames.csv");
    let header = std::fs::read_to_string(&csv).unwrap();
    std::fs::write(&csv, format!("{}\n", header.lines().next().unwrap())).unwrap();
    let out = tempfile::tempdir().unwrap();
    fails(&["correct", s(&seq), "-o", s(out.path())], &["frames.csv"]);
    fails(&["eval", s(&seq)], &["frames.csv"]);
}

#[test]
fn correct_never_writes_over_an_input_and_the_extension_picks_the_format() {
    // Issue 17 (5): `correct --rs IMG --events ev.raw … -o ev.raw` replaced ev.raw by a PNG.
    let (_keep, seq) = copy();
    let raw = seq.join("events.raw");
    let before = std::fs::read(&raw).unwrap();
    let rs = seq.join("frames/000001.png");
    let single = |out: &Path| -> Vec<String> {
        correct_single_image(&rs, &raw, out)
            .iter()
            .map(|x| x.to_string())
            .collect()
    };
    let args = single(&raw);
    let argv: Vec<&str> = args.iter().map(String::as_str).collect();
    fails(&argv, &["refusing to write over an input"]);
    assert_eq!(std::fs::read(&raw).unwrap(), before, "events.raw changed");
    // Smaller: `-o x.exr` / `-o x.jpg` wrote PNG bytes under that name.
    let out = tempfile::tempdir().unwrap();
    for (name, magic) in [
        ("x.png", &b"\x89PNG"[..]),
        ("x.exr", &[0x76, 0x2f, 0x31, 0x01][..]),
        ("x.jpg", &[0xff, 0xd8, 0xff][..]),
    ] {
        let p = out.path().join(name);
        let args = single(&p);
        let argv: Vec<&str> = args.iter().map(String::as_str).collect();
        succeeds(&argv);
        assert!(std::fs::read(&p).unwrap().starts_with(magic), "{name}");
    }
    let p = out.path().join("x.bmp");
    let args = single(&p);
    let argv: Vec<&str> = args.iter().map(String::as_str).collect();
    fails(&argv, &["\"bmp\"", ".exr"]);
    // Only the three images: no temporary file left behind.
    assert_eq!(std::fs::read_dir(out.path()).unwrap().count(), 3);
    // The sequence form refuses an output folder inside the sequence.
    fails(
        &["correct", s(&seq), "-o", s(&seq.join("corrected"))],
        &["inside the input sequence"],
    );
}

#[test]
fn an_events_only_sequence_says_it_has_no_frame_camera() {
    let (_keep, seq) = copy();
    let p = seq.join("sequence.toml");
    let t = std::fs::read_to_string(&p).unwrap();
    let mut out = String::new();
    let mut skipping = false;
    for l in t.lines() {
        if l.starts_with('[') {
            skipping = l.starts_with("[frame_sensor");
        }
        if !skipping {
            out.push_str(l);
            out.push('\n');
        }
    }
    std::fs::write(&p, out).unwrap();
    let dir = tempfile::tempdir().unwrap();
    fails(
        &["correct", s(&seq), "-o", s(dir.path())],
        &["this sequence has no frame camera"],
    );
}

#[test]
fn a_format_that_contradicts_the_header_is_refused() {
    // Smaller: `--format evt2` on an EVT3 file decoded garbage with warnings only.
    let raw = sequence().join("events.raw");
    fails(
        &["inspect", s(&raw), "--format", "evt2"],
        &[
            "the header names evt3 but evt2 was asked for",
            "drop --format",
        ],
    );
}

#[test]
fn simulate_refuses_timings_no_camera_makes() {
    // Smaller: a t_ref 27 s away made 9.2 M events for nothing; readout 0 and readouts longer
    // than the frame interval were accepted.
    let dir = tempfile::tempdir().unwrap();
    let x = dir.path().join("x");
    let o = s(&x);
    let base = [
        "simulate",
        "--scene",
        "calib-board",
        "--count",
        "1",
        "--width",
        "64",
        "-o",
        o,
    ];
    let with = |extra: &[&'static str]| -> Vec<&str> {
        base.iter().copied().chain(extra.iter().copied()).collect()
    };
    fails(
        &with(&["--t-ref", "27000000"]),
        &["--t-ref 27000000", "readout"],
    );
    fails(&with(&["--readout-us", "0"]), &["--readout-us 0"]);
    fails(&with(&["--readout-us", "40000"]), &["frame interval"]);
    assert!(!dir.path().join("x").exists());
}

#[test]
fn a_fifo_is_refused_at_once_not_read_twice() {
    // Smaller: a FIFO as input hung (opened twice: header probe, then stream).
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("ev.raw");
    let c = std::ffi::CString::new(s(&fifo)).unwrap();
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    let started = Instant::now();
    fails(&["inspect", s(&fifo)], &["not a regular file"]);
    assert!(started.elapsed() < Duration::from_secs(20));
}

/// Starts `record --mock SEQ` slowed down so that the test can signal it mid-recording.
fn start_recording(out: &Path) -> std::process::Child {
    bin()
        .args([
            "record",
            "--mock",
            s(sequence()),
            "--speed",
            "0.02",
            "--no-fsync",
            "-o",
            s(out),
        ])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap()
}

fn wait_for_index(out: &Path) {
    let started = Instant::now();
    while std::fs::metadata(out.join("events.idx")).map_or(0, |m| m.len()) < 16 + 3 * 40 {
        assert!(
            started.elapsed() < Duration::from_secs(60),
            "recording never started"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn sigterm_and_sighup_finish_a_recording_like_sigint_with_exact_counts() {
    // Smaller: SIGTERM left the recording INCOMPLETE; the manifest's events_raw_bytes was
    // 8–16 bytes short of the file.
    for signal in [libc::SIGTERM, libc::SIGHUP] {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("rec");
        let child = start_recording(&out);
        wait_for_index(&out);
        unsafe { libc::kill(child.id() as i32, signal) };
        let o = child.wait_with_output().unwrap();
        assert!(o.status.success(), "signal {signal}: {:?}", o.status);
        let r = SequenceReader::open(&out).unwrap();
        assert!(r.recovery().complete, "signal {signal}: {:?}", r.recovery());
        let st = &r.manifest().status;
        let len = std::fs::metadata(out.join("events.raw")).unwrap().len();
        assert_eq!(st.events_raw_bytes, Some(len), "signal {signal}");
        assert_eq!(st.index_entries, Some(r.index().len() as u64));
        // The recorder's own report printed the counts from before the final checkpoint.
        let report = String::from_utf8_lossy(&o.stdout);
        let line = format!(
            "events.raw  {len} bytes, {} index entries;",
            r.index().len()
        );
        assert!(
            report.contains(&line),
            "signal {signal}: no {line:?} in\n{report}"
        );
        succeeds(&["info", s(&out), "--verify"]);
    }
}

#[test]
fn kill_9_reads_back_up_to_the_last_checkpoint_and_verify_reports_the_rest() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("rec");
    let mut child = start_recording(&out);
    wait_for_index(&out);
    std::thread::sleep(Duration::from_millis(300));
    child.kill().unwrap();
    child.wait().unwrap();
    let t = succeeds(&["info", s(&out), "--verify"]);
    assert!(t.contains("not durable after the last checkpoint ("), "{t}");
    let r = SequenceReader::open(&out).unwrap();
    assert!(!r.recovery().complete);
    let until = r.recovery().durable_until_us.expect("a checkpoint");
    let source = SequenceReader::open(sequence()).unwrap();
    let (mut a, mut b) = (EventBuffer::new(), EventBuffer::new());
    r.read_window(0, until, &mut a, &mut Vec::new()).unwrap();
    source
        .read_window(0, until, &mut b, &mut Vec::new())
        .unwrap();
    assert!(!a.is_empty());
    assert_eq!(a.as_slice().t, b.as_slice().t);
    assert_eq!(a.as_slice().x, b.as_slice().x);
    assert_eq!(a.as_slice().on, b.as_slice().on);
    // The numbers it reports: bytes after the checkpoint = file length - its offset.
    let cp = r.index().iter().rev().find(|e| e.checkpoint).unwrap();
    let len = std::fs::metadata(out.join("events.raw")).unwrap().len();
    assert!(
        t.contains(&format!("byte {}): {} bytes", cp.offset, len - cp.offset)),
        "{t}"
    );
}

/// Runs `evshutter args` as on a disk that is full after `bytes` bytes of any one file
/// (`RLIMIT_FSIZE`, with SIGXFSZ ignored so that writes fail with EFBIG as on a full disk).
fn on_full_disk(args: &[&str], bytes: u64) -> Output {
    use std::os::unix::process::CommandExt;
    let mut cmd = bin();
    cmd.args(args);
    unsafe {
        cmd.pre_exec(move || {
            libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
            common::set_rlimit(libc::RLIMIT_FSIZE, bytes)
        });
    }
    cmd.output().unwrap()
}

#[test]
fn a_full_disk_leaves_no_partial_output_under_the_final_name() {
    // Smaller: on a full disk a partial output file was left behind under its final name.
    let raw = sequence().join("events.raw");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ev.evt2");
    let o = on_full_disk(&["convert", s(&raw), s(&out)], 1 << 20);
    assert!(!o.status.success(), "{}", text(&o));
    assert!(!out.exists(), "a partial {} was left", out.display());
    let png = dir.path().join("x.png");
    let rs = sequence().join("frames/000001.png");
    let o = on_full_disk(&correct_single_image(&rs, &raw, &png), 4096);
    assert!(!o.status.success(), "{}", text(&o));
    assert!(!png.exists());
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        0,
        "temporary files left"
    );
}

// Issue 16: the acquisition layer's errors are typed, and each names the file, the key and
// the value it is about, whichever of `record`, `capture` and `preview` opened the devices.

/// The mock rig description, written as `rig.toml` into `dir`.
fn mock_rig(dir: &Path) -> PathBuf {
    let rig = dir.join("rig.toml");
    std::fs::write(&rig, crate::common::MOCK_RIG).unwrap();
    rig
}

#[test]
fn a_missing_sequence_is_named_by_record_capture_and_preview() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no-such-seq");
    let rig = mock_rig(dir.path());
    let want = format!("replaying {}: ", missing.display());
    let out = |name: &str| dir.path().join(name);
    fails(
        &["record", "--mock", s(&missing), "-o", s(&out("a"))],
        &[&want],
    );
    fails(
        &[
            "capture",
            "--rig",
            s(&rig),
            "--mock",
            s(&missing),
            "-o",
            s(&out("b")),
        ],
        &[&want],
    );
    fails(
        &["preview", "--mock", s(&missing), "--listen", "127.0.0.1:0"],
        &[&want],
    );
}

#[test]
fn a_rigs_mock_camera_without_a_sequence_names_the_file_and_key() {
    let dir = tempfile::tempdir().unwrap();
    let rig = mock_rig(dir.path());
    let want = format!(
        "{}: frame_camera.backend = \"mock\": give the sequence to replay with --mock SEQ",
        rig.display()
    );
    let out = dir.path().join("out");
    fails(
        &[
            "capture",
            "--rig",
            s(&rig),
            "-o",
            s(&out),
            "--duration",
            "1",
        ],
        &[&want],
    );
    fails(
        &["preview", "--rig", s(&rig), "--listen", "127.0.0.1:0"],
        &[&want],
    );
}

#[test]
fn a_bad_preview_parameter_or_calibration_names_the_value() {
    let seq = s(sequence());
    let preview = |extra: &[&str], needles: &[&str]| {
        let mut args = vec!["preview", "--mock", seq, "--listen", "127.0.0.1:0"];
        args.extend_from_slice(extra);
        fails(&args, needles);
    };
    preview(
        &["--method", "sharpen"],
        &["--method: method `sharpen` is unknown: expected auto, "],
    );
    preview(
        &["--t-ref", "soon"],
        &["--t-ref: t_ref `soon` is not a row number or first/middle/last"],
    );
    let dir = tempfile::tempdir().unwrap();
    let cal = dir.path().join("bad.toml");
    std::fs::write(&cal, "format = \"evshutter-calibration\"\nversion = 7\n").unwrap();
    preview(
        &["--calibration", s(&cal)],
        &[&format!(
            "{}: version = 7: this reader knows version 1",
            cal.display()
        )],
    );
    fails(
        &[
            "preview",
            "--event-camera",
            "gige:1",
            "--listen",
            "127.0.0.1:0",
        ],
        &["--event-camera gige:1: expected usb, usb:SERIAL or emulated:FILE"],
    );
}
