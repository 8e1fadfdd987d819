//! `evshutter correct`: GS images at t_ref from RS images and their events, for every frame of a
//! sequence or for one image given on the command line.
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::Args;
use evshutter::alignment::EventToFrame;
use evshutter::correct::{
    frame_transfer, Contrast, CorrectionInput, Corrector, Denoise, EventModel, Method, Options,
};
use evshutter::image::{io, FloatImage, Transfer};
use evshutter::rig::events::EventBuffer;
use evshutter::rig::formats::file::{EventReader, OpenOptions};
use evshutter::rig::sequence::{Manifest, SequenceReader};
use evshutter::rig::Geometry;
use evshutter::sequence_setup;
use evshutter::sim::output::SimSequence;
use evshutter::sim::pipeline::RefPoint;
use evshutter::timing::RowTiming;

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
    /// A GS video: this many t_ref evenly spread from the first row's time to the last's.
    #[arg(long)]
    video: Option<usize>,
    /// Correct the simulated blurry RS images (`sim/blurry`) instead of `frames/`.
    #[arg(long)]
    blurry: bool,
    /// Contrast threshold C of the event sensor (default: the sequence's `[simulation]`).
    #[arg(long)]
    contrast: Option<f32>,
    /// ε of log(I + ε) in linear units (default: `[simulation] log_eps`, else 1e-3).
    #[arg(long)]
    log_eps: Option<f32>,
    /// Output folder (sequence form) or PNG file (single-image form).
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
    let transfer = frame_transfer(&manifest)?;
    let (contrast, log_eps) = event_model(&a, Some(&manifest))?;
    if EventModel::from_simulation(&manifest.simulation).is_ok_and(|m| m.noise_free) {
        // A noise-free simulation: `--denoise auto` runs no filter (it could only drop signal).
        corrector = Corrector::new(Options {
            denoise: a.denoise.for_stream(true),
            ..corrector.options().clone()
        })?;
    }
    let fs = manifest
        .frame_sensor
        .clone()
        .with_context(|| format!("{}: no [frame_sensor]", dir.join("sequence.toml").display()))?;
    if fs.shutter.as_deref() != Some("rolling") {
        bail!(
            "{}: frame_sensor.shutter is {:?}, not \"rolling\": nothing to correct",
            dir.join("sequence.toml").display(),
            fs.shutter
        );
    }
    let readout = fs.readout_us.with_context(|| {
        format!(
            "{}: frame_sensor.readout_us is missing",
            dir.join("sequence.toml").display()
        )
    })?;
    let sim = if a.blurry {
        Some(SimSequence::open(&dir)?)
    } else {
        None
    };
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let align =
        sequence_setup::sequence_alignment(&dir, &manifest, fs.width as usize, fs.height as usize)?;
    for (i, record) in reader.frames().iter().enumerate() {
        let (image, timing) = match &sim {
            Some(s) => (s.read_blurry(i)?, s.frames()[i].blurry),
            None => {
                let w = record.exposure.with_context(|| {
                    format!(
                        "{}: frame {i} has no exposure window on the event clock",
                        record.file
                    )
                })?;
                let img = io::from_rig_image(&reader.read_frame(i)?, transfer)
                    .map_err(anyhow::Error::msg)?;
                let t = sequence_setup::frame_timing(
                    &w,
                    fs.height,
                    readout,
                    sequence_setup::WindowMeaning::of_sequence(&manifest),
                )
                .with_context(|| format!("{}: frame {i}", record.file))?;
                (img, t)
            }
        };
        let refs = t_refs(&a, &timing);
        let (s0, s1) = timing.span_us();
        let lo = s0
            .min(timing.first_row_mid_us)
            .min(*refs.iter().min().unwrap_or(&s0));
        let hi = s1
            .max(timing.last_row_mid_us())
            .max(*refs.iter().max().unwrap_or(&s1));
        let mut events = EventBuffer::new();
        reader.read_window(lo, hi + 1, &mut events, &mut Vec::new())?;
        let input = CorrectionInput {
            rs: &image,
            timing,
            events: events.as_slice(),
            t_ref_us: refs[0],
            contrast,
            log_eps,
            alignment: &align,
        };
        let outputs = corrector.sweep(a.method, &input, &refs)?;
        for (k, c) in outputs.iter().enumerate() {
            let path = a.out.join(format!("{i:06}_{k:03}.png"));
            io::save_png(&path, &c.image, 16, transfer)?;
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
        }
    }
    Ok(())
}

fn single(a: &CorrectArgs, corrector: &mut Corrector, rs: &Path, events: &Path) -> Result<()> {
    let transfer = a
        .transfer
        .context("--transfer is required with --rs: say whether the image is linear or srgb")?;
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
    let (ev, _) = reader.read_all()?;
    let (w, h, _) = image.dims();
    let align = EventToFrame::identity(geometry, w, h)
        .with_context(|| format!("{} and {}", rs.display(), events.display()))?;
    let (contrast, log_eps) = event_model(a, None)?;
    let timing = RowTiming::new(h as u32, row0, readout, a.exposure_us)?;
    let refs = t_refs(a, &timing);
    let input = CorrectionInput {
        rs: &image,
        timing,
        events: ev.as_slice(),
        t_ref_us: refs[0],
        contrast,
        log_eps,
        alignment: &align,
    };
    let outputs = corrector.sweep(a.method, &input, &refs)?;
    for (k, c) in outputs.iter().enumerate() {
        let path = if outputs.len() == 1 {
            a.out.clone()
        } else {
            a.out.with_file_name(format!(
                "{}_{k:03}.png",
                a.out
                    .file_stem()
                    .map(|s| s.to_string_lossy())
                    .unwrap_or_default()
            ))
        };
        io::save_png(&path, &c.image, 16, transfer)?;
        outln!("{}: t_ref {} µs", path.display(), c.stats.t_ref_us);
    }
    Ok(())
}
