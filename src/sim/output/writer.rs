//! Writing a simulated sequence, and rendering the images of one simulated frame.
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

use evshutter_rig::device::PixelFormat;
use evshutter_rig::events::{EventSlice, Geometry, TriggerEvent};
use evshutter_rig::formats::FormatError;
use evshutter_rig::sequence::{
    encode_image, Durability, EventSensor, FrameFileFormat, FrameMeta, FrameSensor, Manifest,
    SequenceWriter, WriterOptions, FRAME_COLUMNS,
};
use evshutter_rig::sync::{ExposureWindow, WindowOrigin};

use super::info::SimulationInfo;
use super::{BLURRY_DIR, BLURRY_FILE, GT_COLUMNS, GT_DIR, GT_FILE};
use crate::image::{io::to_rig_image, FloatImage, Transfer};
use crate::sim::render::render_gs;
use crate::sim::strobe::FrameStrobe;
use crate::sim::{render_rs, Scene, SimError};
use crate::timing::RowTiming;

/// Event-clock times in a sequence lie in 0..2^62 µs.
const MAX_TIME_US: i64 = 1 << 62;

/// What a simulated sequence holds besides its frames and events.
#[derive(Clone, Debug, PartialEq)]
pub struct SimSequenceOptions {
    /// Frame size: every image written must have it.
    pub width: u32,
    pub height: u32,
    /// Stored format of all three image sets (RGB16 PNG by default).
    pub pixel_format: PixelFormat,
    /// How stored codes encode linear light (ignored by float formats, recorded anyway).
    pub transfer: Transfer,
    /// The RS readout (`[frame_sensor] readout_us`).
    pub readout_us: i64,
    pub frame_rate_hz: Option<f64>,
    /// The event sensor's size (`events.raw` geometry).
    pub event_geometry: Geometry,
    /// `[simulation]`; its `blurry_exposure_us` is the exposure of `sim/blurry`.
    pub simulation: SimulationInfo,
    /// Durability and compression of the whole folder.
    pub writer: WriterOptions,
    /// The frame camera's own clock and wired strobe: `frames.csv` device stamps then are on
    /// that clock and exposure windows are the strobe's; `None`: one clock, instantaneous
    /// windows at row 0's mid-exposure.
    pub strobe: Option<FrameStrobe>,
}

impl SimSequenceOptions {
    /// RGB16, sRGB, default writer options.
    pub fn new(
        width: u32,
        height: u32,
        readout_us: i64,
        event_geometry: Geometry,
        simulation: SimulationInfo,
    ) -> Self {
        Self {
            width,
            height,
            pixel_format: PixelFormat::Rgb16,
            transfer: Transfer::Srgb,
            readout_us,
            frame_rate_hz: None,
            event_geometry,
            simulation,
            writer: WriterOptions::default(),
            strobe: None,
        }
    }

    /// The manifest these options describe.
    pub fn manifest(&self) -> Manifest {
        let mut event_sensor = EventSensor::new(self.event_geometry);
        event_sensor.model = "evshutter simulator".into();
        let mut frame = FrameSensor::new(self.width, self.height, self.pixel_format);
        frame.model = "evshutter simulator".into();
        frame.shutter = Some("rolling".into());
        frame.readout_us = Some(self.readout_us);
        frame.transfer = Some(self.transfer.name().into());
        frame.frame_rate_hz = self.frame_rate_hz;
        let mut m = Manifest::new(event_sensor, Some(frame));
        m.rig.name = "simulated".into();
        m.provenance.software = concat!("evshutter ", env!("CARGO_PKG_VERSION")).into();
        m.provenance.source = self.simulation.scene.clone();
        m.simulation = self.simulation.to_table();
        if let Some(s) = &self.strobe {
            m.rig.strobe_channel = Some(s.channel);
            // The truth a calibration of this sequence is checked against.
            for (k, v) in [
                ("frame_clock_offset_us", s.offset_us),
                ("frame_clock_drift_ppm", s.drift_ppm),
            ] {
                m.simulation.insert(k.into(), toml::Value::Float(v));
            }
            m.simulation.insert(
                "strobe_exposure_us".into(),
                toml::Value::Integer(s.exposure_us),
            );
        }
        m
    }
}

/// Which frame to simulate: its id, row 0's mid-exposure `t_0`, and the GS ground-truth times.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FramePlan {
    pub frame_id: u64,
    pub first_row_mid_us: i64,
    pub gt_refs_us: Vec<i64>,
}

/// The images of one simulated frame.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderedFrame {
    pub frame_id: u64,
    pub first_row_mid_us: i64,
    /// Sharp RS: row `y` at `t_0 + round(y·readout/(H−1))`.
    pub sharp: FloatImage,
    /// The same rows averaged over the blurry exposure.
    pub blurry: FloatImage,
    /// (t_ref, sharp GS frame at t_ref).
    pub gt: Vec<(i64, FloatImage)>,
}

/// Renders the sharp RS, blurry RS and GS images of `plan`.
pub fn render_frame(
    scene: &Scene,
    plan: &FramePlan,
    readout_us: i64,
    blurry_exposure_us: i64,
) -> Result<RenderedFrame, SimError> {
    let h = scene.height as u32;
    let timing = |exposure| {
        RowTiming::new(h, plan.first_row_mid_us, readout_us, exposure)
            .map_err(|e| SimError::View(e.to_string()))
    };
    Ok(RenderedFrame {
        frame_id: plan.frame_id,
        first_row_mid_us: plan.first_row_mid_us,
        sharp: render_rs(scene, &timing(0)?)?,
        blurry: render_rs(scene, &timing(blurry_exposure_us)?)?,
        gt: plan
            .gt_refs_us
            .iter()
            .map(|&t| (t, render_gs(scene, t)))
            .collect(),
    })
}

/// Writes a simulated sequence: the events and sharp RS frames through [`SequenceWriter`],
/// the blurry images and GS ground truth under `sim/`.
///
/// Per frame, the ground truth and the blurry image are committed first and the sharp frame
/// last, so a stopped simulation leaves every frame of `frames.csv` with its `sim/` rows (a
/// reader ignores rows of frames that never made it). The manifest is marked complete last,
/// by [`SimSequenceWriter::finish`].
pub struct SimSequenceWriter {
    seq: SequenceWriter,
    dir: PathBuf,
    blurry_csv: File,
    gt_csv: File,
    options: SimSequenceOptions,
    frames: u64,
    last_t0: Option<i64>,
}

impl SimSequenceWriter {
    /// Creates the folder (new or empty) with the manifest these options describe.
    pub fn create(dir: &Path, options: &SimSequenceOptions) -> Result<Self, FormatError> {
        options.simulation.validate(&dir.join("sequence.toml"))?;
        let seq = SequenceWriter::create(dir, &options.manifest(), options.writer)?;
        let durability = options.writer.durability;
        for sub in [BLURRY_DIR, GT_DIR] {
            let p = dir.join(sub);
            std::fs::create_dir_all(&p).map_err(|e| FormatError::io(&p, e))?;
        }
        let blurry_csv = create_table(&dir.join(BLURRY_FILE), &FRAME_COLUMNS, durability)?;
        let gt_csv = create_table(&dir.join(GT_FILE), &GT_COLUMNS, durability)?;
        sync_dir(&dir.join(super::SIM_DIR), durability)?;
        Ok(Self {
            seq,
            dir: dir.to_path_buf(),
            blurry_csv,
            gt_csv,
            options: options.clone(),
            frames: 0,
            last_t0: None,
        })
    }

    /// Appends events and trigger edges (time-sorted across calls; write the events of a
    /// frame's span before the frame, so a stopped simulation keeps them with it).
    pub fn write_events(
        &mut self,
        events: EventSlice<'_>,
        triggers: &[TriggerEvent],
    ) -> Result<(), FormatError> {
        self.seq.write_events(events, triggers)
    }

    /// Stores one frame: its ground truth, its blurry image, then the sharp RS image.
    pub fn write_frame(&mut self, frame: &RenderedFrame) -> Result<(), FormatError> {
        let o = &self.options;
        let csv = self.dir.join(BLURRY_FILE);
        let t0 = frame.first_row_mid_us;
        let exposure = o.simulation.blurry_exposure_us;
        let blurry_start = t0 - exposure / 2;
        let bad = |field: String, value: &dyn ToString, reason: &str| {
            Err(FormatError::invalid(
                &csv,
                0,
                field,
                value.to_string(),
                reason,
            ))
        };
        if blurry_start < 0
            || t0.saturating_add(o.readout_us).saturating_add(exposure) >= MAX_TIME_US
        {
            return bad(
                format!("frame {} t_0", frame.frame_id),
                &t0,
                "every exposure must lie in 0..2^62 µs of the event clock",
            );
        }
        if self.last_t0.is_some_and(|p| t0 < p) {
            return bad(
                format!("frame {} t_0", frame.frame_id),
                &t0,
                "frames must come in time order",
            );
        }
        let images = std::iter::once(("sharp", &frame.sharp))
            .chain(std::iter::once(("blurry", &frame.blurry)))
            .chain(frame.gt.iter().map(|(_, g)| ("gt", g)));
        for (what, img) in images {
            if (img.width() as u32, img.height() as u32) != (o.width, o.height) {
                return bad(
                    format!("frame {} {what} image", frame.frame_id),
                    &format!("{}x{}", img.width(), img.height()),
                    &format!("the frame sensor is {}x{}", o.width, o.height),
                );
            }
        }
        if frame.gt.len() > 100 {
            return bad(
                format!("frame {} gt", frame.frame_id),
                &frame.gt.len(),
                "at most 100 ground-truth images per frame",
            );
        }
        let durability = o.writer.durability;
        let ext = FrameFileFormat::for_pixel_format(o.pixel_format).extension();
        let ordinal = self.frames;
        // Ground truth.
        for (k, (t_ref, img)) in frame.gt.iter().enumerate() {
            let file = format!("{GT_DIR}/{ordinal:06}_{k:02}.{ext}");
            let bytes = self.encode(img, &file)?;
            evshutter_rig::sequence::write_new_file(&self.dir.join(&file), &bytes, durability)?;
            let row = format!("{ordinal},{t_ref},{file},{}\n", bytes.len());
            append(&mut self.gt_csv, &self.dir.join(GT_FILE), &row, durability)?;
        }
        sync_dir(&self.dir.join(GT_DIR), durability)?;
        // Blurry.
        let file = format!("{BLURRY_DIR}/{ordinal:06}.{ext}");
        let bytes = self.encode(&frame.blurry, &file)?;
        evshutter_rig::sequence::write_new_file(&self.dir.join(&file), &bytes, durability)?;
        sync_dir(&self.dir.join(BLURRY_DIR), durability)?;
        let row = format!(
            "{},{blurry_start},{},measured,{},,{file},{}\n",
            frame.frame_id,
            blurry_start + exposure,
            blurry_start.saturating_mul(1000),
            bytes.len()
        );
        append(&mut self.blurry_csv, &csv, &row, durability)?;
        // Sharp, last: its frames.csv row makes the frame part of the sequence.
        let rig = to_rig_image(&frame.sharp, o.pixel_format, o.transfer);
        let meta = match &o.strobe {
            // The camera stamps exposure start on its own clock; the strobe's edges measured
            // the window on the event clock (what a synced recording stores).
            Some(s) => {
                let window = s.window(t0, o.readout_us);
                FrameMeta {
                    frame_id: frame.frame_id,
                    device_ns: s.frame_clock_ns(window.start),
                    host_ns: None,
                    exposure: Some(window),
                }
            }
            None => FrameMeta {
                frame_id: frame.frame_id,
                device_ns: t0.saturating_mul(1000),
                host_ns: None,
                // The simulator knows the window exactly; "measured" tells consumers it is not
                // a prediction from a clock model.
                exposure: Some(ExposureWindow {
                    start: t0,
                    end: t0,
                    origin: WindowOrigin::Measured,
                }),
            },
        };
        self.seq.write_frame(&meta, rig.view())?;
        self.frames += 1;
        self.last_t0 = Some(t0);
        Ok(())
    }

    /// Frames written so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Syncs the `sim/` tables, then finishes the sequence (the manifest, marked complete, is
    /// written last).
    pub fn finish(mut self) -> Result<Manifest, FormatError> {
        let durability = self.options.writer.durability;
        for (f, name) in [
            (&mut self.blurry_csv, BLURRY_FILE),
            (&mut self.gt_csv, GT_FILE),
        ] {
            let p = self.dir.join(name);
            f.flush().map_err(|e| FormatError::io(&p, e))?;
            if durability == Durability::Fsync {
                f.sync_data().map_err(|e| FormatError::io(&p, e))?;
            }
        }
        self.seq.finish()
    }

    fn encode(&self, img: &FloatImage, file: &str) -> Result<Vec<u8>, FormatError> {
        let rig = to_rig_image(img, self.options.pixel_format, self.options.transfer);
        encode_image(rig.view(), self.options.writer.png_compression)
            .map_err(|e| FormatError::unusable(&self.dir.join(file), format!("cannot encode: {e}")))
    }
}

fn create_table(
    path: &Path,
    columns: &[&str],
    durability: Durability,
) -> Result<File, FormatError> {
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(path)
        .map_err(|e| FormatError::io(path, e))?;
    append(
        &mut f,
        path,
        &format!("{}\n", columns.join(",")),
        durability,
    )?;
    Ok(f)
}

fn append(f: &mut File, path: &Path, row: &str, durability: Durability) -> Result<(), FormatError> {
    f.write_all(row.as_bytes())
        .map_err(|e| FormatError::io(path, e))?;
    if durability == Durability::Fsync {
        f.sync_data().map_err(|e| FormatError::io(path, e))?;
    }
    Ok(())
}

fn sync_dir(dir: &Path, durability: Durability) -> Result<(), FormatError> {
    if durability == Durability::Flush || cfg!(not(unix)) {
        return Ok(());
    }
    File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(|e| FormatError::io(dir, e))
}
