//! The EVK4 driver against the emulated camera: the exact register writes of every sequence
//! (literal values from the reference notes, `prophesee-usb.md` §3–§5), refusals, and
//! streaming with faults. Streams are synthetic here (no shared data needed); the recorded
//! VGA stream is exercised through the recorder in the root crate's tests.
use std::path::Path;
use std::time::{Duration, Instant};

use evshutter_mock::prophesee::{EmulatedCamera, EmulatedConfig, EmulatedPacing, UsbFaults};
use evshutter_mock::ChunkedStream;
use evshutter_rig::device::{
    Acquisition, DeviceError, EventCamera, EventSettings, EventStream, TransferSettings,
};
use evshutter_rig::events::{EventBuffer, TriggerEvent};
use evshutter_rig::formats::evt3::{Evt3Decoder, Evt3Encoder};
use evshutter_rig::formats::{StreamDecoder, StreamEncoder, TimePolicy};
use evshutter_rig::prophesee::{CameraOptions, PropheseeCamera, Roi, Step};

fn w(addr: u32, value: u32) -> Step {
    Step::Write { addr, value }
}

fn wait(us: u32) -> Step {
    Step::Wait { us }
}

/// A synthetic EVT 3.0 stream: rows of events every µs and a trigger pair every 100 µs.
fn synthetic(n_us: i64) -> (Vec<u8>, EventBuffer, Vec<TriggerEvent>) {
    let mut events = EventBuffer::new();
    let mut triggers = Vec::new();
    for t in 0..n_us {
        let t = 1_000 + t;
        let y = (t * 7 % 720) as u16;
        for k in 0..6u16 {
            events.push(((t * 13 + k as i64 * 3) % 1280) as u16, y, t, k % 2 == 0);
        }
        if t % 100 == 0 {
            triggers.push(TriggerEvent {
                t,
                channel: 0,
                rising: t % 200 == 0,
            });
        }
    }
    let mut bytes = Vec::new();
    Evt3Encoder::new()
        .encode(events.as_slice(), &triggers, &mut bytes)
        .unwrap();
    (bytes, events, triggers)
}

fn emulated(bytes: Vec<u8>, chunk: usize, config: EmulatedConfig) -> EmulatedCamera {
    let stream = ChunkedStream::fixed_size(Path::new("synthetic.evt3"), bytes, chunk, 0);
    EmulatedCamera::new(stream, config)
}

fn plain() -> EmulatedCamera {
    emulated(synthetic(100).0, 4096, EmulatedConfig::default())
}

fn open(cam: &EmulatedCamera, options: CameraOptions) -> Result<PropheseeCamera, DeviceError> {
    PropheseeCamera::open(cam.transport(), "emulated", options)
}

/// `roi_ctrl` after open: the stopped word with OpenEB's ROI enable fields (roi_td_en, ROI
/// mode, px_td_rstn, shadow trigger) set.
const ROI_CTRL_OPENED: u32 = 0xF000_5462;

// §3 "ISSD stop" as OpenEB's `issd_evk3_imx636_stop`: 0x0004 bit 10 and 0x9008 bit 0 are field
// writes, so the words written are what the registers held (`roi`, `time_base`) with that bit
// cleared.
fn stop_seq_from(roi: u32, time_base: u32) -> Vec<Step> {
    vec![
        w(0x0004, roi & !0x400),
        w(0x002C, 0x0022_C324),
        w(0x9028, 0x2),
        wait(1_000),
        w(0x9008, time_base & !1),
        w(0xB000, 0x2F8),
        wait(300),
    ]
}

fn stop_seq() -> Vec<Step> {
    stop_seq_from(ROI_CTRL_OPENED, 0x645)
}

// §3 "ISSD start" (internal clock), OpenEB's field writes of 0x9008 bit 0 and 0x0004 bit 10.
fn start_seq() -> Vec<Step> {
    vec![
        w(0xB000, 0x2F9),
        w(0x9028, 0),
        w(0x9008, 0x645),
        w(0x002C, 0x0022_C724),
        w(0x0004, ROI_CTRL_OPENED),
    ]
}

/// The factory bias words written back at close (emulated defaults unless a test sets them).
fn restore_seq(factory: [u8; 6]) -> Vec<Step> {
    [0x1004, 0x100C, 0x1010, 0x1014, 0x1018, 0x1020]
        .into_iter()
        .zip(factory)
        .map(|(a, b)| w(a, 0x11A1_0000 | b as u32))
        .collect()
}

/// The emulated camera's factory bytes (the bias table's defaults).
const DEFAULT_FACTORY: [u8; 6] = [0x53, 0x00, 0x66, 0x4D, 0x49, 0x14];

/// §3 "ISSD destroy" (the analog part, then the digital part), in the notation of
/// [`PUBLISHED_ISSD_INIT`], written out independently of the driver's table.
const PUBLISHED_ISSD_DESTROY: &str = "
    W 70 400008; W 6C EE47114; D 500; W A00C 20400; D 500; W A010 8068; D 200; W 1104 0;
    D 200; W A020 50; D 200; W A004 B0500; D 200; W A008 2404; D 200; W A000 B0500;
    W B044 0; W B004 A; W B040 E; W B0C8 0; W B040 6; W B040 4; W 0 4F006442; W 0 F006442;
    W B8 401; W B8 400; W B07C 0;
";

fn destroy_seq() -> Vec<Step> {
    published_steps(PUBLISHED_ISSD_DESTROY)
}

// §3 "ISSD init": steps 1–4 with OpenEB's waits, then the listed MIPI/PLL writes.
/// §3 "ISSD init" as OpenEB publishes it for the EVK4 (`imx636_evk3_issd.h`; the notes quote
/// part of it), written out independently of the driver's table: `W addr value` (hex) and
/// `D µs`.
const PUBLISHED_ISSD_INIT: &str = "
    W 1C 1; D 1000000; W 400004 1; D 500000; W 400004 0; D 1000000; W B000 158; D 300;
    W B044 0; W B004 A; W B040 0; W B0C8 0; W B040 0; W B040 0; W 0 4F006442;
    W 0 F006442; W B8 400; W B8 400; W B07C 0; W B074 2; W B078 A0; W C0 110; W C0 210;
    W B120 1; W E120 0; W B068 4; W B07C 1; D 10; W B07C 3; D 1000; W B8 401; W B8 409;
    W 0 4F006442; W 0 4F00644A; W B080 77; W B084 F; W B088 37; W B08C 37; W B090 DF;
    W B094 57; W B098 37; W B09C 67; W B0A0 37; W B0A4 2F; W B0AC 28; W B0CC 1;
    W B000 2F8; W B004 8A; W B01C 30; W B020 2000; W B02C FF; W B030 3E80; W B028 FA0;
    W A000 B0501; D 200; W A008 2405; D 200; W A004 B0501; D 200; W A020 150; D 200;
    W B040 7; W B064 6; W B040 F; D 100; W B004 8A; D 200; W B0C8 3; D 200; W B044 1;
    W B000 2F9; W 7008 1; W 7000 70001; W 8000 1E085; W 9008 644; W 4 F0005042;
    W 18 200; W 1014 11A1504D; W 9004 0; D 1000; W 9000 200;
";

fn init_seq() -> Vec<Step> {
    published_steps(PUBLISHED_ISSD_INIT)
}

/// The steps of a table in the notation of [`PUBLISHED_ISSD_INIT`].
fn published_steps(table: &str) -> Vec<Step> {
    table
        .split(';')
        .map(str::trim)
        .filter(|op| !op.is_empty())
        .map(|op| {
            let f: Vec<&str> = op.split_whitespace().collect();
            match f[..] {
                ["W", a, v] => w(
                    u32::from_str_radix(a, 16).unwrap(),
                    u32::from_str_radix(v, 16).unwrap(),
                ),
                ["D", us] => wait(us.parse().unwrap()),
                _ => panic!("bad table entry {op:?}"),
            }
        })
        .collect()
}

#[test]
fn init_holds_every_write_the_notes_quote_in_their_order() {
    // The writes §3 names among the ~60 of the MIPI/PLL setup, in the notes' order.
    let quoted = [
        w(0x001C, 1),
        w(0x400004, 1),
        w(0x400004, 0),
        w(0xB000, 0x158),
        w(0xB020, 0x2000),
        w(0xB030, 0x3E80),
        w(0xB028, 0xFA0),
        w(0xB000, 0x2F9),
        w(0x7008, 1),
        w(0x7000, 0x0007_0001),
        w(0x8000, 0x0001_E085),
        w(0x9008, 0x644),
        w(0x0004, 0xF000_5042),
        w(0x0018, 0x200),
        w(0x1014, 0x11A1_504D),
        w(0x9004, 0),
        w(0x9000, 0x200),
    ];
    let init = init_seq();
    let mut at = 0;
    for q in quoted {
        let found = init[at..].iter().position(|s| *s == q);
        at += found.unwrap_or_else(|| panic!("{q:?} missing after step {at}")) + 1;
    }
    assert_eq!(
        init.iter()
            .filter(|s| matches!(s, Step::Write { .. }))
            .count(),
        67
    );
}

// §5 "ERC": the limit as OpenEB's `Gen41Erc::enable` writes it (None: off).
fn erc_rate_seq(target: Option<u32>) -> Vec<Step> {
    let mut s = Vec::new();
    if let Some(n) = target {
        s.push(w(0x600C, n));
    }
    s.push(w(0x6050, target.is_some() as u32));
    s
}

// OpenEB's `Gen41Erc::initialize` on registers that start at 0: 0x6000 bits 1:0 = 0, delay
// FIFO, period, target, erc_enable = 0b011, LUT with 0x602C bit 0 set then cleared, t_drop
// LUT, t/h/v dropping off, 0x6000 bits 1:0 = 1; then the limit.
fn erc_init_seq(target: Option<u32>) -> Vec<Step> {
    let mut s = vec![
        w(0x6000, 0),
        w(0x6004, 1),
        w(0x6008, 200),
        w(0x600C, target.unwrap_or(640_000)),
        w(0x6028, 0b011),
        w(0x602C, 1),
    ];
    for i in 0..230 {
        s.push(w(0x6800 + 4 * i, 0x0808_0808));
    }
    s.push(w(0x602C, 0));
    for i in 0..256 {
        s.push(w(0x6400 + 4 * i, ((2 * i + 1) << 16) | (2 * i)));
    }
    s.extend([w(0x6050, 0), w(0x6060, 0), w(0x6070, 0), w(0x6000, 1)]);
    s.extend(erc_rate_seq(target));
    s
}

/// ROI mask words for a window, written as the NOT of the kept lines (OpenEB's convention),
/// computed bit by bit here, independently of the driver's table code.
fn roi_seq(
    x: std::ops::RangeInclusive<u32>,
    y: std::ops::RangeInclusive<u32>,
    ctrl: u32,
) -> Vec<Step> {
    let mut s = Vec::new();
    for i in 0..40u32 {
        let mut kept = 0u32;
        for b in 0..32 {
            if x.contains(&(32 * i + b)) {
                kept |= 1 << b;
            }
        }
        s.push(w(0x2000 + 4 * i, !kept));
    }
    for i in 0..23u32 {
        let mut kept = 0u32;
        for b in 0..32 {
            if y.contains(&(32 * i + b)) {
                kept |= 1 << b;
            }
        }
        let v = if i == 22 { !kept | 0xFFFF_0000 } else { !kept };
        s.push(w(0x4000 + 4 * i, v));
    }
    s.push(w(0x0004, ctrl));
    s
}

#[test]
fn open_sends_the_notes_sequences_in_order() {
    let config = EmulatedConfig {
        factory_biases: vec![("fo", 0x50), ("diff_on", 0x70)],
        ..EmulatedConfig::default()
    };
    let cam = emulated(synthetic(10).0, 4096, config);
    let mut settings = EventSettings::default();
    settings.biases.insert("bias_diff_on".into(), 10);
    settings.event_rate_limit = Some(20_000_000);
    let options = CameraOptions {
        settings,
        ..CameraOptions::default()
    };
    let dev = open(&cam, options).unwrap();
    let mut expected = stop_seq_from(0xF000_5042, 0x644);
    expected.extend(destroy_seq());
    expected.extend(init_seq());
    // Filters: AFK bypassed, STC disabled and bypassed with OpenEB's 0b101 (§5).
    expected.extend([w(0xC000, 0b101), w(0xD004, 0), w(0xD000, 0b101)]);
    expected.extend(erc_init_seq(Some(4_000)));
    expected.push(w(0x7004, 0xC5FF));
    // Biases: factory byte + offset, in register order, with BIAS_CONF 0x11A10000 (§4).
    expected.extend([
        w(0x1004, 0x11A1_0050),
        w(0x100C, 0x11A1_0000),
        w(0x1010, 0x11A1_007A),
        w(0x1014, 0x11A1_004D),
        w(0x1018, 0x11A1_0049),
        w(0x1020, 0x11A1_0014),
    ]);
    expected.extend(roi_seq(0..=1279, 0..=719, ROI_CTRL_OPENED));
    expected.extend((0..64).map(|i| w(0x9100 + 4 * i, 0)));
    let log = cam.log();
    assert_eq!(log.len(), expected.len());
    for (i, (got, want)) in log.iter().zip(&expected).enumerate() {
        assert_eq!(got, want, "step {i}");
    }
    // Chip check before anything is written; the field writes' reads; the factory biases
    // after the reset (ISSD init) and ERC, as OpenEB reads them.
    assert_eq!(
        cam.reads(),
        [
            0x0014, 0xF128, 0x0004, 0x9008, 0x6000, 0x6004, 0x6008, 0x6028, 0x602C, 0x602C, 0x6050,
            0x6060, 0x6070, 0x6000, 0x6050, 0x1004, 0x100C, 0x1010, 0x1014, 0x1018, 0x1020, 0x0004
        ]
    );
    assert_eq!(dev.info().serial, "00004A2F");
    assert_eq!(dev.info().system_id, Some(0x31));
    assert_eq!(dev.identity().release_version, Some(0x30901));
    assert_eq!(
        dev.identity().compatible,
        ["psee,ccam5_imx636", "psee,ccam5_gen42"]
    );
    assert_eq!(dev.factory_biases()["diff_on"], 0x70);
    assert_eq!(dev.bias_values()["diff_on"], 0x7A);
    assert_eq!(dev.settings().biases.get("diff_on"), Some(&10));
    assert!(!cam.is_streaming());
}

#[test]
fn start_stop_and_close_leave_the_camera_stopped() {
    let cam = plain();
    let mut dev = open(&cam, CameraOptions::default()).unwrap();
    cam.take_log();
    dev.start().unwrap();
    assert_eq!(cam.take_log(), start_seq());
    assert!(cam.is_streaming() && dev.is_running());
    dev.stop().unwrap();
    assert_eq!(cam.take_log(), stop_seq());
    assert!(!cam.is_streaming());
    dev.start().unwrap();
    cam.take_log();
    drop(dev);
    let mut expected = stop_seq();
    expected.extend(restore_seq(DEFAULT_FACTORY));
    expected.extend(destroy_seq());
    assert_eq!(
        cam.take_log(),
        expected,
        "drop stops, restores the factory biases, then destroys"
    );
    assert!(!cam.is_streaming());
    assert_eq!(cam.register(0x9028), 2, "output disabled");

    // close() reports; a stopped camera is only restored and destroyed.
    let dev = open(&cam, CameraOptions::default()).unwrap();
    cam.take_log();
    dev.close().unwrap();
    let mut expected = restore_seq(DEFAULT_FACTORY);
    expected.extend(destroy_seq());
    assert_eq!(cam.take_log(), expected);
}

#[test]
fn sync_clock_modes_follow_the_notes() {
    use evshutter_rig::prophesee::ClockMode;
    let cam = plain();
    let options = CameraOptions {
        clock: ClockMode::SyncMaster,
        ..CameraOptions::default()
    };
    let mut dev = open(&cam, options).unwrap();
    cam.take_log();
    dev.start().unwrap();
    assert_eq!(
        cam.take_log(),
        [
            w(0xB000, 0x2F9),
            w(0x9028, 0),
            w(0x9008, 0x64E),
            w(0x0044, 0xCCFC_FCCF),
            wait(1_000),
            w(0x9008, 0x64F),
            w(0x002C, 0x0022_C724),
            w(0x0004, ROI_CTRL_OPENED),
        ]
    );
    dev.stop().unwrap();
    assert!(cam.take_log().contains(&w(0x9008, 0x64E)), "bit 0 cleared");
}

#[test]
fn trigger_in_is_one_register_word_per_change() {
    let cam = plain();
    let options = CameraOptions {
        trigger_in: vec![],
        ..CameraOptions::default()
    };
    let mut dev = open(&cam, options).unwrap();
    assert!(cam.log().contains(&w(0x7004, 0xC1FF)), "opened disabled");
    cam.take_log();
    let t = dev.trigger_input().unwrap();
    assert_eq!(t.channels().len(), 1);
    assert!(!t.is_enabled(0));
    t.set_enabled(0, true).unwrap();
    assert!(t.is_enabled(0));
    t.set_enabled(0, false).unwrap();
    let e = t.set_enabled(6, true).unwrap_err();
    assert!(e.to_string().contains("trigger channel` = 6"), "{e}");
    assert!(e.to_string().contains("0 (main)"), "{e}");
    assert_eq!(cam.take_log(), [w(0x7004, 0xC5FF), w(0x7004, 0xC1FF)]);
}

#[test]
fn bias_changes_write_only_what_changed_and_out_of_range_is_refused() {
    let config = EmulatedConfig {
        factory_biases: vec![("fo", 0x50), ("diff_on", 0x70)],
        ..EmulatedConfig::default()
    };
    let cam = emulated(synthetic(10).0, 4096, config);
    let mut dev = open(&cam, CameraOptions::default()).unwrap();
    dev.start().unwrap();
    cam.take_log();
    let mut s = EventSettings::default();
    s.biases.insert("diff_on".into(), 10);
    dev.configure(&s).unwrap();
    assert_eq!(cam.take_log(), [w(0x1010, 0x11A1_007A)]);
    // Offsets replace the previous ones: diff_on goes back to its factory value.
    let mut s = EventSettings::default();
    s.biases.insert("bias_fo".into(), -20);
    dev.configure(&s).unwrap();
    assert_eq!(
        cam.take_log(),
        [w(0x1004, 0x11A1_003C), w(0x1010, 0x11A1_0070)]
    );
    // Out of range: refused with the range, nothing written, settings unchanged.
    for (name, offset, range) in [
        ("diff", 201, "-150..=200"),
        ("refr", -51, "-50..=255"),
        ("hpf", -1, "0..=255"),
    ] {
        let mut bad = EventSettings::default();
        bad.biases.insert(name.into(), offset);
        let e = dev.configure(&bad).unwrap_err();
        let text = e.to_string();
        assert!(matches!(e, DeviceError::InvalidSetting { .. }), "{text}");
        assert!(text.contains(&format!("bias {name}` = {offset}")), "{text}");
        assert!(text.contains(range), "{text}");
    }
    let mut bad = EventSettings::default();
    bad.biases.insert("pr".into(), 1);
    assert!(dev
        .configure(&bad)
        .unwrap_err()
        .to_string()
        .contains("not adjustable"));
    bad.biases.clear();
    bad.biases.insert("nope".into(), 1);
    let e = dev.configure(&bad).unwrap_err().to_string();
    assert!(e.contains("unknown bias") && e.contains("diff_on"), "{e}");
    assert!(cam.take_log().is_empty(), "refused settings write nothing");
    assert_eq!(dev.settings().biases.get("fo"), Some(&-20));
    // Refused at open too, before anything is written.
    let cam = plain();
    let mut s = EventSettings::default();
    s.biases.insert("fo".into(), 500);
    let options = CameraOptions {
        settings: s,
        ..CameraOptions::default()
    };
    assert!(open(&cam, options).is_err());
    assert!(cam.log().is_empty());
}

#[test]
fn erc_rate_writes_the_rate_words() {
    let cam = plain();
    let mut dev = open(&cam, CameraOptions::default()).unwrap();
    cam.take_log();
    let mut s = EventSettings {
        event_rate_limit: Some(20_000_000),
        ..EventSettings::default()
    };
    dev.configure(&s).unwrap();
    assert_eq!(cam.take_log(), erc_rate_seq(Some(4_000)));
    dev.configure(&s).unwrap();
    assert!(cam.take_log().is_empty(), "unchanged: nothing written");
    s.event_rate_limit = None;
    dev.configure(&s).unwrap();
    assert_eq!(cam.take_log(), erc_rate_seq(None));
    s.event_rate_limit = Some(1_000);
    let e = dev.configure(&s).unwrap_err().to_string();
    assert!(e.contains("5000..=3200000000"), "{e}");
}

#[test]
fn roi_masks_and_latch() {
    let cam = plain();
    let mut dev = open(&cam, CameraOptions::default()).unwrap();
    cam.take_log();
    let r = Roi {
        x0: 100,
        y0: 40,
        x1: 739,
        y1: 519,
    };
    dev.set_roi(Some(r)).unwrap();
    assert_eq!(
        cam.take_log(),
        roi_seq(100..=739, 40..=519, ROI_CTRL_OPENED)
    );
    dev.start().unwrap();
    cam.take_log();
    dev.set_roi(None).unwrap();
    assert_eq!(cam.take_log(), roi_seq(0..=1279, 0..=719, ROI_CTRL_OPENED));
    assert_eq!(dev.roi(), None);
    let e = dev
        .set_roi(Some(Roi {
            x0: 0,
            y0: 0,
            x1: 1280,
            y1: 10,
        }))
        .unwrap_err()
        .to_string();
    assert!(e.contains("X1 < 1280"), "{e}");
    assert!(cam.take_log().is_empty());
}

#[test]
fn wrong_system_ids_and_silent_registers_are_clear_errors() {
    for (id, words) in [(0x30, "Gen4.1"), (0x42, "0x42")] {
        let config = EmulatedConfig {
            system_id: id,
            ..EmulatedConfig::default()
        };
        let cam = emulated(Vec::new(), 4096, config);
        let e = open(&cam, CameraOptions::default()).unwrap_err();
        assert!(matches!(e, DeviceError::Unsupported { .. }), "{e}");
        assert!(e.to_string().contains(words), "{e}");
        assert!(
            cam.log().is_empty(),
            "nothing written to a camera we do not know"
        );
    }
    let config = EmulatedConfig {
        faults: UsbFaults {
            silent_register: Some(0x7004),
            ..UsbFaults::default()
        },
        ..EmulatedConfig::default()
    };
    let cam = emulated(Vec::new(), 4096, config);
    let e = open(&cam, CameraOptions::default()).unwrap_err();
    let text = e.to_string();
    assert!(
        text.contains("register write 0x7004 = 0x0000C5FF") && text.contains("did not acknowledge"),
        "{text}"
    );
    match e {
        DeviceError::Io { error, .. } => assert_eq!(error.kind(), std::io::ErrorKind::TimedOut),
        other => panic!("{other}"),
    }
    let config = EmulatedConfig {
        release_version: 0x30700,
        ..EmulatedConfig::default()
    };
    let e = open(
        &emulated(Vec::new(), 4096, config),
        CameraOptions::default(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("0x30800 or newer"), "{e}");
}

/// Reads packets until the end of the recording; returns the bytes and what the calls said.
struct Drained {
    bytes: Vec<u8>,
    packets: u64,
    overflows: Vec<(u64, u64)>,
    timeouts: u64,
    /// (index of the packet after each overflow, index before it).
    gaps: Vec<(u64, u64)>,
    end: DeviceError,
}

fn drain(dev: &mut PropheseeCamera, timeout: Duration, mut slow: impl FnMut(u64)) -> Drained {
    let mut d = Drained {
        bytes: Vec::new(),
        packets: 0,
        overflows: Vec::new(),
        timeouts: 0,
        gaps: Vec::new(),
        end: DeviceError::EndOfStream {
            device: String::new(),
        },
    };
    let mut last_index = None;
    let mut after_overflow = false;
    let started = Instant::now();
    loop {
        assert!(
            started.elapsed() < Duration::from_secs(30),
            "the stream hangs"
        );
        match dev.next_packet(timeout) {
            Ok(p) => {
                if after_overflow {
                    d.gaps.push((p.index, last_index.unwrap_or(u64::MAX)));
                    after_overflow = false;
                }
                last_index = Some(p.index);
                d.bytes.extend_from_slice(p.bytes());
                d.packets += 1;
                slow(d.packets);
            }
            Err(DeviceError::Overflow {
                lost_packets,
                lost_bytes,
                ..
            }) => {
                d.overflows.push((lost_packets, lost_bytes.unwrap()));
                after_overflow = true;
            }
            Err(DeviceError::Timeout { .. }) => d.timeouts += 1,
            Err(e) => {
                d.end = e;
                return d;
            }
        }
    }
}

fn decode(bytes: &[u8]) -> (EventBuffer, Vec<TriggerEvent>) {
    let mut dec = Evt3Decoder::new(None, TimePolicy::Monotonic);
    let (mut e, mut t) = (EventBuffer::new(), Vec::new());
    dec.decode(bytes, &mut e, &mut t);
    dec.finish();
    (e, t)
}

#[test]
fn streams_every_byte_in_order_through_usb_faults() {
    let (bytes, events, triggers) = synthetic(20_000);
    let config = EmulatedConfig {
        stale_bytes: 300_000,
        faults: UsbFaults {
            short_every: Some(4),
            timeout_at_transfer: Some(7),
            halt_at_transfer: Some(12),
            pause_at_transfer: Some((20, Duration::from_millis(60))),
            ..UsbFaults::default()
        },
        ..EmulatedConfig::default()
    };
    let cam = emulated(bytes.clone(), 8192, config);
    let mut dev = open(&cam, CameraOptions::default()).unwrap();
    assert_eq!(dev.stale_bytes_drained(), 300_000);
    assert_eq!(cam.counters().stale_bytes_left, 0);
    dev.start().unwrap();
    let d = drain(&mut dev, Duration::from_millis(10), |_| {});
    assert!(
        matches!(d.end, DeviceError::EndOfStream { .. }),
        "{}",
        d.end
    );
    assert!(d.overflows.is_empty());
    assert_eq!(d.bytes.len(), bytes.len(), "no stale byte, none lost");
    assert!(d.bytes == bytes, "every byte, in order");
    assert!(d.timeouts >= 1, "the pause shows as timeouts");
    let ring = dev.ring_stats();
    assert_eq!((ring.halts_cleared, ring.timed_out), (1, 1), "{ring:?}");
    assert!(
        d.packets > bytes.len().div_ceil(8192) as u64,
        "short transfers split packets"
    );
    let (e, t) = decode(&d.bytes);
    assert_eq!((e, t), (events, triggers));
    assert_eq!(dev.stats().packets, d.packets);
    assert_eq!(dev.stats().bytes, bytes.len() as u64);
}

#[test]
fn a_slow_consumer_gets_counted_flagged_overflows_not_a_hang() {
    let (bytes, _, _) = synthetic(20_000);
    let chunk = 4096;
    let total_packets = bytes.len().div_ceil(chunk) as u64;
    let cam = emulated(bytes.clone(), chunk, EmulatedConfig::default());
    let options = CameraOptions {
        settings: EventSettings {
            transfer: TransferSettings {
                in_flight: 2,
                ring_buffers: 4,
                buffer_bytes: chunk,
            },
            ..EventSettings::default()
        },
        ..CameraOptions::default()
    };
    let mut dev = open(&cam, options).unwrap();
    dev.start().unwrap();
    // Slow on every 20th packet: the ring (4 buffers) fills while the camera streams on.
    let d = drain(&mut dev, Duration::from_millis(200), |n| {
        if n % 20 == 1 {
            std::thread::sleep(Duration::from_millis(5));
        }
    });
    assert!(
        matches!(d.end, DeviceError::EndOfStream { .. }),
        "{}",
        d.end
    );
    assert!(!d.overflows.is_empty(), "the consumer was too slow");
    let lost_packets: u64 = d.overflows.iter().map(|o| o.0).sum();
    let lost_bytes: u64 = d.overflows.iter().map(|o| o.1).sum();
    assert_eq!(
        d.packets + lost_packets,
        total_packets,
        "every packet delivered or counted"
    );
    assert_eq!(d.bytes.len() as u64 + lost_bytes, bytes.len() as u64);
    // Each overflow is flagged right before the packet after the gap: its index jumps by
    // exactly the packets lost.
    let gaps: Vec<u64> = d
        .gaps
        .iter()
        .map(|&(after, before)| after - before - 1)
        .collect();
    let reported: Vec<u64> = d.overflows.iter().map(|o| o.0).collect();
    assert_eq!(gaps, reported[..gaps.len()]);
    let s = dev.stats();
    assert_eq!(
        (s.overflows, s.packets_lost, s.bytes_lost),
        (d.overflows.len() as u64, lost_packets, lost_bytes)
    );
    assert_eq!(dev.ring_stats().discarded_transfers, lost_packets);
}

#[test]
fn the_decoded_view_resets_the_decoder_at_each_overflow() {
    let (bytes, _, _) = synthetic(10_000);
    let cam = emulated(bytes, 4096, EmulatedConfig::default());
    let options = CameraOptions {
        settings: EventSettings {
            transfer: TransferSettings {
                in_flight: 2,
                ring_buffers: 3,
                buffer_bytes: 4096,
            },
            ..EventSettings::default()
        },
        ..CameraOptions::default()
    };
    let mut dev = open(&cam, options).unwrap();
    dev.start().unwrap();
    let mut stream = EventStream::new(dev, TimePolicy::Monotonic).unwrap();
    let (mut e, mut t) = (EventBuffer::new(), Vec::new());
    let mut overflows = 0;
    std::thread::sleep(Duration::from_millis(50));
    loop {
        match stream.next_events(Duration::from_millis(200), &mut e, &mut t) {
            Ok(_) => {}
            Err(DeviceError::Overflow { .. }) => overflows += 1,
            Err(DeviceError::EndOfStream { .. }) => break,
            Err(other) => panic!("{other}"),
        }
    }
    assert!(overflows >= 1);
    assert_eq!(stream.counts().decoder_resets, overflows);
    assert!(e.check_consistent().is_ok());
}

#[test]
fn a_disconnect_ends_the_stream_after_everything_received() {
    let (bytes, _, _) = synthetic(20_000);
    let config = EmulatedConfig {
        faults: UsbFaults {
            disconnect_at_transfer: Some(30),
            ..UsbFaults::default()
        },
        // Paced, so the disconnect comes mid-stream, not while `start` still talks to it.
        pacing: EmulatedPacing::BytesPerSecond(20e6),
        ..EmulatedConfig::default()
    };
    let cam = emulated(bytes.clone(), 4096, config);
    let mut dev = open(&cam, CameraOptions::default()).unwrap();
    dev.start().unwrap();
    let d = drain(&mut dev, Duration::from_millis(200), |_| {});
    assert!(
        matches!(d.end, DeviceError::Disconnected { .. }),
        "{}",
        d.end
    );
    assert!(d.end.to_string().contains("disconnected"), "{}", d.end);
    assert_eq!(d.packets, 30);
    assert!(
        d.bytes[..] == bytes[..30 * 4096],
        "the 30 packets before it, intact"
    );
    assert!(matches!(
        dev.next_packet(Duration::from_millis(1)),
        Err(DeviceError::Disconnected { .. })
    ));
    assert!(dev.configure(&EventSettings::default()).is_err());
    dev.stop().unwrap();
    drop(dev);
}

#[test]
fn trigger_words_reach_the_stream_only_when_trigger_in_is_on() {
    let (bytes, _, triggers) = synthetic(2_000);
    let options = |on: bool| CameraOptions {
        trigger_in: if on { vec![0] } else { vec![] },
        ..CameraOptions::default()
    };
    for on in [true, false] {
        let cam = emulated(bytes.clone(), 4096, EmulatedConfig::default());
        let mut dev = open(&cam, options(on)).unwrap();
        dev.start().unwrap();
        let d = drain(&mut dev, Duration::from_millis(200), |_| {});
        let (_, t) = decode(&d.bytes);
        if on {
            assert_eq!(t, triggers);
        } else {
            assert!(t.is_empty());
            assert_eq!(cam.counters().trigger_words_filtered, triggers.len() as u64);
        }
    }
}

#[test]
fn discovery_lists_and_opens_by_serial() {
    use evshutter_rig::prophesee::{list_cameras, open_camera};
    let cam = plain();
    let list = list_cameras(&cam, true).unwrap();
    assert_eq!(list.cameras.len(), 1);
    let found = &list.cameras[0];
    assert_eq!(found.known.name, "Prophesee EVK4");
    assert_eq!(found.serial().as_deref(), Some("00004A2F"));
    assert!(cam.log().is_empty(), "listing writes nothing");
    let dev = open_camera(&cam, Some("00004a2f"), CameraOptions::default()).unwrap();
    assert_eq!(dev.info().serial, "00004A2F");
    drop(dev);
    let e = open_camera(&cam, Some("DEADBEEF"), CameraOptions::default()).unwrap_err();
    assert!(
        e.to_string()
            .contains("no camera with serial DEADBEEF (found: 00004A2F)"),
        "{e}"
    );
    cam.unplug();
    let e = open_camera(&cam, None, CameraOptions::default()).unwrap_err();
    assert!(
        e.to_string().contains("no Prophesee camera is connected"),
        "{e}"
    );
}

// Issue 19: what OpenEB (`hal_psee_plugins/`, 5.1.1) does that the driver did differently.

#[test]
fn factory_biases_are_read_after_the_reset_and_written_back_at_close() {
    let config = EmulatedConfig {
        factory_biases: vec![("diff_on", 0x70)],
        ..EmulatedConfig::default()
    };
    let cam = emulated(synthetic(10).0, 4096, config);
    // An earlier run (or another program) left diff_on at factory + 0x20.
    cam.poke(0x1010, 0x11A1_0090);
    let mut settings = EventSettings::default();
    settings.biases.insert("diff_on".into(), 10);
    let dev = open(
        &cam,
        CameraOptions {
            settings,
            ..CameraOptions::default()
        },
    )
    .unwrap();
    assert_eq!(
        dev.factory_biases()["diff_on"],
        0x70,
        "the baseline is the chip's trim, not what the last run left"
    );
    assert_eq!(cam.register(0x1010), 0x11A1_007A);
    dev.close().unwrap();
    assert_eq!(
        cam.register(0x1010),
        0x11A1_0070,
        "close writes the factory trim back"
    );
    let dev = open(&cam, CameraOptions::default()).unwrap();
    assert_eq!(dev.factory_biases()["diff_on"], 0x70);
    assert_eq!(dev.bias_values()["diff_on"], 0x70);
}

#[test]
fn start_stop_and_erc_change_only_their_fields() {
    let cam = plain();
    // Bits the driver does not own: ERC control's upper bits, a reserved roi_ctrl bit, a
    // time-base bit. OpenEB's field writes keep them; whole-word writes would not.
    cam.poke(0x6000, 0x0015_5500);
    let mut dev = open(&cam, CameraOptions::default()).unwrap();
    assert_eq!(cam.register(0x6000), 0x0015_5501, "only bits 1:0 set");
    assert_eq!(
        cam.register(0x6028),
        0b011,
        "erc_enable as OpenEB leaves it"
    );
    assert_eq!(cam.register(0x602C), 0, "LUT load flag cleared");
    assert_eq!(cam.register(0x6050), 0, "no limit: t_dropping off");
    assert_eq!(
        cam.register(0xD000),
        0b101,
        "STC bypassed as OpenEB writes it"
    );
    let roi = cam.register(0x0004);
    assert_eq!(
        roi & 0x462,
        0x462,
        "ROI enabled with px_td_rstn = 1: 0x{roi:08X}"
    );
    cam.poke(0x0004, roi | 1 << 8);
    cam.poke(0x9008, 0x644 | 1 << 12);
    dev.start().unwrap();
    assert_eq!(cam.register(0x9008), 0x645 | 1 << 12);
    assert_eq!(cam.register(0x0004), roi | 1 << 8 | 0x400);
    dev.stop().unwrap();
    assert_eq!(cam.register(0x9008), 0x644 | 1 << 12);
    assert_eq!(cam.register(0x0004), (roi | 1 << 8) & !0x400);
}

#[test]
fn bias_offsets_outside_the_recommended_range_need_the_bypass() {
    let cam = plain();
    let mut dev = open(&cam, CameraOptions::default()).unwrap();
    cam.take_log();
    let mut s = EventSettings::default();
    s.biases.insert("fo".into(), 56);
    let e = dev.configure(&s).unwrap_err().to_string();
    assert!(e.contains("bias fo` = 56"), "{e}");
    assert!(e.contains("recommended range -35..=55"), "{e}");
    assert!(e.contains("bias_range_check_bypass"), "{e}");
    assert!(cam.take_log().is_empty());
    s.bias_range_check_bypass = true;
    dev.configure(&s).unwrap();
    assert_eq!(cam.take_log(), [w(0x1004, 0x11A1_0000 | (0x53 + 56))]);
}

#[test]
fn serials_are_read_as_64_bits() {
    let config = EmulatedConfig {
        serial: 0x0000_0001_0000_4A2F,
        ..EmulatedConfig::default()
    };
    let cam = emulated(synthetic(10).0, 4096, config);
    let dev = open(&cam, CameraOptions::default()).unwrap();
    assert_eq!(dev.identity().serial, 0x0000_0001_0000_4A2F);
    assert_eq!(dev.info().serial, "100004A2F");
}
