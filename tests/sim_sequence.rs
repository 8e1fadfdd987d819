//! Simulated sequences: writing (`SimSequenceWriter`), reading back (`SimSequence`), and the
//! errors a damaged or non-simulated folder gives.
use crate::common;

use std::path::Path;

use evshutter::image::io::{from_rig_image, to_rig_image};
use evshutter::image::Transfer;
use evshutter::rig::device::PixelFormat;
use evshutter::rig::events::{EventBuffer, Geometry, TriggerEvent};
use evshutter::rig::sequence::{Durability, SequenceReader, WriterOptions};
use evshutter::sim::builtin;
use evshutter::sim::output::{
    render_frame, FramePlan, RenderedFrame, SimSequence, SimSequenceOptions, SimSequenceWriter,
    SimulationInfo,
};
use evshutter::sim::spec::BuildOptions;
use evshutter::timing::RowTiming;

const READOUT: i64 = 4_000;
const BLUR: i64 = 3_001;

fn info() -> SimulationInfo {
    SimulationInfo {
        generator: SimulationInfo::generator_name(),
        scene: "demo".into(),
        seed: 42,
        contrast_pos: 0.2,
        contrast_neg: 0.25,
        threshold_sigma: 0.03,
        refractory_us: 100,
        shot_noise_hz: 0.0,
        leak_hz: 0.1,
        log_eps: 1e-3,
        blurry_exposure_us: BLUR,
        event_to_frame: Some([1.0, 0.0, 2.0, 0.0, 1.0, -1.5, 0.0, 0.0, 1.0]),
        source_frames: None,
    }
}

fn frames() -> Vec<RenderedFrame> {
    let scene = builtin::scene(
        "demo",
        &BuildOptions {
            width: Some(96),
            ..BuildOptions::default()
        },
    )
    .unwrap();
    (0..3)
        .map(|k| {
            let t0 = 10_000 + 20_000 * k as i64;
            let plan = FramePlan {
                frame_id: 100 + k,
                first_row_mid_us: t0,
                gt_refs_us: vec![t0 + READOUT / 2, t0],
            };
            render_frame(&scene, &plan, READOUT, BLUR).unwrap()
        })
        .collect()
}

/// A few events per frame span, in time order.
fn events(k: usize) -> EventBuffer {
    let mut e = EventBuffer::new();
    for i in 0..20u16 {
        let t = 8_000 + 20_000 * k as i64 + i as i64 * 300;
        e.push(i * 4 % 96, i * 3 % 62, t, i % 3 == 0);
    }
    e
}

fn write(dir: &Path, frames: &[RenderedFrame]) {
    let mut opts = SimSequenceOptions::new(96, 62, READOUT, Geometry::new(96, 62), info());
    opts.writer = WriterOptions {
        durability: Durability::Flush,
        ..WriterOptions::default()
    };
    let mut w = SimSequenceWriter::create(dir, &opts).unwrap();
    for (k, f) in frames.iter().enumerate() {
        let trig = [TriggerEvent {
            t: f.first_row_mid_us,
            channel: 0,
            rising: true,
        }];
        w.write_events(events(k).as_slice(), &trig).unwrap();
        w.write_frame(f).unwrap();
    }
    assert_eq!(w.frames(), frames.len() as u64);
    w.finish().unwrap();
}

/// What the 16-bit sRGB files hold of a rendered image, decoded (pixel-exact both ways).
fn stored(img: &evshutter::image::FloatImage) -> evshutter::image::FloatImage {
    from_rig_image(
        &to_rig_image(img, PixelFormat::Rgb16, Transfer::Srgb),
        Transfer::Srgb,
    )
    .unwrap()
}

#[test]
fn a_simulated_sequence_round_trips() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("seq");
    let frames = frames();
    write(&dir, &frames);

    let seq = SimSequence::open(&dir).unwrap();
    assert!(
        seq.sequence().recovery().is_clean(),
        "{:?}",
        seq.sequence().recovery().lines()
    );
    assert_eq!(seq.len(), 3);
    assert_eq!(seq.simulation(), &info());
    assert_eq!(seq.transfer(), Transfer::Srgb);
    assert_eq!(seq.readout_us(), READOUT);
    let sensor = seq.sequence().manifest().frame_sensor.clone().unwrap();
    assert_eq!(sensor.shutter.as_deref(), Some("rolling"));
    assert_eq!(sensor.readout_us, Some(READOUT));
    assert_eq!(sensor.transfer.as_deref(), Some("srgb"));
    for (i, f) in frames.iter().enumerate() {
        let r = &seq.frames()[i];
        assert_eq!(r.frame_id, f.frame_id);
        assert_eq!(
            r.sharp,
            RowTiming::new(62, f.first_row_mid_us, READOUT, 0).unwrap()
        );
        assert_eq!(
            r.blurry,
            RowTiming::new(62, f.first_row_mid_us, READOUT, BLUR).unwrap()
        );
        assert_eq!(seq.read_sharp(i).unwrap(), stored(&f.sharp));
        assert_eq!(seq.read_blurry(i).unwrap(), stored(&f.blurry));
        assert_ne!(seq.read_sharp(i).unwrap(), seq.read_blurry(i).unwrap());
        assert_eq!(r.gt.len(), 2);
        for (j, (t_ref, img)) in f.gt.iter().enumerate() {
            let (t, got) = seq.read_gt(i, j).unwrap();
            assert_eq!(t, *t_ref);
            assert_eq!(got, stored(img));
        }
        assert!(seq.read_gt(i, 2).is_err());
        // The events of this frame's span come back through the index.
        let mut ev = EventBuffer::new();
        let mut trig = Vec::new();
        let t0 = 8_000 + 20_000 * i as i64;
        seq.sequence()
            .read_window(t0, t0 + 20_000, &mut ev, &mut trig)
            .unwrap();
        assert_eq!(ev, events(i));
        assert_eq!(trig.len(), 1);
        assert_eq!(trig[0].t, f.first_row_mid_us);
    }
    assert!(seq.read_sharp(3).is_err());
    // frames.csv holds row 0's window: start = end = t_0 for the sharp frames.
    let plain = SequenceReader::open(&dir).unwrap();
    let w = plain.frames()[1].exposure.unwrap();
    assert_eq!((w.start, w.end), (30_000, 30_000));

    // Equal inputs, equal files: all but the manifest and the `% date` line of the events'
    // header, which carry the time of writing (they differ when the runs straddle a second).
    let again = tmp.path().join("again");
    write(&again, &frames);
    for file in [
        "sim/blurry.csv",
        "sim/gt.csv",
        "frames.csv",
        "events.raw",
        "frames/000002.png",
        "sim/blurry/000001.png",
        "sim/gt/000002_01.png",
    ] {
        assert_eq!(
            common::without_dates(&dir.join(file)),
            common::without_dates(&again.join(file)),
            "{file}"
        );
    }
}

#[test]
fn damaged_or_plain_sequences_give_clear_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let good = tmp.path().join("good");
    let frames = frames();
    write(&good, &frames);
    let case = |name: &str, damage: &dyn Fn(&Path), expect: &[&str]| {
        let dir = tmp.path().join(name);
        common::copy_dir(&good, &dir);
        damage(&dir);
        let e = match SimSequence::open(&dir) {
            Ok(_) => panic!("{name}: opened"),
            Err(e) => e.to_string(),
        };
        eprintln!("{name}: {e}");
        for s in expect {
            assert!(e.contains(s), "{name}: {e:?} lacks {s:?}");
        }
    };
    case(
        "no blurry table",
        &|d| std::fs::remove_file(d.join("sim/blurry.csv")).unwrap(),
        &["sim/blurry.csv", "missing"],
    );
    case(
        "no gt file",
        &|d| std::fs::remove_file(d.join("sim/gt/000001_00.png")).unwrap(),
        &["sim/gt/000001_00.png", "sim/gt.csv line 4"],
    );
    case(
        "torn blurry file",
        &|d| {
            let p = d.join("sim/blurry/000002.png");
            let b = std::fs::read(&p).unwrap();
            std::fs::write(&p, &b[..b.len() / 2]).unwrap();
        },
        &["sim/blurry/000002.png", "not whole"],
    );
    let edit_manifest = |from: &'static str, to: &'static str| {
        move |d: &Path| {
            let p = d.join("sequence.toml");
            let t = std::fs::read_to_string(&p).unwrap();
            assert!(t.contains(from), "{from} not in manifest:\n{t}");
            std::fs::write(&p, t.replacen(from, to, 1)).unwrap();
        }
    };
    case(
        "no contrast key",
        &edit_manifest("contrast_pos = ", "contrast_pos_old = "),
        &["simulation.contrast_pos", "missing"],
    );
    case(
        "global shutter",
        &edit_manifest("shutter = \"rolling\"", "shutter = \"global\""),
        &["frame_sensor.shutter", "rolling"],
    );
    case(
        "no readout",
        &edit_manifest("readout_us = 4000", ""),
        &["frame_sensor.readout_us", "missing"],
    );
    case(
        "wrong blurry window",
        &|d| {
            let p = d.join("sim/blurry.csv");
            let t = std::fs::read_to_string(&p).unwrap();
            // Frame 1: t_0 = 30 000, window [28 500, 31 501) → shift it by one µs.
            std::fs::write(&p, t.replacen("28500,31501", "28501,31502", 1)).unwrap();
        },
        &["sim/blurry.csv", "line 3", "exposure_start_us", "28501"],
    );
    case(
        "short blurry table",
        &|d| {
            let p = d.join("sim/blurry.csv");
            let t = std::fs::read_to_string(&p).unwrap();
            let keep: Vec<&str> = t.lines().take(3).collect();
            std::fs::write(&p, keep.join("\n") + "\n").unwrap();
        },
        &["sim/blurry.csv", "2 rows for 3 frames", "102"],
    );
}

#[test]
fn the_writer_refuses_bad_frames() {
    let tmp = tempfile::tempdir().unwrap();
    let mut frames = frames();
    let opts = SimSequenceOptions::new(96, 62, READOUT, Geometry::new(96, 62), info());
    let mut w = SimSequenceWriter::create(&tmp.path().join("a"), &opts).unwrap();
    // Wrong size.
    let mut small = frames[0].clone();
    small.blurry = evshutter::image::FloatImage::zeros(10, 10, 3).unwrap();
    let e = w.write_frame(&small).unwrap_err().to_string();
    assert!(
        e.contains("blurry image") && e.contains("10x10") && e.contains("96x62"),
        "{e}"
    );
    // A blurry window before time 0.
    frames[0].first_row_mid_us = 1_000;
    let e = w.write_frame(&frames[0]).unwrap_err().to_string();
    assert!(e.contains("t_0") && e.contains("1000"), "{e}");
    // A seed TOML cannot hold.
    let mut bad = info();
    bad.seed = u64::MAX;
    let opts = SimSequenceOptions::new(96, 62, READOUT, Geometry::new(96, 62), bad);
    let e = SimSequenceWriter::create(&tmp.path().join("b"), &opts)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("simulation.seed"), "{e}");
}
