//! Bad input must give a clear error (naming the file, and the field and value where there is
//! one) or a documented, counted recovery (a `DecodeStats` counter, shown as a warning by
//! `inspect`). Never a panic, never silently wrong timestamps.
//!
//! Streams are built word by word here, so every expected count and time is known exactly.
use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use evshutter::acquire::inspect::inspect_file;
use evshutter::rig::formats::dat::{DatKind, DatWriter};
use evshutter::rig::formats::evt2::Evt2Decoder;
use evshutter::rig::formats::evt21::Evt21Decoder;
use evshutter::rig::formats::evt3::{Evt3Decoder, Evt3Encoder};
use evshutter::rig::formats::file::{EventReader, EventWriter, OpenOptions};
use evshutter::rig::formats::raw_header::RawHeader;
use evshutter::rig::formats::StreamEncoder;
use evshutter::rig::formats::{DecodeStats, EventFormat, FormatError, StreamDecoder, TimePolicy};
use evshutter::rig::rng::SplitMix64;
use evshutter::rig::{EventBuffer, Geometry, TriggerEvent};

const VGA: Geometry = Geometry::new(640, 480);
const EVT3_VGA_HEADER: &[u8] = b"% format EVT3;height=480;width=640\n% end\n";
const EVT2_VGA_HEADER: &[u8] = b"% format EVT2;height=480;width=640\n% end\n";

// ---------------------------------------------------------------------------------------------
// Word builders (layouts from shared/reference/event-formats.md).

mod w3 {
    pub fn time_high(h: u16) -> u16 {
        0x8000 | (h & 0xFFF)
    }
    pub fn time_low(l: u16) -> u16 {
        0x6000 | (l & 0xFFF)
    }
    pub fn addr_y(y: u16) -> u16 {
        y & 0x7FF
    }
    pub fn addr_x(x: u16, on: bool) -> u16 {
        0x2000 | (on as u16) << 11 | (x & 0x7FF)
    }
    pub fn vect_base_x(x: u16, on: bool) -> u16 {
        0x3000 | (on as u16) << 11 | (x & 0x7FF)
    }
    pub fn vect_12(mask: u16) -> u16 {
        0x4000 | (mask & 0xFFF)
    }
    pub fn vect_8(mask: u16) -> u16 {
        0x5000 | (mask & 0xFF)
    }
    pub fn trigger(id: u16, rising: bool) -> u16 {
        0xA000 | (id & 0xF) << 8 | rising as u16
    }
}

mod w2 {
    pub fn time_high(th28: u32) -> u32 {
        0x8000_0000 | (th28 & 0x0FFF_FFFF)
    }
    pub fn cd(on: bool, ts6: u32, x: u32, y: u32) -> u32 {
        (on as u32) << 28 | (ts6 & 0x3F) << 22 | (x & 0x7FF) << 11 | (y & 0x7FF)
    }
}

fn bytes16(words: &[u16]) -> Vec<u8> {
    words.iter().flat_map(|w| w.to_le_bytes()).collect()
}

fn bytes32(words: &[u32]) -> Vec<u8> {
    words.iter().flat_map(|w| w.to_le_bytes()).collect()
}

/// An EVT 3.0 stream built by hand that remembers where each CD event's word ends and what the
/// decoder must return for it.
#[derive(Default)]
struct Evt3Stream {
    words: Vec<u16>,
    /// Byte offset just after the word that carries each event.
    ends: Vec<usize>,
    events: EventBuffer,
}

impl Evt3Stream {
    fn word(&mut self, w: u16) {
        self.words.push(w);
    }
    fn event(&mut self, w: u16, x: u16, y: u16, t: i64, on: bool) {
        self.words.push(w);
        self.ends.push(self.words.len() * 2);
        self.events.push(x, y, t, on);
    }
    fn bytes(&self) -> Vec<u8> {
        bytes16(&self.words)
    }
}

// ---------------------------------------------------------------------------------------------
// Helpers.

struct Decoded {
    events: EventBuffer,
    triggers: Vec<TriggerEvent>,
    stats: DecodeStats,
}

fn decode_with(mut decoder: impl StreamDecoder, bytes: &[u8]) -> Decoded {
    let mut events = EventBuffer::new();
    let mut triggers = Vec::new();
    decoder.decode(bytes, &mut events, &mut triggers);
    decoder.finish();
    Decoded {
        events,
        triggers,
        stats: decoder.stats().clone(),
    }
}

fn evt3(bytes: &[u8], geometry: Option<Geometry>, policy: TimePolicy) -> Decoded {
    decode_with(Evt3Decoder::new(geometry, policy), bytes)
}

fn evt2(bytes: &[u8], geometry: Option<Geometry>, policy: TimePolicy) -> Decoded {
    decode_with(Evt2Decoder::new(geometry, policy), bytes)
}

fn write(dir: &Path, name: &str, parts: &[&[u8]]) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, parts.concat()).unwrap();
    path
}

/// Reads chunk by chunk until the end or the first error; returns everything delivered before.
fn read_until_error(
    path: &Path,
    options: &OpenOptions,
) -> (
    EventBuffer,
    Vec<TriggerEvent>,
    Option<DecodeStats>,
    Option<FormatError>,
) {
    let mut reader = EventReader::open(path, options).unwrap();
    let mut events = EventBuffer::new();
    let mut triggers = Vec::new();
    let error = loop {
        match reader.read_chunk(&mut events, &mut triggers) {
            Ok(true) => {}
            Ok(false) => break None,
            Err(e) => break Some(e),
        }
    };
    (events, triggers, reader.decode_stats().cloned(), error)
}

fn open_error(path: &Path, options: &OpenOptions) -> String {
    match EventReader::open(path, options) {
        Ok(_) => panic!("{} opened without an error", path.display()),
        Err(e) => e.to_string(),
    }
}

fn evshutter<I, S>(args: I) -> Output
where
    I: IntoIterator<Item = S>,
    S: AsRef<OsStr>,
{
    let output = Command::new(env!("CARGO_BIN_EXE_evshutter"))
        .args(args)
        .env("RUST_LOG", "warn")
        .output()
        .expect("the evshutter binary runs");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        !stderr.contains("panicked") && output.status.code() != Some(101),
        "evshutter panicked: {stderr}"
    );
    output
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn inspect_json(path: &Path, extra: &[&str]) -> serde_json::Value {
    let mut args = vec![
        OsStr::new("inspect"),
        path.as_os_str(),
        OsStr::new("--json"),
    ];
    args.extend(extra.iter().map(OsStr::new));
    let out = evshutter(&args);
    assert!(out.status.success(), "{}", text(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("inspect --json prints JSON")
}

fn warnings(json: &serde_json::Value) -> Vec<String> {
    json["warnings"]
        .as_array()
        .expect("warnings array")
        .iter()
        .map(|w| w.as_str().unwrap().to_string())
        .collect()
}

// ---------------------------------------------------------------------------------------------
// Truncated files.

/// A VGA EVT 3.0 stream with single events, vectors, time steps and a trigger.
fn evt3_sample() -> Evt3Stream {
    let mut s = Evt3Stream::default();
    s.word(w3::time_high(3));
    s.word(w3::time_low(100));
    let t0 = 3 * 4096 + 100;
    s.word(w3::addr_y(7));
    s.event(w3::addr_x(10, true), 10, 7, t0, true);
    s.event(w3::addr_x(11, false), 11, 7, t0, false);
    s.word(w3::trigger(2, true));
    s.word(w3::time_low(200));
    let t1 = 3 * 4096 + 200;
    s.word(w3::addr_y(300));
    s.word(w3::vect_base_x(100, true));
    // VECT_12 0b1000_0000_0101: pixels 100, 102, 111.
    s.words.push(w3::vect_12(0b1000_0000_0101));
    for x in [100, 102, 111] {
        s.ends.push(s.words.len() * 2);
        s.events.push(x, 300, t1, true);
    }
    // VECT_8 0b11: pixels 112, 113.
    s.words.push(w3::vect_8(0b11));
    for x in [112, 113] {
        s.ends.push(s.words.len() * 2);
        s.events.push(x, 300, t1, true);
    }
    s.word(w3::time_high(4));
    s.word(w3::time_low(5));
    let t2 = 4 * 4096 + 5;
    for i in 0..20u16 {
        s.event(
            w3::addr_x(600 - i * 7, i % 2 == 0),
            600 - i * 7,
            300,
            t2,
            i % 2 == 0,
        );
    }
    s
}

#[test]
fn truncated_evt3_keeps_every_complete_event_and_counts_the_cut() {
    let s = evt3_sample();
    let bytes = s.bytes();
    // Every cut, odd or even: exactly the events whose word is complete, the rest counted.
    for cut in 0..=bytes.len() {
        let d = evt3(&bytes[..cut], Some(VGA), TimePolicy::Monotonic);
        let complete = s.ends.iter().filter(|&&end| end <= cut).count();
        let expected = s.events.as_slice().range(0, complete).to_buffer();
        assert_eq!(d.events, expected, "cut at byte {cut}");
        assert_eq!(
            d.stats.trailing_bytes,
            (cut % 2) as u64,
            "cut at byte {cut}"
        );
        assert_eq!(d.stats.cd_events, complete as u64);
        assert_eq!(d.stats.lost_data(), cut % 2 == 1, "cut at byte {cut}");
    }

    // The same through a file, cut at an odd byte in the middle of the last word.
    let dir = tempfile::tempdir().unwrap();
    let cut = bytes.len() - 1;
    let path = write(dir.path(), "cut.raw", &[EVT3_VGA_HEADER, &bytes[..cut]]);
    let (events, triggers, stats, error) = read_until_error(&path, &OpenOptions::default());
    assert!(error.is_none());
    let n = s.events.len();
    assert_eq!(events, s.events.as_slice().range(0, n - 1).to_buffer());
    assert_eq!(
        triggers,
        [TriggerEvent {
            t: 3 * 4096 + 100,
            channel: 2,
            rising: true
        }]
    );
    assert_eq!(stats.unwrap().trailing_bytes, 1);

    // `inspect` reports it; `inspect --strict` fails naming the file.
    let json = inspect_json(&path, &[]);
    assert_eq!(json["events"], (n - 1) as u64);
    assert_eq!(json["decoder"]["trailing_bytes"], 1);
    assert_eq!(
        warnings(&json),
        ["1 trailing bytes that form no whole word (truncated?)"]
    );
    let out = evshutter([
        OsStr::new("inspect"),
        path.as_os_str(),
        OsStr::new("--strict"),
    ]);
    assert!(!out.status.success());
    let stderr = text(&out.stderr);
    assert!(stderr.contains(&*path.to_string_lossy()), "{stderr}");
    assert!(stderr.contains("trailing bytes"), "{stderr}");

    // The uncut file passes --strict (so the failure above is about the cut).
    let whole = write(dir.path(), "whole.raw", &[EVT3_VGA_HEADER, &bytes]);
    let out = evshutter([
        OsStr::new("inspect"),
        whole.as_os_str(),
        OsStr::new("--strict"),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
}

#[test]
fn truncated_evt3_from_the_encoder_gives_a_prefix_of_the_events() {
    // Encoder output (vectors and all): a cut stream decodes to a prefix of the events.
    let mut events = EventBuffer::new();
    for i in 0..400u32 {
        let t = 1_000 + (i as i64 / 3) * 37;
        events.push((i * 13 % 640) as u16, (i / 9 % 480) as u16, t, i % 5 < 2);
        if i % 50 == 0 {
            for x in 0..30 {
                events.push(200 + x, 100, t, true);
            }
        }
    }
    let mut bytes = Vec::new();
    Evt3Encoder::new()
        .encode(events.as_slice(), &[], &mut bytes)
        .unwrap();
    let mut previous = 0;
    for cut in (1..bytes.len()).step_by(2) {
        let d = evt3(&bytes[..cut], Some(VGA), TimePolicy::Monotonic);
        assert_eq!(d.stats.trailing_bytes, 1);
        let k = d.events.len();
        assert!(k >= previous, "cut {cut}: fewer events than a shorter cut");
        assert_eq!(
            d.events,
            events.as_slice().range(0, k).to_buffer(),
            "cut {cut}"
        );
        previous = k;
    }
    assert_eq!(
        evt3(&bytes, Some(VGA), TimePolicy::Monotonic).events,
        events
    );
}

#[test]
fn truncated_evt2_mid_word_keeps_every_complete_event_and_counts_the_cut() {
    let mut words = vec![w2::time_high(1000)];
    let mut expected = EventBuffer::new();
    for i in 0..50u32 {
        if i == 25 {
            words.push(w2::time_high(1001));
        }
        let th = if i < 25 { 1000 } else { 1001 };
        let ts6 = i % 64;
        words.push(w2::cd(i % 3 == 0, ts6, i * 11, i * 7));
        expected.push(
            (i * 11) as u16,
            (i * 7) as u16,
            (th << 6 | ts6) as i64,
            i % 3 == 0,
        );
    }
    let bytes = bytes32(&words);
    for cut in 0..=bytes.len() {
        let d = evt2(&bytes[..cut], Some(VGA), TimePolicy::Monotonic);
        // Whole CD words in the cut: all words but the leading TIME_HIGH (and the second one).
        let whole_words = cut / 4;
        let complete = match whole_words {
            0 => 0,
            n if n <= 26 => n - 1,
            n => n - 2,
        };
        assert_eq!(
            d.events,
            expected.as_slice().range(0, complete).to_buffer(),
            "cut at byte {cut}"
        );
        assert_eq!(
            d.stats.trailing_bytes,
            (cut % 4) as u64,
            "cut at byte {cut}"
        );
        assert_eq!(d.stats.words, whole_words as u64);
    }

    let dir = tempfile::tempdir().unwrap();
    for lost in 1..=3 {
        let path = write(
            dir.path(),
            &format!("cut{lost}.raw"),
            &[EVT2_VGA_HEADER, &bytes[..bytes.len() - lost]],
        );
        let (events, _, stats, error) = read_until_error(&path, &OpenOptions::default());
        assert!(error.is_none());
        assert_eq!(events, expected.as_slice().range(0, 49).to_buffer());
        assert_eq!(stats.unwrap().trailing_bytes, 4 - lost as u64);
        let out = evshutter([
            OsStr::new("inspect"),
            path.as_os_str(),
            OsStr::new("--strict"),
        ]);
        assert!(!out.status.success());
        assert!(
            text(&out.stderr).contains(&*path.to_string_lossy()),
            "{}",
            text(&out.stderr)
        );
    }
}

#[test]
fn truncated_dat_returns_every_complete_record_then_an_error_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("rec_td.dat");
    let mut events = EventBuffer::new();
    for i in 0..100u16 {
        events.push(i * 3, i * 2, 5_000 + i as i64 * 10, i % 2 == 1);
    }
    let mut w = DatWriter::create(&path, DatKind::Cd, Some(VGA)).unwrap();
    w.write_events(events.as_slice()).unwrap();
    w.finish().unwrap();
    let full = std::fs::read(&path).unwrap();
    std::fs::write(&path, &full[..full.len() - 3]).unwrap();

    let (got, _, stats, error) = read_until_error(&path, &OpenOptions::default());
    assert_eq!(got, events.as_slice().range(0, 99).to_buffer());
    let stats = stats.unwrap();
    assert_eq!(stats.trailing_bytes, 5);
    assert_eq!(stats.cd_events, 99);
    let message = error.expect("a truncated .dat is an error").to_string();
    assert!(message.contains(&*path.to_string_lossy()), "{message}");
    assert!(message.contains("truncated"), "{message}");
    assert!(message.contains("record 99"), "{message}");

    let out = evshutter(["inspect".as_ref(), path.as_os_str()]);
    assert!(!out.status.success());
    let stderr = text(&out.stderr);
    assert!(stderr.contains(&*path.to_string_lossy()), "{stderr}");
    assert!(stderr.contains("truncated"), "{stderr}");
}

#[test]
fn truncated_csv_line_is_an_error_naming_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(
        dir.path(),
        "cut.csv",
        &[b"t,x,y,p\n10,1,2,1\n20,3,4,0\n30,5,6"],
    );
    let (events, _, _, error) = read_until_error(&path, &OpenOptions::default());
    assert_eq!(events.t, [10, 20]);
    let message = error.expect("a cut line is an error").to_string();
    assert!(message.contains(&*path.to_string_lossy()), "{message}");
    assert!(message.contains("line 4"), "{message}");
    assert!(message.contains("columns"), "{message}");
}

// ---------------------------------------------------------------------------------------------
// Random bytes.

/// The workspace's SplitMix64, enough for reproducible garbage.
struct Rng(SplitMix64);

impl Rng {
    fn bytes(&mut self, n: usize) -> Vec<u8> {
        (0..n).map(|_| self.0.next_u64() as u8).collect()
    }
}

#[test]
fn random_bytes_never_panic_and_give_sorted_in_bounds_events() {
    let mut rng = Rng(SplitMix64::new(0xBAD_1B9D7));
    let geometry = Geometry::new(320, 240);
    for len in [1usize, 2, 3, 7, 8, 9, 63, 64, 1000, 4096, 65_537] {
        for round in 0..8 {
            let bytes = rng.bytes(len);
            let decoders: Vec<(&str, Box<dyn StreamDecoder>)> = vec![
                (
                    "evt3",
                    Box::new(Evt3Decoder::new(Some(geometry), TimePolicy::default())),
                ),
                (
                    "evt2",
                    Box::new(Evt2Decoder::new(Some(geometry), TimePolicy::default())),
                ),
                (
                    "evt21-legacy",
                    Box::new(Evt21Decoder::new(
                        Some(geometry),
                        TimePolicy::default(),
                        true,
                    )),
                ),
                (
                    "evt21",
                    Box::new(Evt21Decoder::new(
                        Some(geometry),
                        TimePolicy::default(),
                        false,
                    )),
                ),
            ];
            for (name, mut d) in decoders {
                let mut events = EventBuffer::new();
                let mut triggers = Vec::new();
                d.decode(&bytes, &mut events, &mut triggers);
                d.finish();
                let what = format!("{name}, {len} random bytes, round {round}");
                assert_eq!(events.as_slice().first_unsorted(), None, "{what}");
                assert!(
                    triggers.windows(2).all(|w| w[0].t <= w[1].t),
                    "{what}: triggers unsorted"
                );
                assert!(
                    (0..events.len()).all(|i| geometry.contains(events.x[i], events.y[i])),
                    "{what}: event outside {geometry}"
                );
                assert_eq!(d.stats().cd_events, events.len() as u64, "{what}");
                assert_eq!(d.stats().trigger_events, triggers.len() as u64, "{what}");
            }
        }
    }
}

#[test]
fn random_files_never_panic_the_cli() {
    let mut rng = Rng(SplitMix64::new(0xF11E));
    let dir = tempfile::tempdir().unwrap();
    for (name, len) in [
        ("a.raw", 3usize),
        ("b.evt3", 5001),
        ("c.evt2", 4099),
        ("d.evt21", 777),
        ("e.dat", 600),
        ("f.csv", 300),
    ] {
        let path = write(dir.path(), name, &[&rng.bytes(len)]);
        let out = evshutter([
            OsStr::new("inspect"),
            path.as_os_str(),
            OsStr::new("--json"),
            OsStr::new("--geometry"),
            OsStr::new("640x480"),
        ]);
        let is_stream = name.contains(".evt");
        if is_stream {
            // Any bytes are a valid (if odd) EVT stream: read, with the repairs reported.
            assert!(out.status.success(), "{name}: {}", text(&out.stderr));
            let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
            assert!(json["events"].is_u64(), "{name}: {json}");
            assert!(
                !warnings(&json).is_empty(),
                "{name}: garbage without warnings"
            );
        } else {
            // `.raw` without a header, `.dat` and CSV: a clear error naming the file.
            assert_eq!(out.status.code(), Some(1), "{name}");
            let stderr = text(&out.stderr);
            assert!(
                stderr.contains(name),
                "{name}: error names no file: {stderr}"
            );
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Events before the first time word.

#[test]
fn evt3_events_before_the_first_time_high_are_dropped_and_counted() {
    let words = [
        w3::addr_y(5),
        w3::addr_x(1, true),
        w3::addr_x(2, true),
        w3::time_low(50),
        w3::vect_base_x(10, false),
        w3::vect_12(0b1001),
        w3::vect_8(0b111),
        w3::trigger(1, true),
        w3::time_high(2),
        // The ADDR_Y before the TIME_HIGH was skipped with the rest: the row is unknown.
        w3::addr_x(3, true),
        w3::addr_y(6),
        w3::addr_x(4, false),
    ];
    let bytes = bytes16(&words);
    let d = evt3(&bytes, Some(VGA), TimePolicy::Monotonic);
    assert_eq!(d.stats.words_before_time, 8);
    assert_eq!(d.stats.events_before_time, 2 + 2 + 3);
    assert_eq!(d.stats.events_missing_y, 1);
    assert!(d.triggers.is_empty());
    let mut expected = EventBuffer::new();
    expected.push(4, 6, 2 * 4096, false);
    assert_eq!(d.events, expected);

    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "early.raw", &[EVT3_VGA_HEADER, &bytes]);
    let json = inspect_json(&path, &[]);
    assert_eq!(json["events"], 1);
    let warns = warnings(&json);
    assert!(
        warns.contains(&"7 CD events before the first TIME_HIGH dropped (time unknown)".into()),
        "{warns:?}"
    );
    let out = evshutter(["inspect".as_ref(), path.as_os_str()]);
    assert!(out.status.success());
    assert!(
        text(&out.stdout).contains("warning     7 CD events before the first TIME_HIGH dropped"),
        "{}",
        text(&out.stdout)
    );
}

#[test]
fn evt2_events_before_the_first_time_high_are_dropped_and_counted() {
    let words = [
        w2::cd(true, 1, 1, 1),
        w2::cd(false, 2, 2, 2),
        0xA000_0001, // trigger: time unknown too
        w2::cd(true, 3, 3, 3),
        w2::time_high(10),
        w2::cd(true, 4, 4, 4),
    ];
    let bytes = bytes32(&words);
    let d = evt2(&bytes, Some(VGA), TimePolicy::Monotonic);
    assert_eq!(d.stats.events_before_time, 3);
    assert_eq!(d.stats.words_before_time, 4);
    assert!(d.triggers.is_empty());
    let mut expected = EventBuffer::new();
    expected.push(4, 4, 10 << 6 | 4, true);
    assert_eq!(d.events, expected);

    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "early2.raw", &[EVT2_VGA_HEADER, &bytes]);
    let json = inspect_json(&path, &[]);
    assert_eq!(json["events"], 1);
    assert!(
        warnings(&json)
            .contains(&"3 CD events before the first TIME_HIGH dropped (time unknown)".into()),
        "{json}"
    );
}

// ---------------------------------------------------------------------------------------------
// Headers.

#[test]
fn header_without_end_is_parsed_and_the_binary_follows_it() {
    let header: &[u8] =
        b"% date 2020-09-25 10:00:00\n% evt 3.0\n% geometry 640x480\n% integrator_name   Prophesee\n% serial_number 00ca0009\n";
    let s = evt3_sample();
    let bytes = s.bytes();
    let mut file = header.to_vec();
    file.extend_from_slice(&bytes);
    let parsed = RawHeader::parse(&file);
    assert!(!parsed.has_end);
    assert_eq!(parsed.len, header.len());
    assert_eq!(parsed.get("integrator_name"), Some("Prophesee"));
    assert_eq!(parsed.get("date"), Some("2020-09-25 10:00:00"));
    assert_eq!(parsed.entries.len(), 5);

    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "old.raw", &[&file]);
    let (events, triggers, stats, error) = read_until_error(&path, &OpenOptions::default());
    assert!(error.is_none());
    assert_eq!(events, s.events);
    assert_eq!(triggers.len(), 1);
    let stats = stats.unwrap();
    assert_eq!(stats.words, (bytes.len() / 2) as u64);
    assert!(stats.anomalies().is_empty(), "{:?}", stats.anomalies());
    let json = inspect_json(&path, &["--strict"]);
    assert_eq!(json["format"], "evt3");
    assert_eq!(json["width"], 640);
    assert_eq!(json["height"], 480);

    // EVT 2.0 with the 166-byte-style header of 2020 files (evt + geometry, no format key).
    let header2: &[u8] = b"% date 2020-09-25 10:00:00\n% evt 2.0\n% geometry 640x480\n";
    let words = [w2::time_high(7), w2::cd(true, 5, 639, 479)];
    let path = write(dir.path(), "old2.raw", &[header2, &bytes32(&words)]);
    let (events, _, _, error) = read_until_error(&path, &OpenOptions::default());
    assert!(error.is_none());
    assert_eq!(
        (events.x[0], events.y[0], events.t[0]),
        (639, 479, 7 << 6 | 5)
    );
}

#[test]
fn unknown_format_names_are_errors_listing_the_known_ones() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "s.evt3", &[&bytes16(&[w3::time_high(1)])]);
    let out = evshutter([
        OsStr::new("inspect"),
        path.as_os_str(),
        OsStr::new("--format"),
        OsStr::new("foo"),
    ]);
    assert_eq!(out.status.code(), Some(2), "clap usage errors exit with 2");
    let stderr = text(&out.stderr);
    assert!(stderr.contains("\"foo\""), "{stderr}");
    assert!(
        stderr.contains("known: evt2, evt21, evt21-legacy, evt3, dat, csv"),
        "{stderr}"
    );
    assert!(stderr.contains("--format"), "{stderr}");

    // A header naming an unsupported format: the key and the value are named.
    let path = write(
        dir.path(),
        "histo.raw",
        &[
            b"% format HISTO3D;height=480;width=640;pixelbytes=2\n% end\n",
            &[0u8; 16],
        ],
    );
    let message = open_error(&path, &OpenOptions::default());
    assert!(message.contains(&*path.to_string_lossy()), "{message}");
    assert!(message.contains("`format`"), "{message}");
    assert!(message.contains("HISTO3D"), "{message}");
    let out = evshutter(["inspect".as_ref(), path.as_os_str()]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        text(&out.stderr).contains("HISTO3D"),
        "{}",
        text(&out.stderr)
    );

    // Same for the legacy `evt` key.
    let path = write(dir.path(), "evt4.raw", &[b"% evt 4.0\n% end\n", &[0u8; 4]]);
    let message = open_error(&path, &OpenOptions::default());
    assert!(
        message.contains("`evt`") && message.contains("4.0"),
        "{message}"
    );
}

#[test]
fn headerless_stream_without_format_asks_for_format() {
    let dir = tempfile::tempdir().unwrap();
    let s = evt3_sample();
    let bytes = s.bytes();
    for name in ["stream.bin", "stream", "stream.raw"] {
        let path = write(dir.path(), name, &[&bytes]);
        let message = open_error(&path, &OpenOptions::default());
        assert!(message.contains(&*path.to_string_lossy()), "{message}");
        assert!(message.contains("pass --format"), "{message}");
        let out = evshutter(["inspect".as_ref(), path.as_os_str()]);
        assert_eq!(out.status.code(), Some(1));
        assert!(text(&out.stderr).contains("--format"));

        // With --format it reads.
        let options = OpenOptions {
            format: Some(EventFormat::Evt3),
            geometry: Some(VGA),
            ..OpenOptions::default()
        };
        let (events, _, _, error) = read_until_error(&path, &options);
        assert!(error.is_none());
        assert_eq!(events, s.events);
    }
}

#[test]
fn geometry_conflict_between_header_and_option_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(
        dir.path(),
        "hd.raw",
        &[
            b"% format EVT3;height=720;width=1280\n% end\n",
            &bytes16(&[w3::time_high(1)]),
        ],
    );
    let options = OpenOptions {
        geometry: Some(VGA),
        ..OpenOptions::default()
    };
    let message = open_error(&path, &options);
    assert!(message.contains(&*path.to_string_lossy()), "{message}");
    assert!(
        message.contains("1280x720") && message.contains("640x480"),
        "{message}"
    );
    let out = evshutter([
        OsStr::new("inspect"),
        path.as_os_str(),
        OsStr::new("--geometry"),
        OsStr::new("640x480"),
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        text(&out.stderr).contains("1280x720"),
        "{}",
        text(&out.stderr)
    );
    // Agreeing geometry is fine.
    let same = OpenOptions {
        geometry: Some(Geometry::new(1280, 720)),
        ..OpenOptions::default()
    };
    assert!(EventReader::open(&path, &same).is_ok());

    // `.dat`: `% Width` / `% Height` against --geometry.
    let dat = dir.path().join("g.dat");
    let mut w = DatWriter::create(&dat, DatKind::Cd, Some(VGA)).unwrap();
    let mut one = EventBuffer::new();
    one.push(1, 1, 1, true);
    w.write_events(one.as_slice()).unwrap();
    w.finish().unwrap();
    let options = OpenOptions {
        geometry: Some(Geometry::new(320, 240)),
        ..OpenOptions::default()
    };
    let message = open_error(&dat, &options);
    assert!(message.contains(&*dat.to_string_lossy()), "{message}");
    assert!(
        message.contains("640x480") && message.contains("320x240"),
        "{message}"
    );
}

// ---------------------------------------------------------------------------------------------
// Empty files.

#[test]
fn empty_files_are_errors_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    for name in [
        "empty.raw",
        "empty.evt3",
        "empty.evt2",
        "empty.dat",
        "empty.csv",
    ] {
        let path = write(dir.path(), name, &[]);
        let message = open_error(&path, &OpenOptions::default());
        assert!(message.contains(&*path.to_string_lossy()), "{message}");
        assert!(message.contains("empty"), "{name}: {message}");
        let out = evshutter(["inspect".as_ref(), path.as_os_str()]);
        assert_eq!(out.status.code(), Some(1), "{name}");
        let stderr = text(&out.stderr);
        assert!(
            stderr.contains(name) && stderr.contains("empty"),
            "{stderr}"
        );
    }
    // A header and nothing else is a valid, empty recording (not an error).
    let path = write(dir.path(), "header_only.raw", &[EVT3_VGA_HEADER]);
    let json = inspect_json(&path, &["--strict"]);
    assert_eq!(json["events"], 0);
}

// ---------------------------------------------------------------------------------------------
// Coordinates outside the geometry.

#[test]
fn decoders_drop_and_count_events_outside_the_geometry() {
    let words = [
        w3::time_high(1),
        w3::addr_y(479),
        w3::addr_x(639, true),  // kept
        w3::addr_x(640, true),  // x out
        w3::addr_x(2047, true), // x out
        w3::addr_y(480),
        w3::addr_x(5, false), // y out
        w3::vect_base_x(0, true),
        w3::vect_12(0b111), // y out: 3
        w3::addr_y(10),
        w3::vect_base_x(630, true),
        w3::vect_12(0xFFF), // 630..=641: 10 kept, 2 out
        w3::vect_8(0xFF),   // 642..=649: 8 out
    ];
    let bytes = bytes16(&words);
    let d = evt3(&bytes, Some(VGA), TimePolicy::Monotonic);
    assert_eq!(d.stats.out_of_bounds_events, 2 + 1 + 3 + 2 + 8);
    assert_eq!(d.events.len(), 11);
    assert_eq!(d.events.x[1..], (630..640).collect::<Vec<u16>>()[..]);
    assert!(d.stats.lost_data());
    // Without a geometry the 2048 × 2048 address space is the limit: all kept.
    let d = evt3(&bytes, None, TimePolicy::Monotonic);
    assert_eq!(d.stats.out_of_bounds_events, 0);
    assert_eq!(d.events.len(), 11 + 16);

    let words2 = [
        w2::time_high(1),
        w2::cd(true, 0, 639, 479),
        w2::cd(true, 0, 640, 0),
        w2::cd(true, 0, 0, 480),
    ];
    let d = evt2(&bytes32(&words2), Some(VGA), TimePolicy::Monotonic);
    assert_eq!(d.stats.out_of_bounds_events, 2);
    assert_eq!(
        (d.events.x.clone(), d.events.y.clone()),
        (vec![639], vec![479])
    );

    // EVT 2.1: a vector word that crosses the right edge keeps only the pixels inside.
    for legacy in [true, false] {
        let mut bytes = Vec::new();
        let mut push = |head: u32, mask: u32| {
            let (a, b) = if legacy { (head, mask) } else { (mask, head) };
            bytes.extend_from_slice(&a.to_le_bytes());
            bytes.extend_from_slice(&b.to_le_bytes());
        };
        push(w2::time_high(1), 0);
        push(w2::cd(true, 3, 630, 5), u32::MAX); // 630..=661: 10 kept, 22 out
        push(w2::cd(false, 3, 0, 480), 0b1011); // y out: 3
        let d = decode_with(
            Evt21Decoder::new(Some(VGA), TimePolicy::Monotonic, legacy),
            &bytes,
        );
        assert_eq!(d.stats.out_of_bounds_events, 22 + 3, "legacy {legacy}");
        assert_eq!(
            d.events.x,
            (630..640).collect::<Vec<u16>>(),
            "legacy {legacy}"
        );
    }

    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "oob.raw", &[EVT3_VGA_HEADER, &bytes]);
    let json = inspect_json(&path, &[]);
    assert_eq!(json["events"], 11);
    assert!(
        warnings(&json).contains(&"16 CD events outside the geometry dropped".into()),
        "{json}"
    );
    let out = evshutter([
        OsStr::new("inspect"),
        path.as_os_str(),
        OsStr::new("--strict"),
    ]);
    assert!(!out.status.success());
}

#[test]
fn event_writer_refuses_events_outside_the_geometry_naming_index_and_pixel() {
    let dir = tempfile::tempdir().unwrap();
    let mut good = EventBuffer::new();
    for i in 0..5 {
        good.push(i, i, 10 + i as i64, true);
    }
    let mut bad = EventBuffer::new();
    bad.push(1, 1, 100, true);
    bad.push(700, 10, 101, false);
    for (name, format) in [
        ("o.raw", EventFormat::Evt3),
        ("o.evt2", EventFormat::Evt2),
        ("o.evt21", EventFormat::Evt21 { legacy: true }),
        ("o.dat", EventFormat::Dat),
        ("o.csv", EventFormat::Csv),
    ] {
        let path = dir.path().join(name);
        let mut w = EventWriter::create(&path, format, Some(VGA), None).unwrap();
        w.write(good.as_slice(), &[]).unwrap();
        let message = w.write(bad.as_slice(), &[]).unwrap_err().to_string();
        assert!(message.contains(&*path.to_string_lossy()), "{message}");
        assert!(message.contains("event 6"), "{name}: {message}");
        assert!(message.contains("(700, 10)"), "{name}: {message}");
        assert!(message.contains("640x480"), "{name}: {message}");
    }
}

// ---------------------------------------------------------------------------------------------
// EVT 3.0 state errors.

#[test]
fn evt3_vectors_without_vect_base_x_are_dropped_and_counted() {
    let words = [
        w3::time_high(1),
        w3::addr_y(3),
        w3::vect_12(0xFFF),
        w3::vect_8(0x0F),
        w3::vect_base_x(20, true),
        w3::vect_8(0b101),
    ];
    let bytes = bytes16(&words);
    let d = evt3(&bytes, Some(VGA), TimePolicy::Monotonic);
    assert_eq!(d.stats.events_missing_base, 12 + 4);
    assert_eq!(d.events.x, [20, 22]);
    assert_eq!(d.events.y, [3, 3]);
    assert_eq!(d.events.on, [true, true]);
    assert!(d.stats.lost_data());
    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "nobase.raw", &[EVT3_VGA_HEADER, &bytes]);
    let json = inspect_json(&path, &[]);
    assert!(
        warnings(&json)
            .contains(&"16 CD events in vector words without VECT_BASE_X dropped".into()),
        "{json}"
    );
}

#[test]
fn evt3_addr_x_before_any_addr_y_is_dropped_and_counted() {
    let words = [
        w3::time_high(1),
        w3::addr_x(1, true),
        w3::addr_x(2, true),
        w3::vect_base_x(40, false),
        w3::vect_12(0b111),
        w3::addr_y(9),
        w3::addr_x(3, false),
    ];
    let bytes = bytes16(&words);
    let d = evt3(&bytes, Some(VGA), TimePolicy::Monotonic);
    assert_eq!(d.stats.events_missing_y, 2 + 3);
    let mut expected = EventBuffer::new();
    expected.push(3, 9, 4096, false);
    assert_eq!(d.events, expected);
    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "noy.raw", &[EVT3_VGA_HEADER, &bytes]);
    let json = inspect_json(&path, &[]);
    assert!(
        warnings(&json).contains(&"5 CD events without a preceding EVT_ADDR_Y dropped".into()),
        "{json}"
    );
}

// ---------------------------------------------------------------------------------------------
// Time.

/// The pattern of real EVK3/EVK4 streams: TIME_LOW steps back by 11 µs after a repeated
/// TIME_HIGH (expelliarmus `evt3_sample.raw`: TH=2861, TL=811, then TL=800).
fn regression_stream() -> Vec<u8> {
    bytes16(&[
        w3::time_high(2861),
        w3::time_low(811),
        w3::addr_y(5),
        w3::addr_x(1, true),
        w3::time_high(2861),
        w3::time_low(800),
        w3::addr_x(2, true),
        w3::trigger(3, false),
        w3::time_low(809),
        w3::addr_x(3, true),
        w3::time_low(812),
        w3::addr_x(4, true),
    ])
}

#[test]
fn evt3_small_backward_steps_are_held_monotonic_and_counted() {
    let base = 2861 * 4096;
    let bytes = regression_stream();
    let d = evt3(&bytes, Some(VGA), TimePolicy::Monotonic);
    assert_eq!(d.events.t, [base + 811, base + 811, base + 811, base + 812]);
    assert_eq!(d.triggers[0].t, base + 811);
    assert_eq!(d.stats.time_regressions, 2);
    assert_eq!(d.stats.max_time_regression_us, 11);
    assert_eq!(d.stats.time_wraps, 0, "a small step back is not a wrap");

    let raw = evt3(&bytes, Some(VGA), TimePolicy::Raw);
    assert_eq!(
        raw.events.t,
        [base + 811, base + 800, base + 809, base + 812]
    );
    assert_eq!(raw.triggers[0].t, base + 800);
    assert_eq!(
        raw.stats, d.stats,
        "the counters do not depend on the policy"
    );
    assert_eq!(
        (raw.events.x.clone(), raw.events.on.clone()),
        (d.events.x.clone(), d.events.on.clone())
    );

    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "back.raw", &[EVT3_VGA_HEADER, &bytes]);
    let json = inspect_json(&path, &[]);
    assert_eq!(json["t_first_us"], base + 811);
    assert_eq!(json["t_last_us"], base + 812);
    assert_eq!(json["sum_t_us"], 3 * (base + 811) + base + 812);
    assert_eq!(json["decoder"]["time_regressions"], 2);
    assert_eq!(json["decoder"]["max_time_regression_us"], 11);
    assert_eq!(
        warnings(&json),
        ["2 time words stepped backwards (largest step 11 µs)"]
    );
    let raw_json = inspect_json(&path, &["--raw-time"]);
    assert_eq!(raw_json["sum_t_us"], 4 * base + 811 + 800 + 809 + 812);
    assert_eq!(raw_json["decoder"]["time_regressions"], 2);
    // The library API agrees with the CLI.
    let report = inspect_file(
        &path,
        &OpenOptions {
            time_policy: TimePolicy::Raw,
            ..OpenOptions::default()
        },
        None,
    )
    .unwrap();
    assert_eq!(
        report.summary.sum_t_us,
        (4 * base + 811 + 800 + 809 + 812) as i128
    );
}

#[test]
fn evt3_backward_time_high_below_the_wrap_threshold_is_held_not_unrolled() {
    let bytes = bytes16(&[
        w3::time_high(1000),
        w3::time_low(7),
        w3::addr_y(1),
        w3::addr_x(1, true),
        w3::time_high(100), // back by 900 units: not a wrap (threshold 2048)
        w3::time_low(3),
        w3::addr_x(2, true),
        w3::time_high(1000),
        w3::time_low(9),
        w3::addr_x(3, true),
    ]);
    let d = evt3(&bytes, None, TimePolicy::Monotonic);
    let t0 = 1000 * 4096 + 7;
    assert_eq!(d.events.t, [t0, t0, 1000 * 4096 + 9]);
    assert_eq!(d.stats.time_wraps, 0);
    // The TIME_HIGH and TIME_LOW of the step, and the TIME_HIGH back to 1000 (which resets
    // TIME_LOW to 0, below the 7 already reached).
    assert_eq!(d.stats.time_regressions, 3);
    assert_eq!(d.stats.max_time_regression_us, t0 - 100 * 4096);
    let raw = evt3(&bytes, None, TimePolicy::Raw);
    assert_eq!(raw.events.t, [t0, 100 * 4096 + 3, 1000 * 4096 + 9]);
}

#[test]
fn evt3_24_bit_wraps_are_unrolled() {
    let period = 1i64 << 24;
    let bytes = bytes16(&[
        w3::time_high(4095),
        w3::time_low(4000),
        w3::addr_y(2),
        w3::addr_x(1, true),
        w3::time_high(0), // wrap 1
        w3::time_low(5),
        w3::addr_x(2, true),
        w3::time_high(0), // repeated: no wrap
        w3::addr_x(3, true),
        w3::time_high(2047), // forward
        w3::time_high(4094), // forward
        w3::time_high(2046), // back by exactly 2048: wrap 2
        w3::time_low(1),
        w3::addr_x(4, true),
        w3::trigger(0, true),
    ]);
    let d = evt3(&bytes, Some(VGA), TimePolicy::Monotonic);
    assert_eq!(d.stats.time_wraps, 2);
    assert_eq!(d.stats.time_regressions, 0);
    assert_eq!(
        d.events.t,
        [
            4095 * 4096 + 4000,
            period + 5,
            period + 5,
            2 * period + 2046 * 4096 + 1
        ]
    );
    assert_eq!(d.triggers[0].t, 2 * period + 2046 * 4096 + 1);
    // The counters and times are the same for any split of the bytes.
    for split in 1..bytes.len() {
        let mut dec = Evt3Decoder::new(Some(VGA), TimePolicy::Monotonic);
        let (mut ev, mut tr) = (EventBuffer::new(), Vec::new());
        dec.decode(&bytes[..split], &mut ev, &mut tr);
        dec.decode(&bytes[split..], &mut ev, &mut tr);
        dec.finish();
        assert_eq!((&ev, &tr, dec.stats()), (&d.events, &d.triggers, &d.stats));
    }
}

#[test]
fn evt2_34_bit_wraps_are_unrolled() {
    let period = 1i64 << 34;
    let max_high = 0x0FFF_FFFF;
    let words = [
        w2::time_high(max_high),
        w2::cd(true, 63, 1, 1),
        w2::time_high(0), // wrap 1
        w2::cd(true, 1, 2, 2),
        0xA000_0000 | 9 << 22 | 4 << 8 | 1, // rising trigger on channel 4, ts6 = 9
        w2::time_high(max_high - 100),      // forward within the period
        w2::cd(false, 2, 3, 3),
        w2::time_high(50), // back by nearly a period (≥ MaxTimestamp − 10 000 µs): wrap 2
        w2::cd(false, 3, 4, 4),
    ];
    let bytes = bytes32(&words);
    let d = evt2(&bytes, Some(VGA), TimePolicy::Monotonic);
    assert_eq!(d.stats.time_wraps, 2);
    assert_eq!(d.stats.time_regressions, 0);
    assert_eq!(
        d.events.t,
        [
            period - 1,
            period + 1,
            period + ((max_high as i64 - 100) << 6) + 2,
            2 * period + (50 << 6) + 3,
        ]
    );
    assert_eq!(
        d.triggers,
        [TriggerEvent {
            t: period + 9,
            channel: 4,
            rising: true
        }]
    );

    // A large backward step that is not close to a whole period is not a wrap: held and counted.
    let words = [
        w2::time_high(1 << 27),
        w2::cd(true, 0, 1, 1),
        w2::time_high(5),
        w2::cd(true, 0, 2, 2),
    ];
    let d = evt2(&bytes32(&words), None, TimePolicy::Monotonic);
    assert_eq!(d.stats.time_wraps, 0);
    assert_eq!(d.stats.time_regressions, 1);
    assert_eq!(d.events.t, [1i64 << 33, 1 << 33]);
    assert_eq!(d.stats.max_time_regression_us, (1i64 << 33) - (5 << 6));
    let raw = evt2(&bytes32(&words), None, TimePolicy::Raw);
    assert_eq!(raw.events.t, [1i64 << 33, 5 << 6]);

    // EVT 2.1 shares the clock.
    for legacy in [true, false] {
        let mut bytes = Vec::new();
        for (head, mask) in [
            (w2::time_high(max_high), 0),
            (w2::cd(true, 60, 8, 9), 0b11),
            (w2::time_high(0), 0),
            (w2::cd(true, 4, 8, 9), 0b1),
        ] {
            let (a, b): (u32, u32) = if legacy { (head, mask) } else { (mask, head) };
            bytes.extend_from_slice(&a.to_le_bytes());
            bytes.extend_from_slice(&b.to_le_bytes());
        }
        let d = decode_with(
            Evt21Decoder::new(Some(VGA), TimePolicy::Monotonic, legacy),
            &bytes,
        );
        assert_eq!(d.stats.time_wraps, 1);
        assert_eq!(d.events.t, [period - 4, period - 4, period + 4]);
        assert_eq!(d.events.x, [8, 9, 8]);
    }
}

#[test]
fn dat_record_outside_the_header_geometry_is_an_error_naming_field_and_value() {
    let dir = tempfile::tempdir().unwrap();
    let record = |ts: u32, x: u32, y: u32, p: u32| {
        let mut r = ts.to_le_bytes().to_vec();
        r.extend_from_slice(&(x | y << 14 | p << 28).to_le_bytes());
        r
    };
    let path = write(
        dir.path(),
        "wide_td.dat",
        &[
            b"% Version 2\n% Width 640\n% Height 480\n",
            &[12, 8],
            &record(5, 639, 479, 1),
            &record(6, 700, 10, 0),
            &record(7, 1, 1, 0),
        ],
    );
    let (events, _, stats, error) = read_until_error(&path, &OpenOptions::default());
    assert_eq!((events.x.clone(), events.y.clone()), (vec![639], vec![479]));
    assert_eq!(stats.unwrap().cd_events, 1);
    let message = error
        .expect("a record outside the geometry is an error")
        .to_string();
    assert!(message.contains(&*path.to_string_lossy()), "{message}");
    assert!(message.contains("x = \"700\""), "{message}");
    assert!(message.contains("640x480"), "{message}");
    assert!(message.contains("record 1"), "{message}");
}

#[test]
fn convert_of_a_damaged_stream_warns_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let s = evt3_sample();
    let bytes = s.bytes();
    let input = write(
        dir.path(),
        "in.raw",
        &[EVT3_VGA_HEADER, &bytes[..bytes.len() - 1]],
    );
    let output = dir.path().join("out.evt2");
    let out = evshutter([OsStr::new("convert"), input.as_os_str(), output.as_os_str()]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let stderr = text(&out.stderr);
    assert!(
        stderr.contains(&*input.to_string_lossy()) && stderr.contains("trailing bytes"),
        "{stderr}"
    );
    // What was converted is exactly the complete events.
    let (events, _, _, error) = read_until_error(&output, &OpenOptions::default());
    assert!(error.is_none());
    assert_eq!(
        events,
        s.events.as_slice().range(0, s.events.len() - 1).to_buffer()
    );

    // An unknown output format is a usage error listing the known names.
    let out = evshutter([
        OsStr::new("convert"),
        input.as_os_str(),
        output.as_os_str(),
        OsStr::new("--to"),
        OsStr::new("histo3d"),
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out.stderr).contains("known: evt2, evt21, evt21-legacy, evt3, dat, csv"),
        "{}",
        text(&out.stderr)
    );
}

/// The benchmark and preview commands name the bad argument and its value, and never panic
/// (a zero-sized synthetic scene used to).
#[test]
fn bench_and_preview_arguments_are_checked() {
    for (args, want) in [
        (
            &["bench-preview", "--width", "0", "--seconds", "1"][..],
            "--width 0",
        ),
        (&["bench-correct", "--height", "5"][..], "--height 5"),
        (
            &["bench-preview", "--workers", "0", "--seconds", "1"][..],
            "--workers 0",
        ),
        (
            &["bench-preview", "--methods", "bogus", "--seconds", "1"][..],
            "bogus",
        ),
        (
            &["preview", "--mock", "/nonexistent-seq"][..],
            "/nonexistent-seq",
        ),
        (
            &["preview", "--mock", "/nonexistent-seq", "--method", "bogus"][..],
            "bogus",
        ),
    ] {
        let out = evshutter(args);
        assert!(!out.status.success(), "{args:?} succeeded");
        let err = text(&out.stderr);
        assert!(err.contains(want), "{args:?}: {err}");
    }
}
