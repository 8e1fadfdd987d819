//! `evshutter simulate --frames DIR`: a simulated sequence from a folder of GS frames.
//!
//! The GS frames are rendered by the exact scene renderer, so the simulated sharp RS, blurry
//! RS and GS ground truth can be compared with the renderer's exact images of the same row
//! timings; the sequence is read back with the sequence readers, and two runs with one seed
//! must give the same files.
use std::path::{Path, PathBuf};
use std::process::Command;

use crate::common;

use evshutter::bench::evaluate::{default_cases, evaluate, summarise, summary_table};
use evshutter::correct::metrics::psnr;
use evshutter::correct::Options;
use evshutter::image::io::save_png;
use evshutter::image::{FloatImage, Transfer};
use evshutter::rig::events::EventBuffer;
use evshutter::sim::events::EventSimConfig;
use evshutter::sim::from_frames::{plan_frames, simulate_frames, FramesSimSettings};
use evshutter::sim::interpolate::{FolderOptions, GsSequence, RefTime, RsFrames, RsSimSettings};
use evshutter::sim::output::SimSequence;
use evshutter::sim::spec::{parse_scene, BuildOptions};
use evshutter::sim::{render_gs, render_rs, Scene};
use evshutter::timing::RowTiming;

use crate::common::{harmful_frames, HARM_DB};

/// A camera panning right at 6 px per 160 fps frame with a little vertical shake, over a
/// colour-noise plane.
const SPEC: &str = r#"
name = "pan-for-frames"
width = 128
height = 80
seed = 3
[background]
texture = { kind = "noise", size = 512, cell = 32, octaves = 4 }
[background.motion]
tx = { velocity = 960 }
ty = { profile = "oscillating", amplitude = 3, freq_hz = 8 }
"#;
const GS_FRAMES: usize = 8;
const FRAME_US: i64 = 6_250;
const T_FIRST: i64 = 200_000;
const READOUT: i64 = 12_000;
const EXPOSURE: i64 = 3_000;
const RS_FPS: f64 = 80.0;
/// Columns left out of image comparisons: new content enters there (6 px per frame).
const MARGIN: usize = 8;

fn scene() -> Scene {
    parse_scene(SPEC, "test spec", &BuildOptions::default()).unwrap()
}

/// Renders the GS folder: `frame_K.png` (16-bit sRGB) and `timestamps.txt` in µs.
fn write_gs_folder(scene: &Scene, dir: &Path) {
    let mut times = String::new();
    for k in 0..GS_FRAMES {
        let t = T_FIRST + k as i64 * FRAME_US;
        save_png(
            &dir.join(format!("frame_{k}.png")),
            &render_gs(scene, t),
            16,
            Transfer::Srgb,
        )
        .unwrap();
        times.push_str(&format!("{t}\n"));
    }
    std::fs::write(dir.join("timestamps.txt"), times).unwrap();
}

fn crop(img: &FloatImage) -> FloatImage {
    let (w, h, c) = img.dims();
    FloatImage::from_fn(w - 2 * MARGIN, h, c, |x, y, p| {
        p.copy_from_slice(img.pixel(x + MARGIN, y))
    })
    .unwrap()
}

/// PSNR in linear light, data range 1, margins left out.
fn score(got: &FloatImage, want: &FloatImage) -> f64 {
    psnr(&crop(got), &crop(want), 1.0).unwrap()
}

fn simulate_cli(gs: &Path, out: &Path) {
    let status = Command::new(env!("CARGO_BIN_EXE_evshutter"))
        .args(["simulate", "--frames"])
        .arg(gs)
        .arg("-o")
        .arg(out)
        .args([
            "--fps",
            &RS_FPS.to_string(),
            "--readout-us",
            &READOUT.to_string(),
            "--exposure-us",
            &EXPOSURE.to_string(),
            "--t-ref",
            "middle,first",
            "--events",
            "noisy",
            "--seed",
            "5",
            "--no-fsync",
        ])
        .status()
        .unwrap();
    assert!(status.success(), "evshutter simulate --frames failed");
}

/// Every file under `dir`, relative, sorted.
fn files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push(p.strip_prefix(dir).unwrap().to_path_buf());
            }
        }
    }
    out.sort();
    out
}

#[test]
fn simulate_from_gs_frames_matches_the_renderer_and_is_deterministic() {
    let scene = scene();
    let gs = tempfile::tempdir().unwrap();
    write_gs_folder(&scene, gs.path());
    let outs = tempfile::tempdir().unwrap();
    let (a, b) = (outs.path().join("a"), outs.path().join("b"));
    simulate_cli(gs.path(), &a);

    let seq = SimSequence::open(&a).unwrap();
    // RS frames every 12.5 ms from the earliest whose blurry exposure starts at the first GS
    // frame: 200 000 + 1 500, …, as many as end by the last GS frame (243 750 µs).
    let t0s: Vec<i64> = seq
        .frames()
        .iter()
        .map(|f| f.sharp.first_row_mid_us)
        .collect();
    assert_eq!(t0s, vec![201_500, 214_000, 226_500]);
    assert_eq!(seq.readout_us(), READOUT);
    let info = seq.simulation();
    assert_eq!(info.blurry_exposure_us, EXPOSURE);
    assert_eq!(info.seed, 5);
    let src = info
        .source_frames
        .as_ref()
        .expect("[simulation] source_frames");
    assert_eq!(src.frames, GS_FRAMES as u64);
    assert_eq!(src.interpolation, "adaptive:1,max_steps=256");
    assert!(src.timestamps.ends_with("timestamps.txt"), "{src:?}");
    let manifest = seq.sequence().manifest();
    let sensor = manifest.frame_sensor.as_ref().unwrap();
    assert_eq!((sensor.width, sensor.height), (128, 80));
    assert_eq!(sensor.frame_rate_hz, Some(RS_FPS));

    let mut sharp_db = Vec::new();
    for (i, f) in seq.frames().iter().enumerate() {
        let t0 = f.sharp.first_row_mid_us;
        assert_eq!(f.sharp, RowTiming::new(80, t0, READOUT, 0).unwrap());
        assert_eq!(f.blurry, RowTiming::new(80, t0, READOUT, EXPOSURE).unwrap());
        let refs: Vec<i64> = f.gt.iter().map(|g| g.t_ref_us).collect();
        assert_eq!(refs, vec![f.sharp.middle_mid_us(), t0]);
        let sharp = seq.read_sharp(i).unwrap();
        let blurry = seq.read_blurry(i).unwrap();
        let s = score(&sharp, &render_rs(&scene, &f.sharp).unwrap());
        let bl = score(&blurry, &render_rs(&scene, &f.blurry).unwrap());
        let (t_ref, gt) = seq.read_gt(i, 0).unwrap();
        let g = score(&gt, &render_gs(&scene, t_ref));
        // The same rows 1 ms (≈ 1 px) late: what a timing error costs.
        let late = RowTiming::new(80, t0 + 1_000, READOUT, 0).unwrap();
        let off = score(&sharp, &render_rs(&scene, &late).unwrap());
        eprintln!(
            "frame {i}: sharp RS {s:.2} dB (rows 1 ms late: {off:.2} dB), blurry RS {bl:.2} dB, \
             GS at t_ref {g:.2} dB"
        );
        // The interpolated images carry the flow's and the bilinear resampling's small errors;
        // measured 55–60 dB, so 48 dB leaves room for other platforms' float rounding.
        assert!(s > 48.0 && bl > 48.0 && g > 48.0, "{s} {bl} {g}");
        assert!(
            off < s - 10.0,
            "a 1 ms timing error is not visible: {off} vs {s}"
        );
        sharp_db.push(s);
    }

    // Events: non-empty, time-ordered, within the GS frames' span, on the frame grid.
    let reader = seq.sequence();
    assert_eq!(
        (reader.geometry().width, reader.geometry().height),
        (128, 80)
    );
    let mut events = EventBuffer::new();
    reader
        .read_window(0, i64::MAX, &mut events, &mut Vec::new())
        .unwrap();
    assert!(events.len() > 1000, "{} events", events.len());
    assert!(
        events.t.windows(2).all(|w| w[0] <= w[1]),
        "events out of order"
    );
    let last = T_FIRST + (GS_FRAMES as i64 - 1) * FRAME_US;
    assert!(events.t[0] > T_FIRST && *events.t.last().unwrap() <= last);
    // Both polarities, spread over the whole span.
    let on = events.on.iter().filter(|&&p| p).count();
    assert!(on > 0 && on < events.len());
    assert!(events.t[0] < T_FIRST + FRAME_US && *events.t.last().unwrap() > last - FRAME_US);

    // Determinism: a second run gives the same files, byte for byte, except the dates of the
    // manifest (`created`, `finished`) and of the EVT 3.0 header (`% date`).
    simulate_cli(gs.path(), &b);
    let (fa, fb) = (files(&a), files(&b));
    assert_eq!(fa, fb);
    assert!(fa.iter().any(|f| f.starts_with("sim/gt")));
    for f in &fa {
        let same = if f.extension().is_some_and(|e| e == "toml" || e == "raw") {
            common::without_dates(&a.join(f)) == common::without_dates(&b.join(f))
        } else if f.extension().is_some_and(|e| e == "sums") {
            // Block 0's CRC covers the header and so its `% date` line (it differs when the
            // runs straddle a second); every other line must match, and each run's sums must
            // hold for its own stream.
            without_first_block(&a.join(f)) == without_first_block(&b.join(f))
        } else {
            std::fs::read(a.join(f)).unwrap() == std::fs::read(b.join(f)).unwrap()
        };
        assert!(
            same,
            "{} differs between two runs with one seed",
            f.display()
        );
    }
    for dir in [&a, &b] {
        let check = SimSequence::open(dir)
            .unwrap()
            .sequence()
            .check_sums()
            .unwrap()
            .expect("events.sums written");
        assert!(check.ok(), "{}: {:?}", dir.display(), check.problems());
    }
}

/// The lines of an `events.sums` less the first block's CRC (line 4, after the magic,
/// `block_bytes` and `file_bytes`).
fn without_first_block(path: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    assert!(lines.len() >= 4, "{}: {text}", path.display());
    lines.remove(3);
    lines
}

fn settings(readout_us: i64) -> FramesSimSettings {
    FramesSimSettings {
        rs: RsSimSettings {
            readout_us,
            exposure_us: 0,
            frames: RsFrames::Every { period_us: 10_000 },
            t_refs: vec![RefTime::MiddleRow],
            ..RsSimSettings::default()
        },
        max_frames: None,
        frame_rate_hz: Some(100.0),
        events: EventSimConfig::clean(),
        event_sensor: None,
        source_folder: "gs".into(),
        source_timestamps: "gs/timestamps.txt".into(),
        writer: Default::default(),
    }
}

#[test]
fn bad_gs_folders_and_settings_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let load = |d: &Path| GsSequence::load_folder(d, &FolderOptions::default());
    // Empty folder.
    let e = load(dir.path()).unwrap_err().to_string();
    assert!(
        e.contains("no frame images") && e.contains(&dir.path().display().to_string()),
        "{e}"
    );

    let img = FloatImage::from_fn(16, 10, 3, |x, y, p| {
        p.copy_from_slice(&[x as f32 / 16.0, y as f32 / 10.0, 0.3])
    })
    .unwrap();
    for k in 0..5 {
        save_png(
            &dir.path().join(format!("f{k}.png")),
            &img,
            8,
            Transfer::Srgb,
        )
        .unwrap();
    }
    let ts = dir.path().join("timestamps.txt");
    // Non-increasing timestamps: the file, the line and the values.
    std::fs::write(&ts, "0\n6250\n6250\n18750\n25000\n").unwrap();
    let e = load(dir.path()).unwrap_err().to_string();
    assert!(e.contains("timestamps.txt:3") && e.contains("6250"), "{e}");
    // A frame of another size: the file and both sizes.
    std::fs::write(&ts, "0\n6250\n12500\n18750\n25000\n").unwrap();
    let small = FloatImage::zeros(15, 10, 3).unwrap();
    save_png(&dir.path().join("f2.png"), &small, 8, Transfer::Srgb).unwrap();
    let e = load(dir.path()).unwrap_err().to_string();
    assert!(
        e.contains("f2.png") && e.contains("15x10x3") && e.contains("16x10x3"),
        "{e}"
    );
    save_png(&dir.path().join("f2.png"), &img, 8, Transfer::Srgb).unwrap();
    let seq = load(dir.path()).unwrap();

    // A readout longer than the RS frame interval.
    let e = plan_frames(&seq, &settings(10_001))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("readout_us = 10001") && e.contains("10000 µs"),
        "{e}"
    );
    assert_eq!(
        plan_frames(&seq, &settings(4_000)).unwrap(),
        vec![0, 10_000, 20_000]
    );
    // A readout longer than the sequence.
    let e = plan_frames(&seq, &settings(30_000))
        .unwrap_err()
        .to_string();
    assert!(e.contains("[0, 25000]"), "{e}");
    // No frames asked for, and nothing is written.
    let mut none = settings(4_000);
    none.max_frames = Some(0);
    let out = dir.path().join("out");
    let e = simulate_frames(&seq, &none, &out, |_, _| {})
        .unwrap_err()
        .to_string();
    assert!(e.contains("frames = 0"), "{e}");
    assert!(!out.exists());
    // One frame is not a sequence.
    let one = GsSequence::from_images(vec![(0, img)]).unwrap();
    let e = simulate_frames(&one, &settings(4_000), &out, |_, _| {})
        .unwrap_err()
        .to_string();
    assert!(e.contains("1 frame"), "{e}");
}

/// Do no harm on this sequence (noisy events, t_ref middle and first): no method but the
/// `linear` baseline is worse than the RS image by more than 0.5 dB on any frame.
#[test]
fn no_method_harms_a_frame_simulated_from_gs_frames() {
    let gs = tempfile::tempdir().unwrap();
    write_gs_folder(&scene(), gs.path());
    let out = tempfile::tempdir().unwrap();
    let seq_dir = out.path().join("seq");
    simulate_cli(gs.path(), &seq_dir);
    let seq = SimSequence::open(&seq_dir).unwrap();
    let cases = default_cases();
    let rows = evaluate(&seq, &cases, &Options::default(), |_| {}).unwrap();
    assert_eq!(rows.len(), 3 * 2 * cases.len());
    eprintln!("{}", summary_table(&summarise(&rows, &cases)));
    let harmful = harmful_frames(&rows);
    assert!(
        harmful.is_empty(),
        "worse than none by more than {HARM_DB} dB: {harmful:#?}"
    );
}
