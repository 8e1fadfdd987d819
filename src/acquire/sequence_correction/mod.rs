//! Correcting every frame of a sequence (`evshutter correct SEQ`): which frames can be read,
//! the event model and alignment the sequence implies, each frame's window of events, and
//! the GS images written as `FRAMEID_K.png`.
//!
//! Refusals name the file, field and value: a sequence without rolling-shutter frames, an
//! integrity failure (unless salvaging), a window with more events than memory allows, a frame
//! that cannot be read (unless skipping; skipped frames are listed in `skipped_frames.csv`).
//! They are [`SequenceCorrectionError`]s (`error`); what one frame failed on is a
//! [`FrameError`].
mod error;

use std::path::{Path, PathBuf};

pub use error::{BoxError, FrameError, SequenceCorrectionError};

use crate::acquire::errors::chain;
use crate::acquire::sequence_setup;
use crate::correct::{
    frame_transfer, Correction, CorrectionInput, Corrector, EventModel, Method, Options,
};
use crate::image::{io, save, FloatImage, Transfer};
use crate::rig::events::EventBuffer;
use crate::rig::sequence::{FrameRecord, Manifest, RecoveryIssue, SequenceReader};
use crate::sim::output::SimSequence;
use crate::sim::pipeline::RefPoint;
use crate::timing::RowTiming;

/// Most GS images one `--video` may ask for per RS frame: each is a full image written to disk,
/// and a count beyond this is a typo, not a video.
pub const MAX_VIDEO_FRAMES: usize = 10_000;
/// Most events one frame's window may hold (13 bytes each in memory: 1.3 GB).
pub const MAX_WINDOW_EVENTS: u64 = 100_000_000;
/// Largest RS image, pixels (a 3-channel f32 image of this size is 1.2 GB, and a correction
/// holds a few).
pub const MAX_IMAGE_PIXELS: u64 = 100_000_000;

/// The GS times each RS frame is corrected to.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RefTimes {
    /// One t_ref per frame.
    At(RefPoint),
    /// A GS video: this many t_ref evenly spread from the first row's time to the last's (one
    /// gives the middle row's time).
    Video(usize),
}

impl RefTimes {
    /// Checks a video's count against what it can mean before anything is read or allocated.
    pub fn check(self, readout_us: i64) -> Result<(), SequenceCorrectionError> {
        match self {
            RefTimes::At(_) => Ok(()),
            RefTimes::Video(0) => Err(SequenceCorrectionError::EmptyVideo),
            RefTimes::Video(images) if images > MAX_VIDEO_FRAMES => {
                Err(SequenceCorrectionError::VideoTooLong { images })
            }
            RefTimes::Video(images) if images as i64 > readout_us + 1 => {
                Err(SequenceCorrectionError::VideoTooDense { images, readout_us })
            }
            RefTimes::Video(_) => Ok(()),
        }
    }

    /// The t_refs of a frame with `timing`, µs.
    pub fn times(self, timing: &RowTiming) -> Vec<i64> {
        match self {
            RefTimes::Video(n) if n >= 2 => (0..n)
                .map(|k| timing.first_row_mid_us + (timing.readout_us * k as i64) / (n as i64 - 1))
                .collect(),
            RefTimes::Video(_) => vec![timing.middle_mid_us()],
            RefTimes::At(p) => {
                vec![p.time_us(timing.first_row_mid_us, timing.readout_us, timing.height)]
            }
        }
    }
}

/// How to correct a sequence.
#[derive(Clone, Debug)]
pub struct SequenceJob {
    pub method: Method,
    pub refs: RefTimes,
    /// Correct the simulated blurry RS images (`sim/blurry`) instead of `frames/`.
    pub blurry: bool,
    /// Skip frames that cannot be read (listed in `OUT/skipped_frames.csv`) instead of stopping.
    pub skip_bad_frames: bool,
    /// Correct a sequence whose integrity checks fail (the failures become warnings).
    pub salvage: bool,
    /// Contrast threshold C (default: the sequence's `[simulation]`).
    pub contrast: Option<f32>,
    /// ε of log(I + ε) in linear units (default: `[simulation] log_eps`, else 1e-3).
    pub log_eps: Option<f32>,
}

/// A frame that was not corrected, and why.
#[derive(Clone, Debug, PartialEq)]
pub struct SkippedFrame {
    pub frame_id: u64,
    pub file: String,
    pub reason: String,
}

/// What [`correct_sequence`] did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SequenceOutcome {
    /// Frames corrected.
    pub corrected: usize,
    /// Images written (frames × t_refs).
    pub written: usize,
    pub skipped: Vec<SkippedFrame>,
    /// `OUT/skipped_frames.csv`, written when a frame was skipped.
    pub skipped_list: Option<PathBuf>,
}

/// Corrects every RS frame of the sequence at `dir` into the folder `out` (created; images
/// `FRAMEID_K.png` after `frames.csv`'s frame_id and the t_ref's number). `corrector`'s
/// options apply, except that a noise-free simulated sequence gets no event denoising under
/// `Denoise::Auto`. `on_image(path, correction)` runs after each image is written; its error
/// stops the correction and is returned as [`SequenceCorrectionError::OnImage`].
pub fn correct_sequence(
    dir: &Path,
    out: &Path,
    job: &SequenceJob,
    corrector: &mut Corrector,
    mut on_image: impl FnMut(&Path, &Correction) -> Result<(), BoxError>,
) -> Result<SequenceOutcome, SequenceCorrectionError> {
    let reader = SequenceReader::open(dir)?;
    let manifest = reader.manifest().clone();
    let toml = dir.join("sequence.toml");
    let Some(fs) = manifest.frame_sensor.clone() else {
        return Err(SequenceCorrectionError::NoFrameSensor { manifest: toml });
    };
    if fs.shutter.as_deref() != Some("rolling") {
        return Err(SequenceCorrectionError::NotRolling {
            manifest: toml,
            shutter: fs.shutter,
        });
    }
    let Some(readout) = fs.readout_us else {
        return Err(SequenceCorrectionError::NoReadout { manifest: toml });
    };
    job.refs.check(readout)?;
    let pixels = fs.width as u64 * fs.height as u64;
    if pixels > MAX_IMAGE_PIXELS {
        return Err(SequenceCorrectionError::TooLarge {
            manifest: toml,
            width: fs.width,
            height: fs.height,
            pixels,
        });
    }
    let problems = reader.integrity_problems()?;
    if !problems.is_empty() {
        if !job.salvage {
            return Err(SequenceCorrectionError::Integrity {
                dir: dir.to_path_buf(),
                problems,
            });
        }
        for p in &problems {
            tracing::warn!("--salvage: {p}");
        }
    }
    let transfer = frame_transfer(&manifest)?;
    let (contrast, log_eps) =
        sequence_setup::event_model(job.contrast, job.log_eps, Some(&manifest))?;
    if EventModel::from_simulation(&manifest.simulation).is_ok_and(|m| m.noise_free) {
        // A noise-free simulation: `Denoise::Auto` runs no filter (it could only drop signal).
        let denoise = corrector.options().denoise.for_stream(true);
        *corrector = Corrector::new(Options {
            denoise,
            ..corrector.options().clone()
        })?;
    }
    let mut skipped = dropped_frames(&reader, dir, job.skip_bad_frames)?;
    if reader.frames().is_empty() {
        return Err(SequenceCorrectionError::NoUsableFrame {
            frames_csv: dir.join("frames.csv"),
            rows: skipped.len(),
        });
    }
    let sim = if job.blurry {
        Some(SimSequence::open(dir)?)
    } else {
        None
    };
    std::fs::create_dir_all(out).map_err(|source| SequenceCorrectionError::CreateDir {
        path: out.to_path_buf(),
        source,
    })?;
    let align =
        sequence_setup::sequence_alignment(dir, &manifest, fs.width as usize, fs.height as usize)?;
    let mut outcome = SequenceOutcome::default();
    for (i, record) in reader.frames().iter().enumerate() {
        let id = record.frame_id;
        let loaded = match &sim {
            Some(s) => blurry_frame(s, record),
            None => sequence_frame(&reader, i, record, transfer, fs.height, readout, &manifest),
        };
        let (image, timing) = match loaded {
            Ok(x) => x,
            Err(e) if job.skip_bad_frames => {
                let reason = chain(&e);
                tracing::warn!("skipping frame {id}: {reason}");
                skipped.push(SkippedFrame {
                    frame_id: id,
                    file: record.file.clone(),
                    reason,
                });
                continue;
            }
            Err(source) => {
                return Err(SequenceCorrectionError::BadFrame {
                    frame_id: id,
                    file: record.file.clone(),
                    source: Box::new(source),
                })
            }
        };
        let refs = job.refs.times(&timing);
        let (s0, s1) = timing.span_us();
        let lo = s0
            .min(timing.first_row_mid_us)
            .min(*refs.iter().min().unwrap_or(&s0));
        let hi = s1
            .max(timing.last_row_mid_us())
            .max(*refs.iter().max().unwrap_or(&s1));
        if let Some(n) = events_at_most(&reader, lo, hi + 1).filter(|&n| n > MAX_WINDOW_EVENTS) {
            return Err(SequenceCorrectionError::TooManyEvents {
                frame_id: id,
                lo,
                hi,
                events: n,
            });
        }
        let mut events = EventBuffer::new();
        let read = reader.read_window(lo, hi + 1, &mut events, &mut Vec::new())?;
        if read.decode.time_regressions > 0 && reader.recovery().complete && !job.salvage {
            return Err(SequenceCorrectionError::TimeRegressions {
                events: reader.events_path(),
                count: read.decode.time_regressions,
                frame_id: id,
            });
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
        corrector.sweep_each(
            job.method,
            &input,
            &refs,
            |k, c| -> Result<(), SequenceCorrectionError> {
                let path = out.join(format!("{id:06}_{k:03}.png"));
                save::save(&path, &c.image, transfer)?;
                outcome.written += 1;
                on_image(&path, &c).map_err(SequenceCorrectionError::OnImage)
            },
        )?;
        outcome.corrected += 1;
    }
    if !skipped.is_empty() {
        let list = out.join("skipped_frames.csv");
        let mut text = String::from("frame_id,file,reason\n");
        for s in &skipped {
            text.push_str(&format!(
                "{},{},\"{}\"\n",
                s.frame_id,
                s.file,
                s.reason.replace('"', "'")
            ));
        }
        save::write_whole(&list, text.as_bytes()).map_err(|source| {
            SequenceCorrectionError::WriteList {
                path: list.clone(),
                source,
            }
        })?;
        outcome.skipped_list = Some(list);
    }
    outcome.skipped = skipped;
    Ok(outcome)
}

/// Frames the reader dropped (file missing or not whole) or rows missing from `frames.csv`:
/// an error naming them, or with `skip` the list to report.
fn dropped_frames(
    reader: &SequenceReader,
    dir: &Path,
    skip: bool,
) -> Result<Vec<SkippedFrame>, SequenceCorrectionError> {
    let mut dropped = Vec::new();
    for issue in &reader.recovery().issues {
        match issue {
            RecoveryIssue::FrameDropped {
                frame_id,
                file,
                reason,
                ..
            } => dropped.push(SkippedFrame {
                frame_id: *frame_id,
                file: file.clone(),
                reason: format!("{file} {reason}"),
            }),
            RecoveryIssue::RowsMissing {
                file: "frames.csv",
                expected,
                found,
            } if reader.recovery().complete => {
                return Err(SequenceCorrectionError::RowsMissing {
                    frames_csv: dir.join("frames.csv"),
                    found: *found,
                    expected: *expected,
                })
            }
            _ => {}
        }
    }
    if let Some(first) = dropped.first().filter(|_| !skip) {
        return Err(SequenceCorrectionError::DroppedFrame {
            dir: dir.to_path_buf(),
            frame_id: first.frame_id,
            reason: first.reason.clone(),
            count: dropped.len(),
        });
    }
    for s in &dropped {
        tracing::warn!("skipping frame {}: {}", s.frame_id, s.reason);
    }
    Ok(dropped)
}

fn blurry_frame(
    s: &SimSequence,
    record: &FrameRecord,
) -> Result<(FloatImage, RowTiming), FrameError> {
    let pos = s
        .frames()
        .iter()
        .position(|f| f.frame_id == record.frame_id)
        .ok_or(FrameError::NoBlurry {
            frame_id: record.frame_id,
        })?;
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
) -> Result<(FloatImage, RowTiming), FrameError> {
    let w = record.exposure.ok_or(FrameError::NoWindow)?;
    let img = io::from_rig_image(&reader.read_frame(i)?, transfer)?;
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bench::suite::simulate::{simulate, Recording};
    use crate::correct::metrics::{for_metrics, ImageScores};
    use crate::correct::Options;
    use crate::sim::spec::{parse_scene, BuildOptions};

    /// Two frames of the built-in `accelerate` scene, 160 px wide, clean events.
    fn accelerating_sequence(dir: &Path) -> SimSequence {
        let spec = crate::sim::builtin::spec("accelerate").unwrap();
        let build = BuildOptions {
            width: Some(160),
            ..BuildOptions::default()
        };
        let scene = parse_scene(spec, "accelerate", &build).unwrap();
        let rec = Recording {
            frames: 2,
            ..Recording::clean(0.2)
        };
        simulate(&scene, "accelerate", &rec, dir).unwrap()
    }

    fn job(method: Method, refs: RefTimes) -> SequenceJob {
        SequenceJob {
            method,
            refs,
            blurry: false,
            skip_bad_frames: false,
            salvage: false,
            contrast: None,
            log_eps: None,
        }
    }

    #[test]
    fn corrects_every_frame_closer_to_the_gs_image_than_the_rs_input() {
        let tmp = tempfile::tempdir().unwrap();
        let seq = tmp.path().join("seq");
        let sim = accelerating_sequence(&seq);
        let out = tmp.path().join("out");
        let mut corrector = Corrector::new(Options::default()).unwrap();
        let mut seen = Vec::new();
        let done = correct_sequence(
            &seq,
            &out,
            &job(Method::Warp, RefTimes::At(RefPoint::Middle)),
            &mut corrector,
            |path, c| {
                seen.push((path.to_path_buf(), c.stats.t_ref_us));
                Ok(())
            },
        )
        .unwrap();
        assert_eq!((done.corrected, done.written), (2, 2));
        assert!(done.skipped.is_empty() && done.skipped_list.is_none());
        let reader = SequenceReader::open(&seq).unwrap();
        let transfer = frame_transfer(reader.manifest()).unwrap();
        for (i, (path, t_ref)) in seen.iter().enumerate() {
            let id = reader.frames()[i].frame_id;
            assert_eq!(path, &out.join(format!("{id:06}_000.png")));
            // The ground truth is at the central row's mid-exposure, as asked.
            let (gt_us, gs) = sim.read_gt(i, 0).unwrap();
            assert_eq!(*t_ref, gt_us);
            let corrected: FloatImage = io::load(path, transfer).unwrap();
            let rs = io::from_rig_image(&reader.read_frame(i).unwrap(), transfer).unwrap();
            let score = |img: &FloatImage| {
                ImageScores::compute(
                    "x",
                    &for_metrics(img, transfer),
                    &for_metrics(&gs, transfer),
                    1.0,
                )
                .unwrap()
                .psnr_db
            };
            let (after, before) = (score(&corrected), score(&rs));
            assert!(
                after > before + 1.0,
                "frame {i}: {after:.2} vs RS {before:.2} dB"
            );
        }
    }

    #[test]
    fn a_video_writes_its_t_refs_from_the_first_row_to_the_last() {
        let tmp = tempfile::tempdir().unwrap();
        let seq = tmp.path().join("seq");
        accelerating_sequence(&seq);
        let out = tmp.path().join("out");
        let mut corrector = Corrector::new(Options::default()).unwrap();
        let mut t_refs = Vec::new();
        let done = correct_sequence(
            &seq,
            &out,
            &job(Method::Integrate, RefTimes::Video(3)),
            &mut corrector,
            |_, c| {
                t_refs.push(c.stats.t_ref_us);
                Ok(())
            },
        )
        .unwrap();
        assert_eq!((done.corrected, done.written), (2, 6));
        let reader = SequenceReader::open(&seq).unwrap();
        let readout = reader
            .manifest()
            .frame_sensor
            .as_ref()
            .unwrap()
            .readout_us
            .unwrap();
        for frame in t_refs.chunks(3) {
            assert_eq!(frame[1] - frame[0], readout / 2);
            assert_eq!(frame[2] - frame[0], readout);
        }
        assert!(out
            .join(format!("{:06}_002.png", reader.frames()[1].frame_id))
            .is_file());
    }

    #[test]
    fn refusals_name_what_is_wrong() {
        let tmp = tempfile::tempdir().unwrap();
        let seq = tmp.path().join("seq");
        accelerating_sequence(&seq);
        let mut corrector = Corrector::new(Options::default()).unwrap();
        let err = |refs| {
            correct_sequence(
                &seq,
                &tmp.path().join("o"),
                &job(Method::Integrate, refs),
                &mut Corrector::new(Options::default()).unwrap(),
                |_, _| Ok(()),
            )
            .unwrap_err()
            .to_string()
        };
        assert!(err(RefTimes::Video(0)).contains("--video 0"));
        assert!(err(RefTimes::Video(MAX_VIDEO_FRAMES + 1)).contains("at most 10000"));
        // A frame file gone: an error naming it, or with skipping a listed, counted skip.
        let reader = SequenceReader::open(&seq).unwrap();
        let file = reader.frames()[1].file.clone();
        std::fs::remove_file(seq.join(&file)).unwrap();
        let e = correct_sequence(
            &seq,
            &tmp.path().join("a"),
            &job(Method::Integrate, RefTimes::At(RefPoint::Middle)),
            &mut corrector,
            |_, _| Ok(()),
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("--skip-bad-frames")
                && e.contains(&format!("frame {}", reader.frames()[1].frame_id)),
            "{e}"
        );
        let skipping = SequenceJob {
            skip_bad_frames: true,
            ..job(Method::Integrate, RefTimes::At(RefPoint::Middle))
        };
        let done = correct_sequence(
            &seq,
            &tmp.path().join("b"),
            &skipping,
            &mut corrector,
            |_, _| Ok(()),
        )
        .unwrap();
        assert_eq!((done.corrected, done.skipped.len()), (1, 1));
        let list = std::fs::read_to_string(done.skipped_list.unwrap()).unwrap();
        assert!(
            list.starts_with("frame_id,file,reason\n") && list.contains(&file),
            "{list}"
        );
    }
}
