//! Reading a simulated sequence: per RS frame its sharp and blurry images with their row
//! timings and its GS ground truth; the events through the sequence reader.
use std::path::{Path, PathBuf};

use evshutter_rig::formats::FormatError;
use evshutter_rig::sequence::{
    decode_image, RecoveryIssue, SequenceReader, FRAME_COLUMNS, MANIFEST_FILE,
};

use super::info::SimulationInfo;
use super::table::{self, check_file};
use super::{BLURRY_DIR, BLURRY_FILE, GT_COLUMNS, GT_DIR, GT_FILE};
use crate::image::io::from_rig_image;
use crate::image::{FloatImage, Transfer};
use crate::timing::RowTiming;

/// One GS ground-truth image of a frame.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GtRecord {
    pub t_ref_us: i64,
    /// Relative to the sequence folder (`sim/gt/000000_00.png`).
    pub file: String,
    pub file_bytes: u64,
}

/// One simulated RS frame.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SimFrameRecord {
    pub frame_id: u64,
    /// Row timing of the sharp image (exposure 0).
    pub sharp: RowTiming,
    /// Row timing of the blurry image (same rows, the blurry exposure).
    pub blurry: RowTiming,
    pub sharp_file: String,
    pub blurry_file: String,
    pub gt: Vec<GtRecord>,
}

/// An open simulated sequence.
pub struct SimSequence {
    reader: SequenceReader,
    simulation: SimulationInfo,
    transfer: Transfer,
    readout_us: i64,
    frames: Vec<SimFrameRecord>,
}

impl SimSequence {
    /// Opens the sequence at `dir` and checks everything §9 of `docs/format.md` requires: a
    /// rolling-shutter frame sensor with readout and transfer, `[simulation]`, a blurry image
    /// per frame consistent with it, ground-truth rows naming existing frames, and every
    /// image file present and whole. Errors name the file and key or line.
    pub fn open(dir: &Path) -> Result<Self, FormatError> {
        let reader = SequenceReader::open(dir)?;
        let manifest_path = dir.join(MANIFEST_FILE);
        for issue in &reader.recovery().issues {
            if let RecoveryIssue::FrameDropped { file, reason, .. } = issue {
                return Err(FormatError::unusable(
                    &dir.join(file),
                    format!("{reason}: frame ordinals no longer match sim/ (simulate it again)"),
                ));
            }
        }
        let m = reader.manifest();
        let missing = |key: &str, why: &str| FormatError::invalid(&manifest_path, 0, key, "", why);
        let sensor = m.frame_sensor.as_ref().ok_or_else(|| {
            missing(
                "frame_sensor",
                "missing: a simulated sequence has RS frames",
            )
        })?;
        if sensor.shutter.as_deref() != Some("rolling") {
            return Err(FormatError::invalid(
                &manifest_path,
                0,
                "frame_sensor.shutter",
                sensor.shutter.clone().unwrap_or_default(),
                "a simulated sequence has shutter = \"rolling\"",
            ));
        }
        let readout_us = sensor.readout_us.ok_or_else(|| {
            missing(
                "frame_sensor.readout_us",
                "missing: needed for the row times",
            )
        })?;
        let transfer: Transfer = sensor
            .transfer
            .as_deref()
            .ok_or_else(|| {
                missing(
                    "frame_sensor.transfer",
                    "missing: needed to decode the images to linear light",
                )
            })?
            .parse()
            .map_err(|e: String| {
                FormatError::invalid(
                    &manifest_path,
                    0,
                    "frame_sensor.transfer",
                    sensor.transfer.clone().unwrap_or_default(),
                    e,
                )
            })?;
        if m.simulation.is_empty() {
            return Err(missing("simulation", "missing: not a simulated sequence"));
        }
        let simulation = SimulationInfo::from_table(&m.simulation, &manifest_path)?;
        let height = sensor.height;
        let strobe_exposure = m
            .simulation
            .get("strobe_exposure_us")
            .and_then(toml::Value::as_integer);
        let frames_csv = dir.join("frames.csv");
        let mut frames = Vec::with_capacity(reader.frames().len());
        for r in reader.frames() {
            let w = r.exposure.ok_or_else(|| {
                FormatError::invalid(
                    &frames_csv,
                    0,
                    format!("frame {} exposure", r.frame_id),
                    "",
                    "empty: a simulated frame has its window",
                )
            })?;
            // With a wired strobe (`sim::strobe`) the window is the strobe's, around t_0.
            let t0 = match strobe_exposure {
                None if w.start != w.end => {
                    return Err(FormatError::invalid(
                        &frames_csv,
                        0,
                        format!("frame {} exposure", r.frame_id),
                        format!("{}..{}", w.start, w.end),
                        "a sharp RS frame has start = end = t_0",
                    ));
                }
                None => w.start,
                Some(e) if w.end - w.start != readout_us + e => {
                    return Err(FormatError::invalid(
                        &frames_csv,
                        0,
                        format!("frame {} exposure", r.frame_id),
                        format!("{}..{}", w.start, w.end),
                        format!(
                            "a strobe window spans readout {readout_us} + [simulation] \
                             strobe_exposure_us {e} µs"
                        ),
                    ));
                }
                Some(e) => w.start + e / 2,
            };
            let timing = |exposure| {
                RowTiming::new(height, t0, readout_us, exposure).map_err(|e| {
                    FormatError::invalid(
                        &frames_csv,
                        0,
                        format!("frame {} timing", r.frame_id),
                        t0,
                        e.to_string(),
                    )
                })
            };
            frames.push(SimFrameRecord {
                frame_id: r.frame_id,
                sharp: timing(0)?,
                blurry: timing(simulation.blurry_exposure_us)?,
                sharp_file: r.file.clone(),
                blurry_file: String::new(),
                gt: Vec::new(),
            });
        }
        read_blurry(dir, &mut frames, simulation.blurry_exposure_us)?;
        read_gt(dir, &mut frames)?;
        Ok(Self {
            reader,
            simulation,
            transfer,
            readout_us,
            frames,
        })
    }

    pub fn dir(&self) -> &Path {
        self.reader.dir()
    }

    /// The underlying sequence: events (`read_window`, `event_reader`), manifest, recovery.
    pub fn sequence(&self) -> &SequenceReader {
        &self.reader
    }

    pub fn simulation(&self) -> &SimulationInfo {
        &self.simulation
    }

    pub fn transfer(&self) -> Transfer {
        self.transfer
    }

    pub fn readout_us(&self) -> i64 {
        self.readout_us
    }

    pub fn len(&self) -> usize {
        self.frames.len()
    }

    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    pub fn frames(&self) -> &[SimFrameRecord] {
        &self.frames
    }

    /// The sharp RS image of frame `i`, linear light.
    pub fn read_sharp(&self, i: usize) -> Result<FloatImage, FormatError> {
        self.read_image(&self.frame(i)?.sharp_file)
    }

    /// The blurry RS image of frame `i`, linear light.
    pub fn read_blurry(&self, i: usize) -> Result<FloatImage, FormatError> {
        self.read_image(&self.frame(i)?.blurry_file)
    }

    /// Ground-truth image `j` of frame `i`: (t_ref, GS image in linear light).
    pub fn read_gt(&self, i: usize, j: usize) -> Result<(i64, FloatImage), FormatError> {
        let f = self.frame(i)?;
        let g = f.gt.get(j).ok_or_else(|| {
            FormatError::unusable(
                &self.dir().join(GT_FILE),
                format!(
                    "frame {i} has {} ground-truth images, not {}",
                    f.gt.len(),
                    j + 1
                ),
            )
        })?;
        Ok((g.t_ref_us, self.read_image(&g.file)?))
    }

    fn frame(&self, i: usize) -> Result<&SimFrameRecord, FormatError> {
        self.frames.get(i).ok_or_else(|| {
            FormatError::unusable(
                &self.dir().join("frames.csv"),
                format!("frame {i} out of range ({} frames)", self.frames.len()),
            )
        })
    }

    fn read_image(&self, file: &str) -> Result<FloatImage, FormatError> {
        let path = self.dir().join(file);
        let bytes = std::fs::read(&path).map_err(|e| FormatError::io(&path, e))?;
        let rig = decode_image(&bytes, &path)?;
        from_rig_image(&rig, self.transfer).map_err(|e| FormatError::unusable(&path, e.to_string()))
    }
}

/// The size a file must have; errors name it.
fn check_size(
    dir: &Path,
    file: &str,
    bytes: u64,
    table: &Path,
    line: u64,
) -> Result<PathBuf, FormatError> {
    let path = dir.join(file);
    let meta = std::fs::metadata(&path).map_err(|e| {
        FormatError::unusable(
            &path,
            format!("named by {} line {line}: {e}", table.display()),
        )
    })?;
    if meta.len() != bytes {
        return Err(FormatError::unusable(
            &path,
            format!(
                "{} bytes, {} line {line} says {bytes}: the file is not whole",
                meta.len(),
                table.display()
            ),
        ));
    }
    Ok(path)
}

fn read_blurry(
    dir: &Path,
    frames: &mut [SimFrameRecord],
    exposure_us: i64,
) -> Result<(), FormatError> {
    let path = dir.join(BLURRY_FILE);
    let mut i = 0usize;
    table::read(&path, &FRAME_COLUMNS, |row| {
        if i >= frames.len() {
            // A frame whose sharp image never made it (a stopped simulation): ignored.
            i += 1;
            return Ok(());
        }
        let f = &mut frames[i];
        let id: u64 = row.parse(0)?;
        if id != f.frame_id {
            return Err(row.invalid(
                0,
                format!(
                    "row {i} is frame {}, frames.csv row {i} is frame {}",
                    id, f.frame_id
                ),
            ));
        }
        let start: i64 = row.parse(1)?;
        let end: i64 = row.parse(2)?;
        if end - start != exposure_us {
            return Err(row.invalid(
                2,
                format!(
                    "the window is {} µs, [simulation] blurry_exposure_us = {exposure_us}",
                    end - start
                ),
            ));
        }
        if (start, end) != f.blurry.row_window_us(0) {
            return Err(row.invalid(
                1,
                format!(
                    "row 0's blurry window must be {:?} for t_0 = {}",
                    f.blurry.row_window_us(0),
                    f.sharp.first_row_mid_us
                ),
            ));
        }
        let file = row.text(6).to_string();
        check_file(&file, BLURRY_DIR).map_err(|r| row.invalid(6, r))?;
        let bytes: u64 = row.parse(7)?;
        check_size(dir, &file, bytes, &path, row.line())?;
        f.blurry_file = file;
        i += 1;
        Ok(())
    })?;
    if i < frames.len() {
        return Err(FormatError::unusable(
            &path,
            format!(
                "{i} rows for {} frames: frame {} has no blurry image",
                frames.len(),
                frames[i].frame_id
            ),
        ));
    }
    Ok(())
}

fn read_gt(dir: &Path, frames: &mut [SimFrameRecord]) -> Result<(), FormatError> {
    let path = dir.join(GT_FILE);
    table::read(&path, &GT_COLUMNS, |row| {
        let frame: usize = row.parse(0)?;
        let t_ref_us: i64 = row.parse(1)?;
        let file = row.text(2).to_string();
        check_file(&file, GT_DIR).map_err(|r| row.invalid(2, r))?;
        let file_bytes: u64 = row.parse(3)?;
        if frame >= frames.len() {
            // Ground truth of a frame that never made it.
            return Ok(());
        }
        check_size(dir, &file, file_bytes, &path, row.line())?;
        frames[frame].gt.push(GtRecord {
            t_ref_us,
            file,
            file_bytes,
        });
        Ok(())
    })
}
