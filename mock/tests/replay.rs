//! Mock devices end to end: the recorded ROS stream replayed at its USB packet boundaries gives
//! the reference values; a sequence replayed and recorded again is reproduced exactly; every
//! injected fault ends in a counted loss or a clear error downstream.
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

use evshutter_mock::{
    ChunkedStream, EventFaults, FrameFaults, MockEventCamera, MockRig, Pacing, ReplayClock,
    ReplayOptions,
};
use evshutter_rig::device::{
    Acquisition, DeviceError, EventCamera, EventStream, FrameCamera, Image, ImageLayout,
    PixelFormat, TriggerChannel,
};
use evshutter_rig::events::{EventBuffer, Geometry, StreamSummary, TriggerEvent};
use evshutter_rig::formats::TimePolicy;
use evshutter_rig::sequence::{
    EventSensor, FrameMeta, FrameSensor, Manifest, SequenceReader, SequenceWriter,
};
use evshutter_rig::sync::{
    clean_channel, sync_frames, EdgeConfig, ExposureWindow, FrameStamp, SyncConfig, WindowOrigin,
};

use crate::common::{flush_options, pulse, ros_stream_files, write_interleaved};

const VGA: Geometry = Geometry::new(640, 480);
const WAIT: Duration = Duration::from_secs(5);

fn ros_stream() -> Option<ChunkedStream> {
    let (stream, chunks) = ros_stream_files()?;
    Some(ChunkedStream::load(&stream, &chunks).unwrap())
}

fn gen31_channels() -> Vec<TriggerChannel> {
    vec![
        TriggerChannel {
            id: 0,
            name: "main".into(),
        },
        TriggerChannel {
            id: 6,
            name: "loopback".into(),
        },
    ]
}

fn ros_camera(pacing: Pacing, faults: EventFaults) -> Option<MockEventCamera> {
    let stream = ros_stream()?;
    let clock = Arc::new(ReplayClock::new(pacing));
    Some(MockEventCamera::from_chunks(stream, Some(VGA), gen31_channels(), clock, faults).unwrap())
}

/// Everything a consumer saw while draining a stream.
#[derive(Default)]
struct Drained {
    events: EventBuffer,
    triggers: Vec<TriggerEvent>,
    packet_sizes: Vec<usize>,
    packet_indices: Vec<u64>,
    host_ns: Vec<i64>,
    overflows: u64,
    lost_packets: u64,
    lost_bytes: u64,
    timeouts: u64,
    end: Option<DeviceError>,
}

fn drain<C: EventCamera>(stream: &mut EventStream<C>) -> Drained {
    let mut d = Drained::default();
    stream.camera_mut().start().unwrap();
    loop {
        match stream.next_events(WAIT, &mut d.events, &mut d.triggers) {
            Ok(p) => {
                d.packet_sizes.push(p.bytes);
                d.packet_indices.push(p.index);
                d.host_ns.push(p.host_ns);
            }
            Err(DeviceError::Overflow {
                lost_packets,
                lost_bytes,
                ..
            }) => {
                d.overflows += 1;
                d.lost_packets += lost_packets;
                d.lost_bytes += lost_bytes.unwrap_or(0);
            }
            Err(DeviceError::Timeout { .. }) => d.timeouts += 1,
            Err(e) => {
                d.end = Some(e);
                break;
            }
        }
    }
    stream.finish();
    d
}

#[test]
fn ros_stream_at_its_packet_boundaries_gives_the_reference_values() {
    let Some(cam) = ros_camera(Pacing::AsFastAsPossible, EventFaults::none()) else {
        return;
    };
    let recorded = ros_stream().unwrap();
    let mut stream = EventStream::new(cam, TimePolicy::Monotonic).unwrap();
    let d = drain(&mut stream);
    assert!(
        matches!(d.end, Some(DeviceError::EndOfStream { .. })),
        "{:?}",
        d.end
    );
    let mut s = StreamSummary::new();
    s.add_events(d.events.as_slice());
    s.add_triggers(&d.triggers);
    assert_eq!((s.events, s.off, s.on), (343_474, 218_291, 125_183));
    assert_eq!(s.triggers.channels.get(&6), Some(&(2_079, 2_078)));
    assert_eq!(s.triggers.channels.len(), 1);
    assert_eq!(s.sum_t_us + s.triggers.sum_t_us, 2_885_601_049_874);
    // The packets are the recorded USB transfers, with their recorded arrival times.
    let sizes: Vec<usize> = recorded.chunks().iter().map(|c| c.1).collect();
    let hosts: Vec<i64> = recorded.chunks().iter().map(|c| c.0).collect();
    assert_eq!(d.packet_sizes, sizes);
    assert_eq!(d.host_ns, hosts);
    assert_eq!(
        d.packet_indices,
        (0..sizes.len() as u64).collect::<Vec<_>>()
    );
    assert!(
        !stream.decode_stats().lost_data(),
        "{:?}",
        stream.decode_stats()
    );
    let stats = stream.camera().stats();
    assert_eq!(
        (stats.packets, stats.bytes, stats.overflows),
        (517, 2_250_308, 0)
    );
    assert!(stats.byte_rate().unwrap() > 1e5);
    assert_eq!(stream.counts().events, 343_474);
    assert_eq!(stream.camera().fault_log(), Default::default());
}

#[test]
fn real_time_pacing_follows_the_recorded_arrival_times() {
    let Some(mut cam) = ros_camera(Pacing::RealTime { speed: 25.0 }, EventFaults::none()) else {
        return;
    };
    let chunks = ros_stream().unwrap();
    let span_ns = chunks.chunks().last().unwrap().0 - chunks.chunks()[0].0;
    let expected = Duration::from_nanos((span_ns as f64 / 25.0) as u64);
    let t = Instant::now();
    cam.start().unwrap();
    // A timeout shorter than the gaps shows up as Timeout, and the stream goes on.
    let mut timeouts = 0;
    let mut packets = 0;
    loop {
        match cam.next_packet(Duration::from_micros(200)) {
            Ok(_) => packets += 1,
            Err(DeviceError::Timeout { .. }) => timeouts += 1,
            Err(DeviceError::EndOfStream { .. }) => break,
            Err(e) => panic!("{e}"),
        }
    }
    let took = t.elapsed();
    assert_eq!(packets, 517);
    assert!(timeouts > 0);
    assert_eq!(cam.stats().timeouts, timeouts);
    assert!(
        took >= expected.mul_f64(0.95),
        "took {took:?}, recorded span / 25 = {expected:?}"
    );
    assert!(
        took < expected * 5 + Duration::from_secs(1),
        "took {took:?}"
    );
}

#[test]
fn transport_faults_are_counted_losses_or_clear_errors() {
    let faults = EventFaults {
        seed: 42,
        drop_packet: 0.05,
        short_packet: 0.05,
        stall_packet: 0.03,
        ..EventFaults::default()
    };
    let Some(cam) = ros_camera(Pacing::AsFastAsPossible, faults) else {
        return;
    };
    let mut stream = EventStream::new(cam, TimePolicy::Monotonic).unwrap();
    let d = drain(&mut stream);
    assert!(matches!(d.end, Some(DeviceError::EndOfStream { .. })));
    let log = stream.camera().fault_log();
    let stats = stream.camera().stats();
    assert!(
        log.packets_dropped > 5 && log.short_packets > 5 && log.stalls > 3,
        "{log:?}"
    );
    // Dropped packets: Overflow reports, packet-index gaps and statistics all agree.
    assert_eq!(d.lost_packets, log.packets_dropped);
    assert_eq!(stats.packets_lost, log.packets_dropped);
    let gaps: u64 = d.packet_indices.windows(2).map(|w| w[1] - w[0] - 1).sum();
    assert_eq!(gaps, log.packets_dropped);
    assert_eq!(d.packet_sizes.len() as u64 + log.packets_dropped, 517);
    // Short packets: their lost tails are reported bytes too.
    assert_eq!(d.lost_bytes, log.bytes_dropped + log.bytes_cut);
    assert_eq!(stats.bytes_lost, d.lost_bytes);
    assert_eq!(stats.short_packets, log.short_packets);
    assert_eq!(stats.overflows, d.overflows);
    assert_eq!(stream.counts().decoder_resets, d.overflows);
    // Stalls replayed as fast as possible: one Timeout each.
    assert_eq!(d.timeouts, log.stalls);
    // The decoder saw every loss: fewer events, and what it dropped after a reset is counted.
    assert!(d.events.len() < 343_474);
    assert!(stream.decode_stats().events_before_time + stream.decode_stats().events_missing_y > 0);
    assert_eq!(
        d.packet_sizes.iter().sum::<usize>() as u64 + d.lost_bytes,
        2_250_308
    );
}

#[test]
fn a_disconnect_is_final() {
    let faults = EventFaults {
        disconnect_at_packet: Some(100),
        ..EventFaults::default()
    };
    let Some(cam) = ros_camera(Pacing::AsFastAsPossible, faults) else {
        return;
    };
    let mut stream = EventStream::new(cam, TimePolicy::Monotonic).unwrap();
    let d = drain(&mut stream);
    assert!(
        matches!(d.end, Some(DeviceError::Disconnected { .. })),
        "{:?}",
        d.end
    );
    assert!(!d.end.as_ref().unwrap().is_recoverable());
    assert_eq!(d.packet_sizes.len(), 100);
    let cam = stream.camera_mut();
    assert!(matches!(
        cam.next_packet(WAIT),
        Err(DeviceError::Disconnected { .. })
    ));
    assert!(matches!(cam.start(), Err(DeviceError::Disconnected { .. })));
    assert_eq!(cam.fault_log().disconnects, 1);
}

#[test]
fn trigger_edge_faults_are_counted_by_trigger_sync() {
    let Some(clean) = ros_camera(Pacing::AsFastAsPossible, EventFaults::none()) else {
        return;
    };
    let mut clean = EventStream::new(clean, TimePolicy::Monotonic).unwrap();
    let clean = drain(&mut clean);
    let config = EdgeConfig::default();
    let base = clean_channel(&clean.triggers, 6, &config).unwrap().stats;

    let faults = EventFaults {
        seed: 7,
        missing_edge: 0.01,
        duplicate_edge: 0.01,
        ..EventFaults::default()
    };
    let cam = ros_camera(Pacing::AsFastAsPossible, faults).unwrap();
    let mut stream = EventStream::new(cam, TimePolicy::Monotonic).unwrap();
    let d = drain(&mut stream);
    let log = stream.camera().fault_log();
    assert!(
        log.edges_removed > 10 && log.edges_duplicated > 10,
        "{log:?}"
    );
    assert_eq!(d.events, clean.events, "CD events are untouched");
    assert_eq!(
        d.triggers.len() as u64,
        clean.triggers.len() as u64 - log.edges_removed + log.edges_duplicated
    );
    let got = clean_channel(&d.triggers, 6, &config).unwrap().stats;
    assert_eq!(
        got.exact_duplicates - base.exact_duplicates,
        log.edges_duplicated as usize,
        "{got:?}"
    );
    assert_eq!(
        got.filled() - base.filled(),
        log.edges_removed as usize,
        "{got:?}"
    );

    // A disabled trigger-in removes its channel; the removal is counted, not silent.
    let mut cam = ros_camera(Pacing::AsFastAsPossible, EventFaults::none()).unwrap();
    let ti = cam.trigger_input().unwrap();
    assert!(ti.set_enabled(3, true).is_err(), "no such channel");
    ti.set_enabled(6, false).unwrap();
    assert!(!ti.is_enabled(6));
    let mut stream = EventStream::new(cam, TimePolicy::Monotonic).unwrap();
    let d = drain(&mut stream);
    assert!(d.triggers.is_empty());
    assert_eq!(stream.camera().fault_log().edges_filtered, 4_157);
}

#[test]
fn a_consumer_that_holds_every_buffer_causes_an_overflow() {
    let Some(mut cam) = ros_camera(Pacing::AsFastAsPossible, EventFaults::none()) else {
        return;
    };
    let mut settings = cam.settings().clone();
    settings.transfer.ring_buffers = 4;
    cam.configure(&settings).unwrap();
    cam.start().unwrap();
    let held: Vec<_> = (0..4).map(|_| cam.next_packet(WAIT).unwrap()).collect();
    match cam.next_packet(WAIT) {
        Err(DeviceError::Overflow {
            lost_packets: 1,
            lost_bytes: Some(b),
            ..
        }) => assert!(b > 0),
        other => panic!("{other:?}"),
    }
    assert_eq!(cam.fault_log().pool_exhausted, 1);
    drop(held);
    let p = cam.next_packet(WAIT).unwrap();
    assert_eq!(p.index, 5, "index 4 was lost");
    settings.transfer.ring_buffers = 0;
    let err = cam.configure(&settings).unwrap_err().to_string();
    assert!(
        err.contains("transfer.ring_buffers") && err.contains("= 0"),
        "{err}"
    );
}

// ---- sequences -------------------------------------------------------------------------

const STROBE: u8 = 0;
const PERIOD_US: i64 = 10_000;
const EXPOSURE_US: i64 = 3_000;

struct Synthetic {
    events: EventBuffer,
    triggers: Vec<TriggerEvent>,
    frames: Vec<(FrameMeta, Image)>,
}

/// CD events, a GS strobe (rising = exposure start) and one Mono16 frame per exposure, with
/// device timestamps on a GS clock (ns) offset from the event clock.
fn synthetic(frames: usize) -> Synthetic {
    let mut events = EventBuffer::new();
    let t0 = 5_000_000i64;
    let span = frames as i64 * PERIOD_US + PERIOD_US;
    let mut state = 1u64;
    let mut t = t0;
    while t < t0 + span {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let r = state >> 33;
        t += (r % 7) as i64;
        events.push((r % 640) as u16, ((r >> 10) % 480) as u16, t, r & 1 == 1);
    }
    let mut triggers = Vec::new();
    let mut list = Vec::new();
    for k in 0..frames {
        let start = t0 + 2_000 + k as i64 * PERIOD_US;
        let end = start + EXPOSURE_US;
        triggers.extend(pulse(STROBE, start, end));
        let layout = ImageLayout::new(16, 12, PixelFormat::Mono16);
        let samples: Vec<u16> = (0..16 * 12).map(|i| (i * 331 + k * 7919) as u16).collect();
        let meta = FrameMeta {
            frame_id: 1_000 + k as u64,
            device_ns: 90_000_000_000 + (start - t0) * 1_000,
            host_ns: Some(1_700_000_000_000_000_000 + (start - t0) * 1_000),
            exposure: Some(ExposureWindow {
                start,
                end,
                origin: WindowOrigin::Measured,
            }),
        };
        list.push((meta, Image::from_u16(layout, &samples).unwrap()));
    }
    Synthetic {
        events,
        triggers,
        frames: list,
    }
}

fn seq_manifest() -> Manifest {
    let mut m = Manifest::new(
        EventSensor::new(VGA),
        Some(FrameSensor::new(16, 12, PixelFormat::Mono16)),
    );
    m.rig.strobe_channel = Some(STROBE);
    m
}

fn write_synthetic(dir: &Path, s: &Synthetic) {
    write_interleaved(
        dir,
        &seq_manifest(),
        flush_options(),
        &s.events,
        &s.triggers,
        &s.frames,
    );
}

/// `synthetic(frames)` written as the sequence `seq` in a new temporary folder (removed when
/// the returned guard drops).
fn synthetic_sequence(frames: usize) -> (Synthetic, tempfile::TempDir, PathBuf) {
    let s = synthetic(frames);
    let dir = tempfile::tempdir().unwrap();
    let seq = dir.path().join("seq");
    write_synthetic(&seq, &s);
    (s, dir, seq)
}

/// A minimal recorder: drains both mock cameras into a new sequence.
fn record(rig: MockRig, out: &Path) -> (MockRig, u64) {
    let MockRig {
        events,
        frames,
        reader,
    } = rig;
    let mut frames = frames.unwrap();
    let mut w = SequenceWriter::create(out, &reader.manifest().clone(), flush_options()).unwrap();
    let mut stream = EventStream::new(events, TimePolicy::Monotonic).unwrap();
    stream.camera_mut().start().unwrap();
    frames.start().unwrap();
    let (mut ev, mut tr) = (EventBuffer::new(), Vec::new());
    let mut losses = 0;
    loop {
        ev.clear();
        tr.clear();
        match stream.next_events(WAIT, &mut ev, &mut tr) {
            Ok(_) => w.write_events(ev.as_slice(), &tr).unwrap(),
            Err(DeviceError::EndOfStream { .. }) => break,
            Err(e) if e.is_recoverable() => losses += 1,
            Err(e) => panic!("{e}"),
        }
    }
    loop {
        match frames.next_frame(WAIT) {
            Ok(f) => {
                let original = reader
                    .frames()
                    .iter()
                    .find(|r| r.frame_id == f.info.id)
                    .unwrap();
                let mut meta = FrameMeta::from(&f.info);
                meta.exposure = original.exposure;
                w.write_frame(&meta, f.image().unwrap()).unwrap();
            }
            Err(DeviceError::EndOfStream { .. }) => break,
            Err(e) => panic!("{e}"),
        }
    }
    w.finish().unwrap();
    let events = stream.into_camera();
    (
        MockRig {
            events,
            frames: Some(frames),
            reader,
        },
        losses,
    )
}

#[test]
fn a_replayed_sequence_records_back_exactly() {
    let s = synthetic(30);
    let dir = tempfile::tempdir().unwrap();
    let original = dir.path().join("original");
    write_synthetic(&original, &s);
    let options = ReplayOptions {
        packet_bytes: 6_000,
        ..ReplayOptions::default()
    };
    let mut rig = MockRig::from_sequence(&original, &options).unwrap();
    assert_eq!(rig.events.info().geometry, VGA);
    let channels = rig.events.trigger_input().unwrap().channels().to_vec();
    assert_eq!(
        channels,
        vec![TriggerChannel {
            id: STROBE,
            name: "strobe".into()
        }]
    );
    let copy = dir.path().join("copy");
    let (_, losses) = record(rig, &copy);
    assert_eq!(losses, 0);

    let a = SequenceReader::open(&original).unwrap();
    let b = SequenceReader::open(&copy).unwrap();
    assert!(b.recovery().is_clean(), "{:?}", b.recovery().lines());
    assert_eq!(
        b.manifest().status.digests,
        a.manifest().status.digests,
        "all four digests"
    );
    let (events, triggers) = b.event_reader().unwrap().read_all().unwrap();
    assert_eq!(events, s.events);
    assert_eq!(triggers, s.triggers);
    assert_eq!(b.frames().len(), s.frames.len());
    for (i, (meta, img)) in s.frames.iter().enumerate() {
        assert_eq!(&b.frames()[i].meta(), meta, "timestamps exactly");
        assert_eq!(&b.read_frame(i).unwrap(), img, "pixel-exact");
    }
}

#[test]
fn a_sequence_replays_in_real_time_on_one_clock() {
    let (_, _dir, seq) = synthetic_sequence(10);
    let speed = 4.0;
    let options = ReplayOptions {
        pacing: Pacing::RealTime { speed },
        packet_bytes: 4_000,
        ..ReplayOptions::default()
    };
    let MockRig {
        mut events, frames, ..
    } = MockRig::from_sequence(&seq, &options).unwrap();
    let mut frames = frames.unwrap();
    let t = Instant::now();
    events.start().unwrap();
    frames.start().unwrap();
    let mut arrivals = Vec::new();
    while let Ok(f) = frames.next_frame(WAIT) {
        arrivals.push((f.info.id, t.elapsed()));
    }
    // Frame k is due at its exposure end: (2 ms + k·10 ms + 3 ms) / speed after the start.
    for &(id, at) in &arrivals {
        let k = (id - 1_000) as f64;
        let due = Duration::from_secs_f64((5_000.0 + k * PERIOD_US as f64) * 1e-6 / speed);
        assert!(at >= due.mul_f64(0.95), "frame {id} at {at:?}, due {due:?}");
    }
    // The event stream is on the same clock: it is already due, so it drains quickly.
    let mut n = 0;
    while events.next_packet(WAIT).is_ok() {
        n += 1;
    }
    assert!(n > 10);
}

/// A frame's file is read and decoded before the frame is due, while the camera waits, so the
/// decode does not delay its delivery: here frame 1's file is gone by the time it is due, and
/// the frame still arrives (read while a short `next_frame` timed out waiting for it).
#[test]
fn a_frame_is_read_before_it_is_due() {
    let (s, _dir, seq) = synthetic_sequence(3);
    let second = seq.join(&SequenceReader::open(&seq).unwrap().frames()[1].file);
    // At speed 0.05, frame 0 is due 100 ms after the start and frame 1 300 ms.
    let options = ReplayOptions {
        pacing: Pacing::RealTime { speed: 0.05 },
        ..ReplayOptions::default()
    };
    let mut frames = MockRig::from_sequence(&seq, &options)
        .unwrap()
        .frames
        .unwrap();
    frames.start().unwrap();
    assert_eq!(frames.next_frame(WAIT).unwrap().info.id, 1_000);
    let early = frames.next_frame(Duration::from_millis(1)).unwrap_err();
    assert!(matches!(early, DeviceError::Timeout { .. }), "{early}");
    std::fs::remove_file(&second).unwrap();
    let f = frames.next_frame(WAIT).unwrap();
    assert_eq!(f.info.id, 1_001);
    assert_eq!(f.pixels.as_slice(), s.frames[1].1.bytes());
    assert_eq!(frames.stats().timeouts, 1);
    // Frame 2's file is read when frame 2 is asked for.
    assert_eq!(frames.next_frame(WAIT).unwrap().info.id, 1_002);
}

#[test]
fn dropped_frames_and_clock_drift_are_seen_by_trigger_sync() {
    let (s, _dir, seq) = synthetic_sequence(120);
    let drift_ppm = 80.0;
    let options = ReplayOptions {
        frame_faults: FrameFaults {
            seed: 5,
            drop_frame: 0.06,
            drift_ppm,
            offset_ns: 123_456_000,
            ..FrameFaults::default()
        },
        ..ReplayOptions::default()
    };
    let MockRig { events, frames, .. } = MockRig::from_sequence(&seq, &options).unwrap();
    let mut frames = frames.unwrap();
    frames.start().unwrap();
    let mut stamps = Vec::new();
    let mut lost_before = 0;
    while let Ok(f) = frames.next_frame(WAIT) {
        lost_before += f.info.lost_before;
        stamps.push(FrameStamp {
            id: f.info.id,
            device_t: f.info.device_ns.div_euclid(1000),
        });
    }
    let log = frames.fault_log();
    assert!(log.frames_dropped >= 3, "{log:?}");
    assert_eq!(frames.stats().frames_lost, log.frames_dropped);
    assert_eq!(lost_before, log.frames_dropped);
    let gaps: u64 = stamps
        .windows(2)
        .map(|w| w[1].id - w[0].id - 1)
        .sum::<u64>()
        + (stamps[0].id - 1_000);
    let tail = 1_000 + 119 - stamps.last().unwrap().id;
    assert_eq!(gaps + tail, log.frames_dropped);

    let mut stream = EventStream::new(events, TimePolicy::Monotonic).unwrap();
    let d = drain(&mut stream);
    let sync = sync_frames(&d.triggers, STROBE, &stamps, &SyncConfig::default()).unwrap();
    assert_eq!(
        sync.summary.dropped_with_window as u64, log.frames_dropped,
        "{:?}",
        sync.summary
    );
    let drift = sync.clock.model.drift_ppm();
    assert!(
        (drift - drift_ppm).abs() < 1.0,
        "fitted drift {drift} ppm, injected {drift_ppm}"
    );
    assert!(
        sync.summary.max_abs_residual_us <= 1.0,
        "{:?}",
        sync.summary
    );
    for f in &sync.frames {
        let want = s.frames[(f.frame_id - 1_000) as usize].0.exposure.unwrap();
        assert_eq!((f.window.start, f.window.end), (want.start, want.end));
    }
}

#[test]
fn frame_faults_disconnect_and_buffer_starvation() {
    let (_, _dir, seq) = synthetic_sequence(12);
    let options = ReplayOptions {
        frame_buffers: 2,
        frame_faults: FrameFaults {
            disconnect_at_frame: Some(8),
            ..FrameFaults::default()
        },
        ..ReplayOptions::default()
    };
    let mut frames = MockRig::from_sequence(&seq, &options)
        .unwrap()
        .frames
        .unwrap();
    assert!(
        matches!(
            frames.next_frame(WAIT),
            Err(DeviceError::InvalidState { .. })
        ),
        "not started"
    );
    let mut settings = frames.settings();
    assert_eq!(settings.pixel_format, PixelFormat::Mono16);
    assert_eq!(settings.exposure_us, EXPOSURE_US as f64);
    settings.pixel_format = PixelFormat::Mono8;
    let err = frames.configure(&settings).unwrap_err().to_string();
    assert!(
        err.contains("pixel_format") && err.contains("Mono8"),
        "{err}"
    );
    frames.start().unwrap();
    let a = frames.next_frame(WAIT).unwrap();
    let b = frames.next_frame(WAIT).unwrap();
    assert_eq!(frames.pool().available(), 0, "two buffers, both lent");
    drop(a);
    let c = frames.next_frame(WAIT).unwrap();
    assert_eq!(
        (b.info.id, c.info.id),
        (1_001, 1_002),
        "a returned buffer is reused"
    );
    drop((b, c));
    let mut ids = Vec::new();
    let err = loop {
        match frames.next_frame(WAIT) {
            Ok(f) => ids.push(f.info.id),
            Err(e) => break e,
        }
    };
    assert_eq!(ids, vec![1_003, 1_004, 1_005, 1_006, 1_007]);
    assert!(matches!(err, DeviceError::Disconnected { .. }), "{err}");
    assert!(frames.start().is_err());

    // Starvation: the one buffer is held, so every later frame is dropped.
    let mut frames = MockRig::from_sequence(
        &seq,
        &ReplayOptions {
            frame_buffers: 1,
            ..ReplayOptions::default()
        },
    )
    .unwrap()
    .frames
    .unwrap();
    frames.start().unwrap();
    let first = frames.next_frame(WAIT).unwrap();
    let second = frames.next_frame(WAIT).unwrap_err();
    assert!(
        matches!(second, DeviceError::EndOfStream { .. }),
        "every later frame was dropped: {second}"
    );
    assert_eq!(frames.stats().frames_lost_no_buffer, 11);
    assert_eq!(frames.fault_log().pool_exhausted, 11);
    drop(first);
}

#[test]
fn bad_replay_inputs_name_the_file_and_value() {
    let dir = tempfile::tempdir().unwrap();
    let stream = dir.path().join("s.evt3");
    let chunks = dir.path().join("s.chunks.txt");
    std::fs::write(&stream, [0u8; 10]).unwrap();
    std::fs::write(&chunks, "# host_ns bytes\n1 4\n2 x\n").unwrap();
    let err = ChunkedStream::load(&stream, &chunks)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("s.chunks.txt") && err.contains("line 3 byte_count") && err.contains("\"x\""),
        "{err}"
    );
    std::fs::write(&chunks, "1 4\n2 4\n").unwrap();
    let err = ChunkedStream::load(&stream, &chunks)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("sum of byte counts") && err.contains("10 bytes"),
        "{err}"
    );
    std::fs::write(&chunks, "1 4\n2 6\n").unwrap();
    let ok = ChunkedStream::load(&stream, &chunks).unwrap();
    let clock = Arc::new(ReplayClock::new(Pacing::RealTime { speed: -1.0 }));
    let err =
        MockEventCamera::from_chunks(ok.clone(), Some(VGA), vec![], clock, EventFaults::none())
            .unwrap_err();
    assert!(err.to_string().contains("speed = -1"), "{err}");
    let clock = Arc::new(ReplayClock::new(Pacing::AsFastAsPossible));
    let err =
        MockEventCamera::from_chunks(ok.clone(), None, vec![], clock.clone(), EventFaults::none())
            .unwrap_err();
    assert!(err.to_string().contains("geometry"), "{err}");
    let bad = EventFaults {
        drop_packet: 1.5,
        ..EventFaults::default()
    };
    let err = MockEventCamera::from_chunks(ok, Some(VGA), vec![], clock, bad).unwrap_err();
    assert!(
        err.to_string().contains("drop_packet") && err.to_string().contains("1.5"),
        "{err}"
    );
    let err = MockRig::from_sequence(&dir.path().join("nope"), &ReplayOptions::default())
        .err()
        .unwrap();
    assert!(err.to_string().contains("nope"), "{err}");
}
