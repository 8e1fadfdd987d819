//! `preview --mock SEQ --record OUT` records exactly what `record --mock SEQ` records: the same
//! events (digests), triggers and frames (pixels, ids, device times, exposure windows).
use crate::common;

use std::path::Path;

use evshutter::rig::sequence::SequenceReader;

fn contents(dir: &Path) -> (String, Vec<String>, Vec<Vec<u8>>) {
    let r = SequenceReader::open(dir).unwrap();
    assert!(r.recovery().complete, "{} is incomplete", dir.display());
    let digests = format!("{:?}", r.manifest().status.digests);
    assert!(digests.contains("Some"), "no digests: {digests}");
    let frames = r
        .frames()
        .iter()
        .map(|f| format!("{} {} {:?}", f.frame_id, f.device_ns, f.exposure))
        .collect();
    let pixels = (0..r.frames().len())
        .map(|i| r.read_frame(i).unwrap().bytes().to_vec())
        .collect();
    let (events, triggers) = r.event_reader().unwrap().read_all().unwrap();
    (
        format!(
            "{digests} {} events {} triggers",
            events.len(),
            triggers.len()
        ),
        frames,
        pixels,
    )
}

#[test]
fn recording_while_previewing_loses_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let seq = common::simulate_demo(
        tmp.path(),
        "6",
        "160",
        "100",
        &[
            "--strobe-channel",
            "0",
            "--strobe-exposure-us",
            "4000",
            "--frame-clock-offset-us",
            "-2500.5",
        ],
    );
    let s = seq.to_str().unwrap();
    let a = tmp.path().join("recorded");
    let b = tmp.path().join("previewed");
    common::run_evshutter(&[
        "record",
        "--mock",
        s,
        "-o",
        a.to_str().unwrap(),
        "--digests",
        "--no-fsync",
    ]);
    let out = common::run_evshutter(&[
        "preview",
        "--mock",
        s,
        "--record",
        b.to_str().unwrap(),
        "--digests",
        "--no-fsync",
        "--listen",
        "127.0.0.1:0",
        "--exit-after-end",
        "0",
        "--method",
        "integrate",
    ]);
    // The preview saw the frames, synced them on the strobe and corrected them.
    let stats_line = out
        .lines()
        .find_map(|l| l.strip_prefix("preview: "))
        .expect("the preview's closing counters");
    let stats: serde_json::Value = serde_json::from_str(stats_line).unwrap();
    assert_eq!(stats["frames_in"], 6, "{stats}");
    assert!(
        stats["sync"]["mode"].as_str().unwrap().contains("strobe"),
        "{stats}"
    );
    assert!(stats["sync"]["matched"].as_u64().unwrap() >= 5, "{stats}");
    let out_frames = stats["frames_out"].as_u64().unwrap();
    let skipped = stats["skipped"].as_u64().unwrap();
    assert_eq!(
        out_frames + skipped,
        6,
        "every frame shown or counted as skipped: {stats}"
    );
    assert!(out_frames >= 1, "{stats}");
    let (ea, fa, pa) = contents(&a);
    let (eb, fb, pb) = contents(&b);
    assert_eq!(ea, eb, "events");
    assert_eq!(fa, fb, "frames");
    assert_eq!(fa.len(), 6);
    assert!(pa == pb, "frame pixels differ");
}

/// Ctrl-C (SIGINT) in the middle of `preview --mock SEQ --record OUT` finishes the recording as
/// `record` would (complete, with digests, every frame recorded so far), and an SSE client that
/// connected and never reads neither stalls the other clients nor keeps the process from
/// exiting.
#[cfg(unix)]
#[test]
fn ctrl_c_finishes_the_recording_and_a_stalled_client_stalls_nobody() {
    use std::io::{BufRead, BufReader, Write};
    use std::net::TcpStream;
    use std::os::fd::AsRawFd;
    use std::process::{Command, Stdio};
    use std::time::{Duration, Instant};

    let tmp = tempfile::tempdir().unwrap();
    // 20 frames replayed at 0.15× take 4.4 s (simulating 60 frames took 39 s of this test's 51).
    let seq = common::simulate_demo(tmp.path(), "20", "160", "100", &[]);
    let s = seq.to_str().unwrap();
    let out = tmp.path().join("previewed");
    let mut child = Command::new(env!("CARGO_BIN_EXE_evshutter"))
        .args([
            "preview",
            "--mock",
            s,
            "--speed",
            "0.15",
            "--record",
            out.to_str().unwrap(),
            "--digests",
            "--no-fsync",
            "--listen",
            "127.0.0.1:0",
            "--method",
            "integrate",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The address is on stderr; the rest of stderr is drained by a thread.
    let mut stderr = BufReader::new(child.stderr.take().unwrap());
    let addr = loop {
        let mut line = String::new();
        assert!(
            stderr.read_line(&mut line).unwrap() > 0,
            "preview ended before serving"
        );
        if let Some(rest) = line.trim().strip_prefix("preview: http://") {
            break rest.trim_end_matches('/').to_string();
        }
    };
    let drain = std::thread::spawn(move || {
        let mut text = String::new();
        for line in stderr.lines().map_while(Result::ok) {
            text += &line;
            text.push('\n');
        }
        text
    });
    // The stalled client: the smallest receive buffer, a request for the update stream, and
    // never a byte read.
    let stalled = TcpStream::connect(&addr).unwrap();
    let tiny: libc::c_int = 1;
    // SAFETY: a valid socket and a c_int option value of the size given.
    let rc = unsafe {
        libc::setsockopt(
            stalled.as_raw_fd(),
            libc::SOL_SOCKET,
            libc::SO_RCVBUF,
            &tiny as *const libc::c_int as *const libc::c_void,
            std::mem::size_of::<libc::c_int>() as libc::socklen_t,
        )
    };
    assert_eq!(rc, 0);
    (&stalled)
        .write_all(b"GET /api/updates HTTP/1.1\r\nHost: x\r\nAccept: text/event-stream\r\n\r\n")
        .unwrap();
    // Meanwhile another client is answered promptly and sees the counters advance.
    let agent: ureq::Agent = ureq::Agent::config_builder()
        .timeout_global(Some(Duration::from_secs(2)))
        .build()
        .into();
    let started = Instant::now();
    let mut seen = Vec::new();
    while started.elapsed() < Duration::from_millis(3500) {
        let asked = Instant::now();
        let stats: serde_json::Value = agent
            .get(format!("http://{addr}/api/stats"))
            .call()
            .unwrap()
            .body_mut()
            .read_json()
            .unwrap();
        assert!(
            asked.elapsed() < Duration::from_secs(1),
            "a stats request took {:?}",
            asked.elapsed()
        );
        seen.push(stats["frames_in"].as_u64().unwrap());
        std::thread::sleep(Duration::from_millis(250));
    }
    assert!(
        seen.last() > seen.first(),
        "the counters did not advance: {seen:?}"
    );
    // Ctrl-C, while frames are still coming (20 frames at 0.15× take 4.4 s).
    // SAFETY: signalling the child this test spawned.
    assert_eq!(
        unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) },
        0
    );
    let deadline = Instant::now() + Duration::from_secs(30);
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        assert!(
            Instant::now() < deadline,
            "preview did not exit after Ctrl-C"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    let mut stdout = String::new();
    std::io::Read::read_to_string(&mut child.stdout.take().unwrap(), &mut stdout).unwrap();
    let log = drain.join().unwrap();
    assert!(status.success(), "{status}\n{stdout}\n{log}");
    drop(stalled);
    let stats: serde_json::Value = serde_json::from_str(
        stdout
            .lines()
            .find_map(|l| l.strip_prefix("preview: "))
            .unwrap_or_else(|| panic!("no closing counters:\n{stdout}\n{log}")),
    )
    .unwrap();
    // (Whether it was dropped depends on when the kernel's socket buffers fill; the drop
    // itself is tested on the stream: `preview::server::tests`.)
    assert_eq!(stats["ended"], "stopped (Ctrl-C)", "{stats}");
    // The recording is finished: complete, with digests, and holds what was recorded.
    let (events, frames, pixels) = contents(&out);
    let n = frames.len();
    assert!(
        (1..20).contains(&n),
        "{n} frames: Ctrl-C came after the end?\n{log}"
    );
    assert_eq!(pixels.len(), n);
    assert!(events.contains(" events "), "{events}");
    assert!(
        stats["frames_in"].as_u64().unwrap() as usize >= n.saturating_sub(1),
        "{stats}"
    );
}
