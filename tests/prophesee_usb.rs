//! The EVK4 driver through the recorder: the shared VGA recording streamed by the emulated
//! camera through driver + decoder + recorder gives the reference values of
//! `../shared/data/README.md`; a slow consumer gives counted, flagged overflows; a disconnect
//! leaves a readable recording and a clear error; the CLI refuses bad settings and finds no
//! camera on a machine without one.
use crate::common;

use std::path::Path;
use std::process::Command;

use evshutter::acquire::devices::DeviceSpec;
use evshutter::acquire::recorder::{loss_kinds, RecordConfig, RecordReport};
use evshutter::mock::prophesee::{EmulatedConfig, EmulatedPacing, UsbFaults};
use evshutter::rig::device::{EventSettings, TransferSettings};
use evshutter::rig::events::{EventBuffer, StreamSummary};
use evshutter::rig::formats::evt3::Evt3Decoder;
use evshutter::rig::formats::{StreamDecoder, TimePolicy};
use evshutter::rig::prophesee::CameraOptions;
use evshutter::rig::sequence::{Durability, SequenceReader, WriterOptions};

fn config() -> RecordConfig {
    RecordConfig {
        writer: WriterOptions {
            durability: Durability::Flush,
            ..WriterOptions::default()
        },
        ..RecordConfig::default()
    }
}

fn record_emulated(
    stream: &Path,
    chunks: &Path,
    emulated: EmulatedConfig,
    options: CameraOptions,
    out: &Path,
) -> RecordReport {
    let spec = DeviceSpec::EmulatedCamera {
        file: stream.to_path_buf(),
        chunks: Some(chunks.to_path_buf()),
        config: Box::new(emulated),
        options,
    };
    common::record_spec(spec, out, &config()).report
}

#[test]
fn the_vga_recording_through_driver_decoder_and_recorder_gives_the_reference_values() {
    let Some((stream, chunks)) = common::ros_stream_files() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("vga");
    let report = record_emulated(
        &stream,
        &chunks,
        EmulatedConfig::default(),
        CameraOptions::default(),
        &out,
    );
    assert!(
        report.complete && report.losses.is_empty(),
        "{}",
        report.to_text()
    );
    assert_eq!(
        report.event_device.packets, 517,
        "one packet per recorded USB packet"
    );
    assert_eq!(report.event_device.bytes, 2_250_308);
    let (events, triggers) = common::check_acknowledged(&out, &report);
    let mut s = StreamSummary::new();
    s.add_events(events.as_slice());
    s.add_triggers(&triggers);
    assert_eq!((s.events, s.off, s.on), (343_474, 218_291, 125_183));
    assert_eq!(s.triggers.channels.get(&6), Some(&(2_079, 2_078)));
    assert_eq!(s.sum_t_us + s.triggers.sum_t_us, 2_885_601_049_874);
    let m = SequenceReader::open(&out).unwrap().manifest().clone();
    assert_eq!(m.event_sensor.serial, "00004A2F");
    assert_eq!(m.event_sensor.system_id, Some(0x31));
}

#[test]
fn a_slow_recorder_gets_counted_overflows_and_a_readable_sequence() {
    let Some((stream, chunks)) = common::ros_stream_files() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("slow");
    // A ring of 2 buffers against an unpaced camera: the recorder cannot keep up.
    let options = CameraOptions {
        settings: EventSettings {
            transfer: TransferSettings {
                in_flight: 2,
                ring_buffers: 2,
                buffer_bytes: 16 << 10,
            },
            ..EventSettings::default()
        },
        ..CameraOptions::default()
    };
    let report = record_emulated(&stream, &chunks, EmulatedConfig::default(), options, &out);
    let d = &report.event_device;
    assert!(report.error.is_none(), "{}", report.to_text());
    assert!(d.overflows > 0, "{}", report.to_text());
    assert_eq!(
        d.packets + d.packets_lost,
        517,
        "every packet delivered or counted lost"
    );
    assert_eq!(d.bytes + d.bytes_lost, 2_250_308);
    assert_eq!(
        common::loss_total(&report, loss_kinds::OVERFLOW),
        d.packets_lost
    );
    let (events, _) = common::check_acknowledged(&out, &report);
    assert!(!events.is_empty() && events.len() < 343_474);
}

#[test]
fn a_disconnect_mid_stream_leaves_a_readable_recording_and_a_clear_error() {
    let Some((stream, chunks)) = common::ros_stream_files() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("unplugged");
    let emulated = EmulatedConfig {
        pacing: EmulatedPacing::BytesPerSecond(40e6),
        faults: UsbFaults {
            disconnect_at_transfer: Some(200),
            ..UsbFaults::default()
        },
        ..EmulatedConfig::default()
    };
    let report = record_emulated(&stream, &chunks, emulated, CameraOptions::default(), &out);
    let error = report.error.as_deref().unwrap_or("");
    assert!(error.contains("disconnected"), "{}", report.to_text());
    assert_eq!(
        report.event_device.packets, 200,
        "every packet before the disconnect"
    );
    assert_eq!(common::loss_total(&report, loss_kinds::DISCONNECT), 1);
    let (events, _) = common::check_acknowledged(&out, &report);
    // What was written is exactly the decoded first 200 packets, minus events after the last
    // durable index point at most: a prefix of the full stream.
    let bytes = std::fs::read(&stream).unwrap();
    let mut dec = Evt3Decoder::new(None, TimePolicy::Monotonic);
    let (mut all, mut t) = (EventBuffer::new(), Vec::new());
    dec.decode(&bytes, &mut all, &mut t);
    let n = events.len();
    assert!(n > 0 && n < all.len());
    assert!(
        events.t[..] == all.t[..n] && events.x[..] == all.x[..n],
        "a prefix"
    );
}

#[test]
fn the_cli_lists_no_camera_here_and_refuses_bad_settings() {
    let bin = env!("CARGO_BIN_EXE_evshutter");
    let devices = Command::new(bin).arg("devices").output().unwrap();
    assert!(
        devices.status.success(),
        "{}",
        String::from_utf8_lossy(&devices.stderr)
    );
    let text = String::from_utf8_lossy(&devices.stdout);
    // This machine has no camera plugged in (a lab machine with one lists it instead).
    assert!(
        text.contains("no Prophesee cameras found") || text.contains("Prophesee EVK"),
        "{text}"
    );
    let dir = tempfile::tempdir().unwrap();
    let Some((stream, _)) = common::ros_stream_files() else {
        return;
    };
    let emulated = format!("emulated:{}", stream.display());
    let bad = Command::new(bin)
        .args([
            "record",
            "--fast",
            "--event-camera",
            &emulated,
            "--bias",
            "diff=500",
            "-o",
        ])
        .arg(dir.path().join("bad"))
        .output()
        .unwrap();
    assert!(!bad.status.success());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(
        err.contains("bias diff` = 500") && err.contains("-150..=200"),
        "{err}"
    );
    let ok = Command::new(bin)
        .args([
            "record",
            "--fast",
            "--json",
            "--event-camera",
            &emulated,
            "--bias",
            "diff_on=10",
        ])
        .args(["--erc-rate", "20e6", "--roi", "0,0,639,479", "-o"])
        .arg(dir.path().join("ok"))
        .output()
        .unwrap();
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&ok.stdout).unwrap();
    assert_eq!(v["written"]["events"], 343_474, "{v}");
}
