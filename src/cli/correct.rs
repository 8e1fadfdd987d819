//! `evshutter correct`: GS images at t_ref from RS images and their events, for every frame of a
//! sequence or for one image given on the command line.
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::Args;
use evshutter::acquire::sequence_correction::{
    correct_sequence, RefTimes, SequenceJob, MAX_WINDOW_EVENTS,
};
use evshutter::acquire::sequence_setup;
use evshutter::correct::alignment::EventToFrame;
use evshutter::correct::{Correction, CorrectionInput, Corrector, Denoise, Method, Options};
use evshutter::image::save::{self, ImageFileKind};
use evshutter::image::{io, FloatImage, Transfer};
use evshutter::rig::events::EventBuffer;
use evshutter::rig::formats::file::{EventReader, OpenOptions};
use evshutter::rig::Geometry;
use evshutter::sim::pipeline::RefPoint;
use evshutter::timing::RowTiming;

use super::guard;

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

impl CorrectArgs {
    fn refs(&self) -> RefTimes {
        match self.video {
            Some(n) => RefTimes::Video(n),
            None => RefTimes::At(self.t_ref),
        }
    }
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
    guard::refuse_output_in(&a.out, &dir)?;
    let job = SequenceJob {
        method: a.method,
        refs: a.refs(),
        blurry: a.blurry,
        skip_bad_frames: a.skip_bad_frames,
        salvage: a.salvage,
        contrast: a.contrast,
        log_eps: a.log_eps,
    };
    let done = correct_sequence(&dir, &a.out, &job, &mut corrector, |path, c| {
        print_stats(path, c).map_err(Into::into)
    })?;
    if let Some(list) = &done.skipped_list {
        outln!(
            "{} frames corrected ({} images), {} skipped: listed in {}",
            done.corrected,
            done.written,
            done.skipped.len(),
            list.display()
        );
    }
    Ok(())
}

fn print_stats(path: &Path, c: &Correction) -> Result<()> {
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
    let (contrast, log_eps) = sequence_setup::event_model(a.contrast, a.log_eps, None)?;
    let timing = RowTiming::new(h as u32, row0, readout, a.exposure_us)?;
    a.refs().check(readout)?;
    let refs = a.refs().times(&timing);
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
