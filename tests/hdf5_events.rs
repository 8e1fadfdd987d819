//! DSEC-style HDF5 event files (feature `hdf5`): lossless round trips through `convert`
//! (checked by the four digests, the triggers and Σt), files written by h5py read as h5py
//! wrote them, our files read by h5py with the expected datasets and dtypes, and bad files
//! refused with errors naming the dataset, the index and the value.
//!
//! The h5py checks need a Python with h5py and numpy: `.ci/run` makes one and sets
//! `EVSHUTTER_PYTHON`; else `python3` is used if it has them; else they skip with a message.

use crate::common;

use std::path::{Path, PathBuf};
use std::process::Command;

use evshutter::acquire::convert::{convert, ConvertOptions};
use evshutter::acquire::inspect::inspect_file;
use evshutter::rig::events::StreamSummary;
use evshutter::rig::formats::file::{EventReader, EventWriter, OpenOptions};
use evshutter::rig::formats::EventFormat;
use evshutter::rig::Geometry;
use evshutter::synthetic::moving_bar;

fn verified() -> ConvertOptions {
    ConvertOptions {
        verify: true,
        ..ConvertOptions::default()
    }
}

#[test]
fn evk4_raw_to_h5_and_back_is_lossless() {
    let Some(raw) = common::shared_file(common::EVT3_EVK4) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let h5 = dir.path().join("evk4.h5");
    let back = dir.path().join("back.raw");
    let first = convert(&raw, &h5, &verified(), None).unwrap();
    assert_eq!(first.to, EventFormat::Hdf5);
    assert_eq!(first.verified, Some(true));
    assert_eq!(first.events, 1_218_618);
    // The reference digests of shared/data/README.md.
    assert_eq!(
        first.digests.t,
        "5844f7335f33b60910c5956fac9a6b169414a54f2da8ca2c6d17012d"
    );
    assert_eq!(
        first.digests.on,
        "7829ba15f633174ffae397128ce7b2c97bb39bcb7f0042060007c65a"
    );
    let second = convert(&h5, &back, &verified(), None).unwrap();
    assert_eq!(second.from, EventFormat::Hdf5);
    assert_eq!(second.digests, first.digests);
    let report = inspect_file(&h5, &OpenOptions::default(), None).unwrap();
    assert_eq!(report.geometry, Some(Geometry::new(1280, 720)));
    assert_eq!(report.summary.t_first_us, Some(11_200_224));
    assert_eq!(report.summary.t_last_us, Some(21_968_221));
}

#[test]
fn triggers_geometry_and_late_clock_survive_a_round_trip() {
    let g = Geometry::new(640, 480);
    let (mut events, mut triggers) = moving_bar(g, 300_000, 2000.0, 3);
    assert!(!triggers.is_empty(), "the synthetic stream has triggers");
    // A clock far beyond 2³² µs: t_offset carries it, events/t stays u32.
    let start = 5 * (1i64 << 32) + 17;
    events.t.iter_mut().for_each(|t| *t += start);
    triggers.iter_mut().for_each(|t| t.t += start);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bar.h5");
    let mut w = EventWriter::create(&path, EventFormat::Hdf5, Some(g), None).unwrap();
    // Several writes, as `convert` streams.
    let half = events.len() / 2;
    let cut = triggers.partition_point(|t| t.t <= events.t[half - 1]);
    w.write(events.as_slice().range(0, half), &triggers[..cut])
        .unwrap();
    w.write(
        events.as_slice().range(half, events.len()),
        &triggers[cut..],
    )
    .unwrap();
    w.finish().unwrap();
    let mut r = EventReader::open(&path, &OpenOptions::default()).unwrap();
    assert_eq!(r.format(), EventFormat::Hdf5);
    assert_eq!(r.geometry(), Some(g));
    let (got, got_triggers) = r.read_all().unwrap();
    assert_eq!(got, events);
    assert_eq!(got_triggers, triggers);
}

#[test]
fn a_stream_longer_than_u32_microseconds_is_refused_not_wrapped() {
    let g = Geometry::new(64, 64);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("long.h5");
    let mut events = evshutter::rig::EventBuffer::new();
    events.push(1, 1, 1_000, true);
    events.push(2, 2, 1_000 + (1i64 << 32), false);
    let mut w = EventWriter::create(&path, EventFormat::Hdf5, Some(g), None).unwrap();
    let err = w.write(events.as_slice(), &[]).unwrap_err().to_string();
    assert!(
        err.contains("event 1") && err.contains("4294967296 µs after t_offset"),
        "{err}"
    );
}

#[test]
fn without_the_geometry_attributes_the_given_geometry_is_used_and_checked() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("nogeo.h5");
    let mut events = evshutter::rig::EventBuffer::new();
    events.push(10, 20, 5, true);
    events.push(700, 20, 6, false);
    let mut w = EventWriter::create(&path, EventFormat::Hdf5, None, None).unwrap();
    w.write(events.as_slice(), &[]).unwrap();
    w.finish().unwrap();
    let mut r = EventReader::open(&path, &OpenOptions::default()).unwrap();
    assert_eq!(r.geometry(), None);
    assert_eq!(r.read_all().unwrap().0, events);
    let small = OpenOptions {
        geometry: Some(Geometry::new(640, 480)),
        ..OpenOptions::default()
    };
    let err = EventReader::open(&path, &small)
        .unwrap()
        .read_all()
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("event 1: (x, y) = (700, 20) lies outside the geometry 640x480"),
        "{err}"
    );
}

/// A Python with h5py and numpy, or None (after saying why the caller skips).
fn h5py_python() -> Option<PathBuf> {
    let candidates = std::env::var_os("EVSHUTTER_PYTHON")
        .map(PathBuf::from)
        .into_iter()
        .chain([PathBuf::from("python3")]);
    for python in candidates {
        let ok = Command::new(&python)
            .args(["-c", "import h5py, numpy"])
            .output()
            .is_ok_and(|o| o.status.success());
        if ok {
            return Some(python);
        }
    }
    eprintln!(
        "skipping: no Python with h5py and numpy (set EVSHUTTER_PYTHON; .ci/run makes a venv with them)"
    );
    None
}

fn python(python: &Path, script: &str, args: &[&Path]) -> String {
    let out = Command::new(python)
        .args(["-c", script])
        .args(args)
        .output()
        .expect("python runs");
    assert!(
        out.status.success(),
        "python failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// Writes two DSEC files the way h5py users do (DSEC's own dtypes with gzip; and wide types,
/// numpy booleans, no t_offset, no geometry) and prints the digests of the events they hold.
const H5PY_WRITE: &str = r#"
import sys, hashlib, numpy as np, h5py
rng = np.random.default_rng(7)
n = 250_000
t = np.sort(rng.integers(0, 3_000_000, n)).astype(np.uint32)
x = rng.integers(0, 640, n).astype(np.uint16)
y = rng.integers(0, 480, n).astype(np.uint16)
p = rng.integers(0, 2, n).astype(np.uint8)
t_offset = 47_000_000_123
with h5py.File(sys.argv[1], "w") as f:
    for name, a in (("x", x), ("y", y), ("t", t), ("p", p)):
        f.create_dataset("events/" + name, data=a, compression="gzip", chunks=True)
    f.create_dataset("ms_to_idx", data=np.searchsorted(t, np.arange(0, int(t[-1]) // 1000 + 1) * 1000).astype(np.uint64))
    f.create_dataset("t_offset", data=np.int64(t_offset))
with h5py.File(sys.argv[2], "w") as f:
    f.create_dataset("events/x", data=x.astype(np.int32))
    f.create_dataset("events/y", data=y.astype(np.int64))
    f.create_dataset("events/t", data=t.astype(np.int64))
    f.create_dataset("events/p", data=p.astype(bool))
def digest(a, dtype):
    return hashlib.sha3_224(np.ascontiguousarray(a).astype(dtype).tobytes()).hexdigest()
for off in (t_offset, 0):
    print(digest(t.astype(np.int64) + off, "<u8"), digest(x, "<u2"), digest(y, "<u2"), digest(p, "u1"), n)
"#;

#[test]
fn files_written_by_h5py_read_as_written() {
    let Some(py) = h5py_python() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let (dsec, wide) = (dir.path().join("dsec.h5"), dir.path().join("wide.hdf5"));
    let text = python(&py, H5PY_WRITE, &[&dsec, &wide]);
    let lines: Vec<&str> = text.lines().collect();
    for (path, line) in [(&dsec, lines[0]), (&wide, lines[1])] {
        let report = inspect_file(path, &OpenOptions::default(), None).unwrap();
        assert_eq!(report.format, EventFormat::Hdf5);
        let d = report.summary.digests();
        let ours = format!("{} {} {} {} {}", d.t, d.x, d.y, d.on, report.summary.events);
        assert_eq!(ours, line, "{}", path.display());
    }
    // The signature tells an HDF5 file under any name.
    let renamed = dir.path().join("events.bin");
    std::fs::copy(&dsec, &renamed).unwrap();
    let r = EventReader::open(&renamed, &OpenOptions::default()).unwrap();
    assert_eq!(r.format(), EventFormat::Hdf5);
}

const H5PY_READ: &str = r#"
import sys, hashlib, numpy as np, h5py
with h5py.File(sys.argv[1], "r") as f:
    ev = f["events"]
    print(" ".join(f"{k}:{ev[k].dtype.str}" for k in ("x", "y", "t", "p")),
          f"ms_to_idx:{f['ms_to_idx'].dtype.str}", f"t_offset:{f['t_offset'].dtype.str}{f['t_offset'].shape}",
          f"width:{f.attrs['width']} height:{f.attrs['height']}")
    t = ev["t"][:].astype(np.int64) + int(f["t_offset"][()])
    ms = f["ms_to_idx"][:]
    rel = ev["t"][:]
    expected = np.searchsorted(rel, np.arange(0, int(rel[-1]) // 1000 + 1) * 1000)
    print("ms_to_idx ok" if np.array_equal(ms, expected) else f"ms_to_idx differs: {ms[:5]} vs {expected[:5]}")
    d = lambda a, dt: hashlib.sha3_224(a.astype(dt).tobytes()).hexdigest()
    print(d(t, "<u8"), d(ev["x"][:], "<u2"), d(ev["y"][:], "<u2"), d(ev["p"][:], "u1"))
    tr = f["triggers"]
    print(len(tr["t"]), tr["channel"].dtype.str, tr["rising"].dtype.str)
"#;

#[test]
fn h5py_reads_our_files_with_dsec_datasets_and_dtypes() {
    let Some(py) = h5py_python() else {
        return;
    };
    let g = Geometry::new(640, 480);
    let (events, triggers) = moving_bar(g, 250_000, 1500.0, 11);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ours.h5");
    let mut w = EventWriter::create(&path, EventFormat::Hdf5, Some(g), None).unwrap();
    w.write(events.as_slice(), &triggers).unwrap();
    w.finish().unwrap();
    let mut s = StreamSummary::new();
    s.add_events(events.as_slice());
    let d = s.digests();
    let text = python(&py, H5PY_READ, &[&path]);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(
        lines[0],
        "x:<u2 y:<u2 t:<u4 p:|u1 ms_to_idx:<u8 t_offset:<i8() width:640 height:480"
    );
    assert_eq!(lines[1], "ms_to_idx ok");
    assert_eq!(lines[2], format!("{} {} {} {}", d.t, d.x, d.y, d.on));
    assert_eq!(lines[3], format!("{} |u1 |u1", triggers.len()));
}

/// Bad DSEC files as h5py can make them: (file name, script body, expected message part).
const BAD_FILES: &[(&str, &str, &str)] = &[
    (
        "polarity.h5",
        "ev(x=[1,2,3], y=[1,2,3], t=[1,2,3], p=[1,2,0])",
        "events/p[1] = 2: a polarity is 0 (OFF) or 1 (ON)",
    ),
    (
        "lengths.h5",
        "ev(x=[1,2,3], y=[1,2], t=[1,2,3], p=[1,1,0])",
        "dataset events/y has 2 values but events/t has 3",
    ),
    (
        "unsorted.h5",
        "ev(x=[1,2,3], y=[1,2,3], t=[5,9,7], p=[1,1,0])",
        "events/t[2] = 7: before the previous event's 9",
    ),
    (
        "negative_x.h5",
        "ev(x=[1,-4,3], y=[1,2,3], t=[1,2,3], p=[1,1,0])",
        "events/x[1] = -4: not a pixel coordinate",
    ),
    (
        "float_t.h5",
        "ev(x=[1,2,3], y=[1,2,3], t=np.array([1.0,2,3]), p=[1,1,0])",
        "dataset events/t has dtype float64: expected integers",
    ),
    (
        "no_events.h5",
        "f.create_dataset('x', data=[1])",
        "no `events` group",
    ),
];

#[test]
fn bad_h5py_files_are_refused_naming_dataset_index_and_value() {
    let Some(py) = h5py_python() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    for (name, body, expected) in BAD_FILES {
        let path = dir.path().join(name);
        let script = format!(
            "import sys, numpy as np, h5py\nf = h5py.File(sys.argv[1], 'w')\n\
             def ev(**cols):\n    [f.create_dataset('events/' + k, data=np.asarray(v)) for k, v in cols.items()]\n\
             {body}\nf.close()\n"
        );
        python(&py, &script, &[&path]);
        let err = match EventReader::open(&path, &OpenOptions::default()) {
            Err(e) => e.to_string(),
            Ok(mut r) => r.read_all().unwrap_err().to_string(),
        };
        assert!(err.contains(expected), "{name}: {err}");
        assert!(err.contains(&path.display().to_string()), "{name}: {err}");
    }
}

#[test]
fn cli_simulate_writes_h5_events_that_inspect_and_correct_take() {
    let dir = tempfile::tempdir().unwrap();
    let seq = dir.path().join("seq");
    let h5 = dir.path().join("sim.h5");
    let (seq_s, h5_s) = (seq.to_str().unwrap(), h5.to_str().unwrap());
    let out = common::run_evshutter(&[
        "simulate",
        "--scene",
        "demo",
        "-n",
        "1",
        "--width",
        "96",
        "--events-out",
        h5_s,
        "-o",
        seq_s,
    ]);
    assert!(out.contains("digests verified"), "{out}");
    let json = |path: &str| -> serde_json::Value {
        serde_json::from_str(&common::run_evshutter(&["inspect", "--json", path])).unwrap()
    };
    let raw = seq.join("events.raw");
    let (a, b) = (json(h5_s), json(raw.to_str().unwrap()));
    assert_eq!(a["format"], "hdf5");
    assert_eq!(a["digests"], b["digests"]);
    assert_eq!(a["events"], b["events"]);
    assert!(a["events"].as_u64().unwrap() > 0);
    // correct's single-image form takes the .h5 as its events and gives the .raw's image.
    let frame = seq.join("frames/000000.png");
    let correct = |events: &str, png: &Path| {
        common::run_evshutter(&[
            "correct",
            "--rs",
            frame.to_str().unwrap(),
            "--events",
            events,
            "--transfer",
            "srgb",
            "--row0-us",
            "100000",
            "--readout-us",
            "20000",
            "--contrast",
            "0.2",
            "-o",
            png.to_str().unwrap(),
        ]);
        std::fs::read(png).unwrap()
    };
    let from_h5 = correct(h5_s, &dir.path().join("a.png"));
    let from_raw = correct(raw.to_str().unwrap(), &dir.path().join("b.png"));
    assert_eq!(from_h5, from_raw);
}
