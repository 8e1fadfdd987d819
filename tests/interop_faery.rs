//! Files we write must open in other tools. faery 0.7.1 (PyPI) decodes our EVT 3.0, EVT 2.0 and
//! `.dat` output here and must report the same four SHA3-224 digests as we do.
//!
//! Needs a Python with faery: `.ci/run` installs it and sets `EVSHUTTER_FAERY_PYTHON`; without
//! it the test skips with a message. (faery 0.7.1 refuses the OpenEB format name `EVT21`, so
//! EVT 2.1 is not checked here.)
use std::process::Command;

use evshutter::rig::events::StreamSummary;
use evshutter::rig::formats::file::EventWriter;
use evshutter::rig::formats::EventFormat;
use evshutter::rig::Geometry;
use evshutter::synthetic::{dense_stream, moving_bar};

const FAERY_DIGESTS: &str = r#"
import sys, hashlib, numpy as np, faery
stream = faery.events_stream_from_file(sys.argv[1])
a = np.concatenate([chunk for chunk in stream])
w, h = stream.dimensions()
print(w, h, len(a))
print(hashlib.sha3_224(a["t"].astype("<u8").tobytes()).hexdigest())
print(hashlib.sha3_224(a["x"].astype("<u2").tobytes()).hexdigest())
print(hashlib.sha3_224(a["y"].astype("<u2").tobytes()).hexdigest())
print(hashlib.sha3_224(a["on"].astype("u1").tobytes()).hexdigest())
"#;

#[test]
fn faery_reads_what_we_write() {
    let Ok(python) = std::env::var("EVSHUTTER_FAERY_PYTHON") else {
        eprintln!(
            "skipping: set EVSHUTTER_FAERY_PYTHON to a python with faery==0.7.1 (.ci/run does)"
        );
        return;
    };
    let g = Geometry::new(1280, 720);
    // A sparse stream with triggers and a dense one that the EVT3 encoder writes with vectors.
    // It starts after three wraps of the 24-bit EVT3 clock and has a 50 s gap, so the readers
    // must follow our TIME_HIGH steps and wraps to get the same absolute times.
    let start = 3 * (1i64 << 24) + 5;
    let (mut events, mut triggers) = moving_bar(g, 400_000, 3000.0, 5);
    events.t.iter_mut().for_each(|t| *t += start);
    triggers.iter_mut().for_each(|t| t.t += start);
    let dense = dense_stream(g, 200_000, 0.9, 9);
    let offset = events.t.last().copied().unwrap_or(0) + 50_000_000;
    for i in 0..dense.len() {
        events.push(dense.x[i], dense.y[i], dense.t[i] + offset, dense.on[i]);
    }
    let mut ours = StreamSummary::new();
    ours.add_events(events.as_slice());
    let d = ours.digests();
    let dir = tempfile::tempdir().unwrap();
    for (name, format) in [
        ("a.raw", EventFormat::Evt3),
        ("b.raw", EventFormat::Evt2),
        ("c_td.dat", EventFormat::Dat),
    ] {
        let path = dir.path().join(name);
        let mut w = EventWriter::create(&path, format, Some(g), None).unwrap();
        w.write(events.as_slice(), &triggers).unwrap();
        w.finish().unwrap();
        let out = Command::new(&python)
            .args(["-c", FAERY_DIGESTS])
            .arg(&path)
            .output()
            .expect("python runs");
        assert!(
            out.status.success(),
            "faery failed on {name}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let text = String::from_utf8(out.stdout).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], format!("1280 720 {}", events.len()), "{name}");
        assert_eq!(&lines[1..5], &[d.t.as_str(), &d.x, &d.y, &d.on], "{name}");
    }
}
