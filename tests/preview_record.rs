//! `preview --mock SEQ --record OUT` records exactly what `record --mock SEQ` records: the same
//! events (digests), triggers and frames (pixels, ids, device times, exposure windows).
mod common;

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
    let seq = tmp.path().join("seq");
    let s = seq.to_str().unwrap();
    common::run_evshutter(&[
        "simulate",
        "--scene",
        "demo",
        "-o",
        s,
        "-n",
        "6",
        "--width",
        "160",
        "--height",
        "100",
        "--strobe-channel",
        "0",
        "--strobe-exposure-us",
        "4000",
        "--frame-clock-offset-us",
        "-2500.5",
        "--no-fsync",
    ]);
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
