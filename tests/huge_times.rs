//! Any timestamp an i64 µs holds either works or is refused with a clear error before anything is
//! written, and output size follows the events, not their absolute time (issue 17, problem 1:
//! one CSV event at 2⁶² µs converted to EVT 3.0 asked for 4.7 GB; `simulate --start-us 2⁵⁰`
//! wrote 537 MB for 5.5 k events).
use crate::common;

use std::path::Path;
use std::process::Command;

use evshutter::rig::events::{EventBuffer, TriggerEvent};
use evshutter::rig::formats::csv::CsvWriter;
use serde_json::Value;

fn write_csv(path: &Path, times: &[i64], trigger_times: &[i64]) {
    let mut events = EventBuffer::new();
    for (i, &t) in times.iter().enumerate() {
        events.push((i % 300) as u16, (i % 200) as u16, t, i % 2 == 0);
    }
    let triggers: Vec<TriggerEvent> = trigger_times
        .iter()
        .enumerate()
        .map(|(i, &t)| TriggerEvent {
            t,
            channel: 0,
            rising: i % 2 == 0,
        })
        .collect();
    let mut w = CsvWriter::create(path).unwrap();
    w.write_events(events.as_slice()).unwrap();
    w.write_triggers(&triggers).unwrap();
    w.finish().unwrap();
}

fn inspect(path: &Path) -> Value {
    serde_json::from_str(&common::run_evshutter(&[
        "inspect",
        "--json",
        path.to_str().unwrap(),
    ]))
    .unwrap()
}

fn convert(from: &Path, to: &Path, format: &str) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_evshutter"))
        .args(["convert", "--geometry", "320x240", "--to", format])
        .arg(from)
        .arg(to)
        .output()
        .unwrap()
}

/// One event at 2⁶² µs, 2,000 events just after it, and events at the largest times an i64
/// holds convert to every format in a few KiB and read back exactly (digests and first/last
/// time equal to the CSV's).
#[test]
fn huge_times_convert_to_small_files_and_read_back_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let cases: Vec<(&str, Vec<i64>)> = vec![
        ("one at 2^62", vec![1 << 62]),
        (
            "2000 after 2^62",
            (0..2000).map(|i| (1i64 << 62) + 37 * i).collect(),
        ),
        (
            "up to i64::MAX",
            vec![i64::MAX - 5000, i64::MAX - 1, i64::MAX],
        ),
    ];
    for (name, times) in cases {
        let csv = dir.path().join("in.csv");
        let _ = std::fs::remove_file(dir.path().join("in_triggers.csv"));
        let trigger_times = [times[0], *times.last().unwrap()];
        write_csv(&csv, &times, &trigger_times);
        let source = inspect(&csv);
        assert_eq!(source["t_first_us"], times[0], "{name}");
        for (format, file) in [
            ("evt3", "o3.raw"),
            ("evt2", "o2.raw"),
            ("evt21", "o21.raw"),
            ("dat", "o_td.dat"),
        ] {
            let out = dir.path().join(file);
            let _ = std::fs::remove_file(&out);
            let _ = std::fs::remove_file(dir.path().join("o_trigger.dat"));
            let run = convert(&csv, &out, format);
            assert!(
                run.status.success(),
                "{name} → {format}: {}",
                String::from_utf8_lossy(&run.stderr)
            );
            let size = std::fs::metadata(&out).unwrap().len();
            assert!(size < 64 << 10, "{name} → {format}: {size} bytes");
            let read = inspect(&out);
            for key in ["events", "t_first_us", "t_last_us", "digests", "triggers"] {
                assert_eq!(read[key], source[key], "{name} → {format}: {key}");
            }
        }
    }
}

/// A gap the EVT encoders cannot bridge cheaply is refused, naming the event and the times.
#[test]
fn gaps_too_long_to_bridge_are_refused_with_the_event_named() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("gap.csv");
    write_csv(&csv, &[5, 1 << 62], &[]);
    for (format, what) in [
        ("evt3", "EVT 3.0"),
        ("evt2", "EVT 2.0"),
        ("evt21", "EVT 2.1"),
    ] {
        let out = dir.path().join(format!("gap_{format}.raw"));
        let run = convert(&csv, &out, format);
        assert!(!run.status.success(), "{format}");
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert!(
            stderr.contains("event 1: time 4611686018427387904 µs is 4611686018427387899 µs after the previous time 5 µs")
                && stderr.contains(what),
            "{format}: {stderr}"
        );
        let written = std::fs::metadata(&out).map_or(0, |m| m.len());
        assert_eq!(written, 0, "{format}: nothing written");
    }
}

/// `simulate --start-us 2⁵⁰` writes what the same scene at the default start writes (within
/// 10 %), and the sequence reads back at its absolute times.
#[test]
fn simulate_far_from_zero_costs_what_its_events_cost() {
    let dir = tempfile::tempdir().unwrap();
    let sim = |name: &str, start: Option<&str>| {
        let out = dir.path().join(name);
        let mut args = common::calib_board_args("2", "160", out.to_str().unwrap());
        if let Some(s) = start {
            args.extend(["--start-us", s]);
        }
        common::run_evshutter(&args);
        out
    };
    let near = sim("near", None);
    let far = sim("far", Some("1125899906842624"));
    let size = |seq: &Path| std::fs::metadata(seq.join("events.raw")).unwrap().len() as f64;
    let ratio = size(&far) / size(&near);
    assert!((0.9..1.1).contains(&ratio), "far / near size = {ratio}");
    let near_read = inspect(&near.join("events.raw"));
    let far_read = inspect(&far.join("events.raw"));
    let per_event = size(&far) / far_read["events"].as_f64().unwrap();
    assert!(per_event < 8.0, "{per_event} bytes per event");
    let t0 = |v: &Value| v["t_first_us"].as_i64().unwrap();
    // The same scene, shifted (the noise differs a little with the absolute time).
    let shift = t0(&far_read) - t0(&near_read) - ((1 << 50) - 100_000);
    assert!(
        shift.abs() < 1_000,
        "first events {shift} µs apart after the shift"
    );
    let count = |v: &Value| v["events"].as_f64().unwrap();
    assert!((count(&far_read) / count(&near_read) - 1.0).abs() < 0.1);
    // The sequence reader (seek index, windows) agrees with the whole-file reader.
    let info: Value = serde_json::from_str(&common::run_evshutter(&[
        "info",
        "--json",
        far.to_str().unwrap(),
    ]))
    .unwrap();
    assert_eq!(info["events"], far_read["events"]);
    assert_eq!(info["complete"], true);
}
