//! `evshutter correct`: GS images at t_ref from RS images and their events, for every frame of a
//! sequence or for one image given on the command line.
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::Args;
use evshutter::alignment::EventToFrame;
use evshutter::correct::{
    frame_transfer, Contrast, CorrectionInput, Corrector, Denoise, EventModel, Method, Options,
};
use evshutter::image::save::{self, ImageFileKind};
use evshutter::image::{io, FloatImage, Transfer};
use evshutter::rig::events::EventBuffer;
use evshutter::rig::formats::file::{EventReader, OpenOptions};
use evshutter::rig::sequence::{FrameRecord, Manifest, RecoveryIssue, SequenceReader};
use evshutter::rig::Geometry;
use evshutter::sequence_setup;
use evshutter::sim::output::SimSequence;
use evshutter::sim::pipeline::RefPoint;
use evshutter::timing::RowTiming;

use super::guard;

/// Most GS images one `--video` may ask for per RS frame: each is a full image written to disk,
/// and a count beyond this is a typo, not a video.
pub const MAX_VIDEO_FRAMES: usize = 10_000;
/// Most events one frame's window may hold (13 bytes each in memory: 1.3 GB).
pub const MAX_WINDOW_EVENTS: u64 = 100_000_000;
/// Largest RS image, pixels (a 3-channel f32 image of this size is 1.2 GB, and a correction
/// holds a few).
pub const MAX_IMAGE_PIXELS: u64 = 100_000_000;

#[derive(Args)]
pub struct CorrectArgs {
    /// A sequence with rolling-shutter frames (`[frame_sensor] shutter = "rolling"`).
    seq: Option<PathBuf>,
    /// none, integrate, edi, warp, linear or net (the EvShutter network).
    #[arg(long, default_value = "integrate")]
    method: Method,
    /// Network weights for `--method net` (default: the built-in weights).
    #[arg(long)]
    weights: Option<PathBuf>,
    /// GS time per frame: first, middle, last, or µs after row 0's mid-exposure.
    #[arg(long, default_value = "middle", conflicts_with = "video")]
    t_ref: RefPoint,
    /// A GS video: this many t_ref (≥ 1, at most 10,000 and one per µs of the readout) evenly
    /// spread from the first row's time to the last's; each image is written as it is made.
    #[arg(long)]
    video: Option<usize>,
    /// Skip frames whose file is missing, not whole or undecodable (they are listed in
    /// `OUT/skipped_frames.csv` and counted) instead of stopping at the first.
    #[arg(long)]
    skip_bad_frames: bool,
    /// Correct a sequence whose integrity checks fail (events.raw changed after it was
    /// written, counts that disagree): the failures are printed as warnings.
    #[arg(long)]
    salvage: bool,
    /// Correct the simulated blurry RS images (`sim/blurry`) instead of `frames/`.
    #[arg(long)]
    blurry: bool,
    /// Contrast threshold C of the event sensor (default: the sequence's `[simulation]`).
    #[arg(long)]
    contrast: Option<f32>,
    /// ε of log(I + ε) in linear units (default: `[simulation] log_eps`, else 1e-3).
    #[arg(long)]
    log_eps: Option<f32>,
    /// Output folder (sequence form; images named FRAMEID_K.png after frames.csv's frame_id)
    /// or image file (single-image form: .png, .exr or .jpg/.jpeg picks the format).
    #[arg(short, long)]
    out: PathBuf,
    /// Single-image form: the RS image (PNG/JPEG/EXR).
    #[arg(long, requires = "events")]
    rs: Option<PathBuf>,
    /// Single-image form: its events (.raw, .evt3, .dat, .csv, .h5 with the hdf5 feature).
    #[arg(long, requires = "rs")]
    events: Option<PathBuf>,
    /// Single-image form: row 0's mid-exposure on the event clock, µs.
    #[arg(long)]
    row0_us: Option<i64>,
    /// Single-image form: readout (last row's mid-exposure minus row 0's), µs.
    #[arg(long)]
    readout_us: Option<i64>,
    /// Single-image form: exposure per row, µs (0: sharp).
    #[arg(long, default_value_t = 0)]
    exposure_us: i64,
    /// Single-image form: how the image's codes encode light (linear or srgb).
    #[arg(long)]
    transfer: Option<Transfer>,
    /// Single-image form: event sensor geometry WxH for files without one.
    #[arg(long)]
    geometry: Option<Geometry>,
    /// Tile size, px.
    #[arg(long, default_value_t = 32)]
    tile: usize,
    /// Event denoising: auto (a background-activity filter of ±500 µs for integrate and
    /// edi, none for warp and linear), off, baf or baf:DT_US (keep an event only if a
    /// neighbouring pixel fired within ±DT_US µs).
    #[arg(long, default_value = "auto")]
    denoise: Denoise,
}

/// `--video N` checked against what it can mean before anything is read or allocated.
fn check_video(video: Option<usize>, readout_us: i64) -> Result<()> {
    match video {
        None => Ok(()),
        Some(0) => bail!("--video 0: a video needs at least one image (1 gives the middle row's time)"),
        Some(n) if n > MAX_VIDEO_FRAMES => bail!(
            "--video {n}: at most {MAX_VIDEO_FRAMES} images per frame (each is a full image on disk)"
        ),
        Some(n) if n as i64 > readout_us + 1 => bail!(
            "--video {n}: the readout is {readout_us} µs, so at most {} distinct t_ref (one per µs)",
            readout_us + 1
        ),
        Some(_) => Ok(()),
    }
}

fn t_refs(a: &CorrectArgs, timing: &RowTiming) -> Vec<i64> {
    match a.video {
        Some(n) if n >= 2 => (0..n)
            .map(|k| timing.first_row_mid_us + (timing.readout_us * k as i64) / (n as i64 - 1))
            .collect(),
        Some(_) => vec![timing.middle_mid_us()],
        None => vec![a
            .t_ref
            .time_us(timing.first_row_mid_us, timing.readout_us, timing.height)],
    }
}

fn event_model(a: &CorrectArgs, manifest: Option<&Manifest>) -> Result<(Contrast, f32)> {
    sequence_setup::event_model(a.contrast, a.log_eps, manifest)
}

pub fn run(a: CorrectArgs) -> Result<()> {
    let options = Options {
        tile: a.tile,
        denoise: a.denoise,
        net_weights: a.weights.clone(),
        ..Options::default()
    };
    let mut corrector = Corrector::new(options)?;
    if let (Some(rs), Some(events)) = (&a.rs, &a.events) {
        return single(&a, &mut corrector, rs, events);
    }
    let Some(dir) = a.seq.clone() else {
        bail!("give a sequence folder, or --rs IMG --events FILE with --row0-us and --readout-us");
    };
    let reader = SequenceReader::open(&dir)?;
    let manifest = reader.manifest().clone();
    let toml = dir.join("sequence.toml");
    let Some(fs) = manifest.frame_sensor.clone() else {
        bail!(
            "{}: this sequence has no frame camera (no [frame_sensor]): correct needs its RS frames",
            toml.display()
        );
    };
    if fs.shutter.as_deref() != Some("rolling") {
        bail!(
            "{}: frame_sensor.shutter is {:?}, not \"rolling\": nothing to correct",
            toml.display(),
            fs.shutter
        );
    }
    let readout = fs
        .readout_us
        .with_context(|| format!("{}: frame_sensor.readout_us is missing", toml.display()))?;
    check_video(a.video, readout)?;
    let pixels = fs.width as u64 * fs.height as u64;
    if pixels > MAX_IMAGE_PIXELS {
        bail!(
            "{}: frame_sensor {}x{} is {pixels} pixels; correct handles at most {MAX_IMAGE_PIXELS}",
            toml.display(),
            fs.width,
            fs.height
        );
    }
    guard::refuse_output_in(&a.out, &dir)?;
    let problems = reader.integrity_problems()?;
    if !problems.is_empty() {
        if !a.salvage {
            bail!(
                "{} fails its integrity checks (rerun with --salvage to correct it anyway):\n  {}",
                dir.display(),
                problems.join("\n  ")
            );
        }
        for p in &problems {
            eprintln!("warning (--salvage): {p}");
        }
    }
    let transfer = frame_transfer(&manifest)?;
    let (contrast, log_eps) = event_model(&a, Some(&manifest))?;
    if EventModel::from_simulation(&manifest.simulation).is_ok_and(|m| m.noise_free) {
        // A noise-free simulation: `--denoise auto` runs no filter (it could only drop signal).
        corrector = Corrector::new(Options {
            denoise: a.denoise.for_stream(true),
            ..corrector.options().clone()
        })?;
    }
    let mut skipped = dropped_frames(&reader, &dir, a.skip_bad_frames)?;
    if reader.frames().is_empty() {
        bail!(
            "{}: no usable frame (frames.csv lists {} rows): nothing to correct",
            dir.join("frames.csv").display(),
            skipped.len()
        );
    }
    let sim = if a.blurry {
        Some(SimSequence::open(&dir)?)
    } else {
        None
    };
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let align =
        sequence_setup::sequence_alignment(&dir, &manifest, fs.width as usize, fs.height as usize)?;
    let (mut written, mut corrected) = (0usize, 0usize);
    for (i, record) in reader.frames().iter().enumerate() {
        let id = record.frame_id;
        let loaded = match &sim {
            Some(s) => blurry_frame(s, record),
            None => sequence_frame(&reader, i, record, transfer, fs.height, readout, &manifest),
        };
        let (image, timing) = match loaded {
            Ok(x) => x,
            Err(e) if a.skip_bad_frames => {
                eprintln!("skipping frame {id}: {e:#}");
                skipped.push((id, record.file.clone(), format!("{e:#}")));
                continue;
            }
            Err(e) => bail!(
                "frame {id} ({}): {e:#} (--skip-bad-frames skips such frames)",
                record.file
            ),
        };
        let refs = t_refs(&a, &timing);
        let (s0, s1) = timing.span_us();
        let lo = s0
            .min(timing.first_row_mid_us)
            .min(*refs.iter().min().unwrap_or(&s0));
        let hi = s1
            .max(timing.last_row_mid_us())
            .max(*refs.iter().max().unwrap_or(&s1));
        if let Some(n) = events_at_most(&reader, lo, hi + 1).filter(|&n| n > MAX_WINDOW_EVENTS) {
            bail!(
                "frame {id}: its window {lo} .. {hi} µs holds up to {n} events (index); correct reads at most {MAX_WINDOW_EVENTS} per frame"
            );
        }
        let mut events = EventBuffer::new();
        let read = reader.read_window(lo, hi + 1, &mut events, &mut Vec::new())?;
        if read.decode.time_regressions > 0 && reader.recovery().complete && !a.salvage {
            bail!(
                "{}: time runs backwards {} times in frame {id}'s window: the stream is corrupt (--salvage to go on)",
                reader.events_path().display(),
                read.decode.time_regressions
            );
        }
        let input = CorrectionInput {
            rs: &image,
            timing,
            events: events.as_slice(),
            t_ref_us: refs[0],
            contrast,
            log_eps,
            alignment: &align,
        };
        corrector.sweep_each(a.method, &input, &refs, |k, c| -> Result<()> {
            let path = a.out.join(format!("{id:06}_{k:03}.png"));
            save::save(&path, &c.image, transfer)?;
            written += 1;
            print_stats(&path, &c)?;
            Ok(())
        })?;
        corrected += 1;
    }
    if !skipped.is_empty() {
        let list = a.out.join("skipped_frames.csv");
        let mut text = String::from("frame_id,file,reason\n");
        for (id, file, reason) in &skipped {
            text.push_str(&format!("{id},{file},\"{}\"\n", reason.replace('"', "'")));
        }
        save::write_whole(&list, text.as_bytes())
            .with_context(|| format!("writing {}", list.display()))?;
        outln!(
            "{corrected} frames corrected ({written} images), {} skipped: listed in {}",
            skipped.len(),
            list.display()
        );
    }
    Ok(())
}

fn print_stats(path: &Path, c: &evshutter::correct::Correction) -> Result<()> {
    outln!(
        "{}: t_ref {} µs, {} FnF events ({} flipped), tiles {} active / {} skipped of {}",
        path.display(),
        c.stats.t_ref_us,
        c.stats.events_fnf,
        c.stats.events_flipped,
        c.stats.tiles_active,
        c.stats.tiles_skipped,
        c.stats.tiles
    );
    if let Some(m) = &c.stats.motion {
        outln!(
            "  motion: {} tiles estimated ({} at rest, {} warm-started), {} evaluations, max {:.2} px; fallback (events disagree): {} tiles, {} pixels",
            m.tiles_estimated,
            m.tiles_at_rest,
            m.tiles_warm,
            m.evaluations,
            m.max_displacement_px,
            m.tiles_fallback,
            m.pixels_fallback
        );
    }
    Ok(())
}

/// Frames the reader dropped (file missing or not whole) or rows missing from `frames.csv`:
/// an error naming them, or with `skip` the list to report.
fn dropped_frames(
    reader: &SequenceReader,
    dir: &Path,
    skip: bool,
) -> Result<Vec<(u64, String, String)>> {
    let mut dropped = Vec::new();
    for issue in &reader.recovery().issues {
        match issue {
            RecoveryIssue::FrameDropped {
                frame_id,
                file,
                reason,
                ..
            } => dropped.push((*frame_id, file.clone(), format!("{file} {reason}"))),
            RecoveryIssue::RowsMissing {
                file: "frames.csv",
                expected,
                found,
            } if reader.recovery().complete => bail!(
                "{}: {found} rows, but the complete sequence.toml records {expected} frames",
                dir.join("frames.csv").display()
            ),
            _ => {}
        }
    }
    if let Some((id, _, reason)) = dropped.first().filter(|_| !skip) {
        bail!(
            "{}: frame {id}: {reason} ({} bad frames; --skip-bad-frames skips them)",
            dir.display(),
            dropped.len()
        );
    }
    for (id, _, reason) in &dropped {
        eprintln!("skipping frame {id}: {reason}");
    }
    Ok(dropped)
}

fn blurry_frame(s: &SimSequence, record: &FrameRecord) -> Result<(FloatImage, RowTiming)> {
    let pos = s
        .frames()
        .iter()
        .position(|f| f.frame_id == record.frame_id)
        .with_context(|| format!("sim/: no blurry image of frame {}", record.frame_id))?;
    Ok((s.read_blurry(pos)?, s.frames()[pos].blurry))
}

fn sequence_frame(
    reader: &SequenceReader,
    i: usize,
    record: &FrameRecord,
    transfer: Transfer,
    height: u32,
    readout: i64,
    manifest: &Manifest,
) -> Result<(FloatImage, RowTiming)> {
    let w = record
        .exposure
        .context("no exposure window on the event clock")?;
    let img = io::from_rig_image(&reader.read_frame(i)?, transfer).map_err(anyhow::Error::msg)?;
    let t = sequence_setup::frame_timing(
        &w,
        height,
        readout,
        sequence_setup::WindowMeaning::of_sequence(manifest),
    )?;
    Ok((img, t))
}

/// An upper bound on the events of `t0 ≤ t < t1` from the index (the counts at the entries
/// that bracket the window); `None` where the index cannot say.
fn events_at_most(reader: &SequenceReader, t0: i64, t1: i64) -> Option<u64> {
    let index = reader.index();
    let start = index.partition_point(|e| e.t_us < t0).checked_sub(1);
    let end = index.partition_point(|e| e.t_us < t1);
    let before = start.map_or(0, |i| index[i].events_before);
    let after = match index.get(end) {
        Some(e) => e.events_before,
        None => reader.event_count()?,
    };
    Some(after.saturating_sub(before))
}

fn single(a: &CorrectArgs, corrector: &mut Corrector, rs: &Path, events: &Path) -> Result<()> {
    let transfer = a
        .transfer
        .context("--transfer is required with --rs: say whether the image is linear or srgb")?;
    guard::refuse_overwrite(&a.out, &[rs, events])?;
    ImageFileKind::of_path(&a.out)?;
    let row0 = a.row0_us.context("--row0-us is required with --rs")?;
    let readout = a.readout_us.context("--readout-us is required with --rs")?;
    let image: FloatImage = io::load(rs, transfer)?;
    let mut reader = EventReader::open(
        events,
        &OpenOptions {
            geometry: a.geometry,
            ..OpenOptions::default()
        },
    )?;
    let geometry = reader.geometry().with_context(|| {
        format!(
            "{}: no sensor geometry; give --geometry WxH",
            events.display()
        )
    })?;
    let (w, h, _) = image.dims();
    let align = EventToFrame::identity(geometry, w, h)
        .with_context(|| format!("{} and {}", rs.display(), events.display()))?;
    let (contrast, log_eps) = event_model(a, None)?;
    let timing = RowTiming::new(h as u32, row0, readout, a.exposure_us)?;
    check_video(a.video, readout)?;
    let refs = t_refs(a, &timing);
    let ev = window_of_file(&mut reader, &timing, &refs, events)?;
    let input = CorrectionInput {
        rs: &image,
        timing,
        events: ev.as_slice(),
        t_ref_us: refs[0],
        contrast,
        log_eps,
        alignment: &align,
    };
    let many = refs.len() > 1;
    let kind = ImageFileKind::of_path(&a.out)?;
    corrector.sweep_each(a.method, &input, &refs, |k, c| -> Result<()> {
        let path = if many {
            a.out.with_file_name(format!(
                "{}_{k:03}.{}",
                a.out
                    .file_stem()
                    .map(|s| s.to_string_lossy())
                    .unwrap_or_default(),
                kind.extension()
            ))
        } else {
            a.out.clone()
        };
        guard::refuse_overwrite(&path, &[rs, events])?;
        save::save(&path, &c.image, transfer)?;
        outln!("{}: t_ref {} µs", path.display(), c.stats.t_ref_us);
        Ok(())
    })
}

/// Support kept on either side of the frame's span when reading a whole event file: far more
/// than any denoising window needs, and a bound on memory whatever the file's length.
const FILE_MARGIN_US: i64 = 1_000_000;

/// The events of `path` that one frame's correction can use (its span and t_refs, with
/// [`FILE_MARGIN_US`] either side), read chunk by chunk so the file's length costs no memory;
/// more than [`MAX_WINDOW_EVENTS`] is an error.
fn window_of_file(
    reader: &mut EventReader,
    timing: &RowTiming,
    refs: &[i64],
    path: &Path,
) -> Result<EventBuffer> {
    let (s0, s1) = timing.span_us();
    let lo = [s0, timing.first_row_mid_us]
        .into_iter()
        .chain(refs.iter().copied())
        .min()
        .unwrap_or(s0)
        .saturating_sub(FILE_MARGIN_US);
    let hi = [s1, timing.last_row_mid_us()]
        .into_iter()
        .chain(refs.iter().copied())
        .max()
        .unwrap_or(s1)
        .saturating_add(FILE_MARGIN_US);
    let (mut kept, mut chunk, mut triggers) = (EventBuffer::new(), EventBuffer::new(), Vec::new());
    while reader.read_chunk(&mut chunk, &mut triggers)? {
        kept.extend_from_slice(chunk.time_range(lo, hi.saturating_add(1)));
        chunk.clear();
        triggers.clear();
        if kept.len() as u64 > MAX_WINDOW_EVENTS {
            bail!(
                "{}: more than {MAX_WINDOW_EVENTS} events within {lo} .. {hi} µs; correct reads at most that many per frame",
                path.display()
            );
        }
    }
    Ok(kept)
}
