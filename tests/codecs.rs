//! Golden tests on the real recordings in ../shared/data: every reference value of
//! `../shared/data/README.md` must come out exactly, however the bytes are split and whatever
//! format the events pass through.
use std::path::Path;

use crate::common::*;
use evshutter::acquire::convert::{convert, ConvertOptions};
use evshutter::acquire::inspect::{inspect_file, InspectReport};
use evshutter::rig::formats::evt3::Evt3Decoder;
use evshutter::rig::formats::file::OpenOptions;
use evshutter::rig::formats::raw_header::RawHeader;
use evshutter::rig::formats::{EventFormat, StreamDecoder, TimePolicy};
use evshutter::rig::sync::{fit_periodic, Polarity};
use evshutter::rig::{EventBuffer, Geometry};

const VGA: Geometry = Geometry::new(640, 480);

fn ros_options() -> OpenOptions {
    OpenOptions {
        geometry: Some(VGA),
        ..OpenOptions::default()
    }
}

fn inspect(path: &Path, options: &OpenOptions) -> InspectReport {
    inspect_file(path, options, None).expect("shared file decodes")
}

struct Expected {
    events: u64,
    on: Option<u64>,
    off: Option<u64>,
    t_first: i64,
    t_last: i64,
    digests: [&'static str; 4],
}

fn check(report: &InspectReport, e: &Expected) {
    let s = &report.summary;
    assert_eq!(s.events, e.events);
    if let Some(on) = e.on {
        assert_eq!(s.on, on);
    }
    if let Some(off) = e.off {
        assert_eq!(s.off, off);
    }
    assert_eq!(s.t_first_us, Some(e.t_first));
    assert_eq!(s.t_last_us, Some(e.t_last));
    let d = s.digests();
    assert_eq!([d.t.as_str(), &d.x, &d.y, &d.on], e.digests);
    assert!(report.warnings().is_empty(), "{:?}", report.warnings());
}

const EVT2_EXPECTED: Expected = Expected {
    events: 521_252,
    on: Some(185_861),
    off: Some(335_391),
    t_first: 913_716_224,
    // The data README's "… 913,812,096" is an exclusive end; the last event is at …095
    // (reference/event-formats.md fixture A, and the t digest below agrees).
    t_last: 913_812_095,
    digests: [
        "9855ba39c1baea316ae623b72466e420df60a7510248391856eb4eaf",
        "93fc6cff19b483fd48ca53345c6c1cf05123681d7b7272a1717e9303",
        "07cfaef58e5fa71ce9910ed5b88fb7e9fcf71e4a8654cc2c4666f1ae",
        "d2b5e9c4047f4c431937b24cd46c8b504e055372b0ded1df77f0ffa1",
    ],
};

const EVK4_EXPECTED: Expected = Expected {
    events: 1_218_618,
    on: Some(553_295),
    off: Some(665_323),
    t_first: 11_200_224,
    t_last: 21_968_221,
    digests: [
        "5844f7335f33b60910c5956fac9a6b169414a54f2da8ca2c6d17012d",
        "436762030fbc50f12caaf9fff1fa3a55d3aaff574e8d84159f9eabe6",
        "e7793490007f5b8ad1aa61f3c5adb6af5471af1c40164cd44b17f961",
        "7829ba15f633174ffae397128ce7b2c97bb39bcb7f0042060007c65a",
    ],
};

#[test]
fn evt2_gen3_matches_reference() {
    let Some(path) = shared_file(EVT2_GEN3) else {
        return;
    };
    let report = inspect(&path, &OpenOptions::default());
    assert_eq!(report.format, EventFormat::Evt2);
    assert_eq!(report.geometry, Some(VGA));
    check(&report, &EVT2_EXPECTED);
    assert_eq!(report.summary.triggers.count, 0);
    // The 2020 header has no `% end` and is 166 bytes.
    let bytes = std::fs::read(&path).unwrap();
    let header = RawHeader::parse(&bytes);
    assert_eq!((header.len, header.has_end), (166, false));
}

#[test]
fn evt3_evk4_matches_reference_across_the_24_bit_wrap() {
    let Some(path) = shared_file(EVT3_EVK4) else {
        return;
    };
    let report = inspect(&path, &OpenOptions::default());
    assert_eq!(report.format, EventFormat::Evt3);
    assert_eq!(report.geometry, Some(Geometry::new(1280, 720)));
    check(&report, &EVK4_EXPECTED);
    assert_eq!(report.summary.triggers.count, 0);
    let stats = report.decode_stats.as_ref().unwrap();
    assert_eq!(
        stats.time_wraps, 1,
        "the 2^24 µs wrap lies inside this file"
    );
    assert_eq!(stats.time_regressions, 0);
}

#[test]
fn ros_stream_matches_reference_triggers_and_sum() {
    let Some(path) = shared_file(ROS_EVT3) else {
        return;
    };
    let report = inspect(&path, &ros_options());
    let s = &report.summary;
    assert_eq!((s.events, s.off, s.on), (343_474, 218_291, 125_183));
    let tr = &s.triggers;
    assert_eq!(tr.channels.len(), 1);
    assert_eq!(tr.channels.get(&6), Some(&(2_079, 2_078)));
    assert_eq!(s.sum_t_us + tr.sum_t_us, 2_885_601_049_874);
    assert!(report.warnings().is_empty(), "{:?}", report.warnings());

    // Consecutive rising edges are exactly 1000 µs apart.
    let mut reader =
        evshutter::rig::formats::file::EventReader::open(&path, &ros_options()).unwrap();
    let (_, triggers) = reader.read_all().unwrap();
    let fit = fit_periodic(&triggers, 6, Polarity::Rising).unwrap();
    assert_eq!(fit.period_us, 1000.0);
    assert_eq!(fit.max_abs_residual_us, 0.0);
    assert_eq!((fit.missing, fit.duplicates, fit.off_grid), (0, 0, 0));
    assert_eq!(fit.median_pulse_us, Some(500));
    let rising: Vec<i64> = triggers.iter().filter(|t| t.rising).map(|t| t.t).collect();
    assert!(rising.windows(2).all(|w| w[1] - w[0] == 1000));
}

/// Decodes `bytes` in pieces of the given sizes (cycled) and returns events and Σt of triggers.
fn decode_in_pieces(bytes: &[u8], sizes: &[usize], geometry: Geometry) -> (EventBuffer, i128, u64) {
    let mut decoder = Evt3Decoder::new(Some(geometry), TimePolicy::Monotonic);
    let mut events = EventBuffer::new();
    let mut triggers = Vec::new();
    let mut pos = 0;
    for &n in sizes.iter().cycle() {
        if pos >= bytes.len() {
            break;
        }
        let end = (pos + n.max(1)).min(bytes.len());
        decoder.decode(&bytes[pos..end], &mut events, &mut triggers);
        pos = end;
    }
    decoder.finish();
    assert!(!decoder.stats().lost_data());
    let sum: i128 = triggers.iter().map(|t| t.t as i128).sum();
    (events, sum, triggers.len() as u64)
}

fn digest_of(events: &EventBuffer) -> [String; 4] {
    let mut s = evshutter::rig::events::StreamSummary::new();
    s.add_events(events.as_slice());
    let d = s.digests();
    [d.t, d.x, d.y, d.on]
}

#[test]
fn ros_stream_at_its_usb_packet_boundaries_gives_the_reference() {
    let Some((path, chunks)) = ros_stream_files() else {
        return;
    };
    let bytes = std::fs::read(path).unwrap();
    let sizes: Vec<usize> = std::fs::read_to_string(chunks)
        .unwrap()
        .lines()
        .filter_map(|l| l.split_whitespace().nth(1)?.parse().ok())
        .collect();
    assert_eq!(
        sizes.iter().sum::<usize>(),
        bytes.len(),
        "chunk sizes cover the stream"
    );
    let (events, trig_sum, trig_count) = decode_in_pieces(&bytes, &sizes, VGA);
    let cd_sum: i128 = events.t.iter().map(|&t| t as i128).sum();
    assert_eq!(events.len(), 343_474);
    assert_eq!(trig_count, 4_157);
    assert_eq!(cd_sum + trig_sum, 2_885_601_049_874);
}

#[test]
fn evk4_digests_hold_for_any_split() {
    let Some(path) = shared_file(EVT3_EVK4) else {
        return;
    };
    let bytes = std::fs::read(path).unwrap();
    let header = RawHeader::parse(&bytes);
    let data = &bytes[header.len..];
    let hd = Geometry::new(1280, 720);
    for sizes in [
        vec![1],
        vec![3, 1, 7, 2],
        vec![16 * 1024],
        vec![4093, 65_537],
    ] {
        let (events, _, _) = decode_in_pieces(data, &sizes, hd);
        assert_eq!(
            digest_of(&events),
            EVK4_EXPECTED.digests.map(String::from),
            "split {sizes:?}"
        );
    }
}

/// Converting each file to every other format and back keeps all four digests, the triggers and
/// Σt (convert() reads its output back and compares; here the round trip is checked again).
#[test]
fn every_shared_file_survives_every_format_and_back() {
    let files = [
        (EVT2_GEN3, OpenOptions::default()),
        (EVT3_EVK4, OpenOptions::default()),
        (ROS_EVT3, ros_options()),
    ];
    let dir = tempfile::tempdir().unwrap();
    for (name, options) in files {
        let Some(path) = shared_file(name) else {
            continue;
        };
        let original = inspect(&path, &options);
        let targets = [
            ("evt3.raw", EventFormat::Evt3),
            ("evt2.raw", EventFormat::Evt2),
            ("evt21.raw", EventFormat::Evt21 { legacy: true }),
            ("x_td.dat", EventFormat::Dat),
            ("x.csv", EventFormat::Csv),
        ];
        for (file, format) in targets {
            let there = dir.path().join(file);
            let back = dir.path().join("back.raw");
            let to = ConvertOptions {
                to: Some(format),
                open: options,
                verify: true,
            };
            let report = convert(&path, &there, &to, None).unwrap();
            assert_eq!(report.verified, Some(true));
            let home = ConvertOptions {
                to: Some(original.format),
                open: OpenOptions {
                    geometry: original.geometry,
                    ..OpenOptions::default()
                },
                verify: true,
            };
            convert(&there, &back, &home, None).unwrap();
            let again = inspect(&back, &OpenOptions::default());
            assert_eq!(
                again.summary.digests(),
                original.summary.digests(),
                "{name} via {file}"
            );
            assert_eq!(
                again.summary.triggers, original.summary.triggers,
                "{name} via {file}"
            );
            assert_eq!(again.summary.sum_t_us, original.summary.sum_t_us);
        }
    }
}

#[test]
fn cli_inspect_json_has_the_documented_keys() {
    let Some(path) = shared_file(ROS_EVT3) else {
        return;
    };
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_evshutter"))
        .args(["inspect", "--json", "--geometry", "640x480"])
        .arg(&path)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["format"], "evt3");
    assert_eq!(v["width"], 640);
    assert_eq!(v["height"], 480);
    assert_eq!(v["events"], 343_474);
    assert_eq!(v["on"], 125_183);
    assert_eq!(v["off"], 218_291);
    assert_eq!(v["triggers"]["count"], 4_157);
    assert_eq!(v["triggers"]["rising"], 2_079);
    assert_eq!(v["triggers"]["falling"], 2_078);
    assert_eq!(v["triggers"]["channels"]["6"]["rising"], 2_079);
    let cd = v["sum_t_us"].as_i64().unwrap();
    let trig = v["triggers"]["sum_t_us"].as_i64().unwrap();
    assert_eq!(cd + trig, 2_885_601_049_874);
    assert!(v["t_first_us"].is_i64() && v["t_last_us"].is_i64());
    for key in ["t", "x", "y", "on"] {
        assert_eq!(
            v["digests"][key].as_str().unwrap().len(),
            56,
            "SHA3-224 hex"
        );
    }
}
