//! The calibration of one sequence: geometry from chessboards seen by both sensors, time from
//! the strobe's trigger edges (or, without wiring, from scene activity).
use std::path::{Path, PathBuf};

use evshutter_calibration::subpixel::refine_grid;
use evshutter_calibration::{
    detect_chessboard_f32, estimate_activity_offset, estimate_homography, ActivityOptions,
    BoardDetection, BoardSpec, CalibError, DetectorOptions, FrameChange, GrayImage,
    HomographyEstimate, HomographyOptions,
};
use evshutter_rig::events::{EventBuffer, TriggerEvent};
use evshutter_rig::formats::FormatError;
use evshutter_rig::sequence::SequenceReader;
use evshutter_rig::sync::{sync_frames, SyncError};
use nalgebra::Point2;

use super::event_image::count_image;
use super::file::{CalibrationFile, EventToFrameCalibration, TimeCalibration};
use crate::acquire::errors::chain;
use crate::acquire::recorder::{stored_offset_hint, strobe_sync_config};
use crate::image::{io::from_rig_image, ImageSizeError, Transfer};

/// Why a sequence cannot be calibrated (a step that fails on its own — the homography, the
/// clock — is reported in [`CalibrationReport`] instead). Each names the file it is about.
#[derive(Debug, thiserror::Error)]
pub enum CalibrateError {
    /// The sequence, a frame or its events could not be read (the error names the file).
    #[error(transparent)]
    Read(#[from] FormatError),
    #[error("{}: the sequence has no frame camera ([frame_sensor]); nothing to calibrate against", manifest.display())]
    NoFrameSensor { manifest: PathBuf },
    #[error("{}: the sequence has no frames", frames_csv.display())]
    NoFrames { frames_csv: PathBuf },
    #[error("{}: frame_sensor.transfer = {value:?}: {reason}", manifest.display())]
    Transfer {
        manifest: PathBuf,
        value: String,
        reason: String,
    },
    #[error(
        "--camera: the camera file is for {}x{} images, the sequence's frames are {}x{} ({})",
        camera.0, camera.1, frames.0, frames.1, manifest.display()
    )]
    CameraSize {
        camera: (u32, u32),
        frames: (u32, u32),
        manifest: PathBuf,
    },
    /// A frame's pixels cannot be brought to linear light.
    #[error("{file}: converting the frame to linear light")]
    Frame {
        file: String,
        #[source]
        source: ImageSizeError,
    },
    #[error("trigger sync on strobe channel {channel}")]
    TriggerSync {
        channel: u8,
        #[source]
        source: SyncError,
    },
    #[error(
        "{frames} frames: the activity method needs at least 9 (and wired strobe edges are absent)"
    )]
    TooFewFrames { frames: usize },
    #[error("{}: no events to relate to the frames", events.display())]
    NoEvents { events: PathBuf },
    /// The activity method found no clock offset.
    #[error(transparent)]
    Activity(#[from] CalibError),
}

/// What to look for and where.
#[derive(Clone, Debug)]
pub struct CalibrateOptions {
    /// Inner corners (cols × rows) and square size (mm).
    pub board: BoardSpec,
    /// Frames examined at most (evenly spread over the sequence).
    pub max_views: usize,
    /// Events accumulated for a frame's event image: this long, centred on the frame's
    /// mid-exposure, µs (a blinking board needs at least one on/off cycle).
    pub event_window_us: i64,
    /// Clock search range for the activity method, µs.
    pub max_offset_us: i64,
    /// Refine the frame's corners on linear light after detecting them on the encoded image
    /// (see `refine_in_linear_light`).
    pub refine_frame_in_linear_light: bool,
    /// The frame camera's intrinsics (`calibrate-camera`'s `camera.toml`): checked against the
    /// frame size, stored with the result, and used to report how well the homography holds
    /// once the frame corners are undistorted.
    pub frame_camera: Option<crate::acquire::calibrate::CameraFile>,
}

impl Default for CalibrateOptions {
    fn default() -> Self {
        Self {
            board: BoardSpec {
                cols: 9,
                rows: 6,
                square_size: 25.0,
            },
            max_views: 40,
            event_window_us: 20_000,
            max_offset_us: 100_000,
            refine_frame_in_linear_light: true,
            frame_camera: None,
        }
    }
}

/// One examined frame.
#[derive(Clone, Debug)]
pub struct ViewResult {
    /// Frame ordinal in the sequence.
    pub frame: usize,
    /// The board in the frame, or why not.
    pub in_frame: Result<BoardDetection, String>,
    /// The board in the event image, or why not.
    pub in_events: Result<BoardDetection, String>,
}

/// Everything `calibrate` found.
#[derive(Debug)]
pub struct CalibrationReport {
    pub views: Vec<ViewResult>,
    /// The event → frame homography with its residuals, when boards were paired.
    pub homography: Option<HomographyEstimate>,
    /// With a camera file: the homography to the *undistorted* frame corners (a plane-to-plane
    /// map holds exactly only there, so its residual says how much the lens bent the fit).
    pub undistorted_homography: Option<HomographyEstimate>,
    /// Why there is no homography.
    pub homography_error: Option<String>,
    pub time: Option<TimeCalibration>,
    /// Why there is no time calibration.
    pub time_error: Option<String>,
    /// The file contents to store.
    pub file: CalibrationFile,
}

/// Calibrates a sequence (does not write anything).
pub fn calibrate_sequence(
    dir: &Path,
    options: &CalibrateOptions,
) -> Result<CalibrationReport, CalibrateError> {
    let seq = SequenceReader::open(dir)?;
    let manifest = seq.manifest();
    let manifest_path = dir.join("sequence.toml");
    let Some(frame_sensor) = manifest.frame_sensor.clone() else {
        return Err(CalibrateError::NoFrameSensor {
            manifest: manifest_path,
        });
    };
    if seq.frames().is_empty() {
        return Err(CalibrateError::NoFrames {
            frames_csv: dir.join("frames.csv"),
        });
    }
    let transfer = match frame_sensor.transfer.as_deref() {
        Some(t) => t
            .parse::<Transfer>()
            .map_err(|reason| CalibrateError::Transfer {
                manifest: manifest_path.clone(),
                value: t.to_string(),
                reason,
            })?,
        None => Transfer::Srgb,
    };
    let geometry = seq.geometry();
    if let Some(c) = &options.frame_camera {
        if (c.image_width, c.image_height) != (frame_sensor.width, frame_sensor.height) {
            return Err(CalibrateError::CameraSize {
                camera: (c.image_width, c.image_height),
                frames: (frame_sensor.width, frame_sensor.height),
                manifest: manifest_path,
            });
        }
    }

    // Time first: a frame without a synced exposure window is placed by the clock relation.
    let (time, time_error) = match time_calibration(&seq, options, transfer) {
        Ok(t) => (Some(t), None),
        Err(e) => (None, Some(chain(&e))),
    };
    let views = examine_views(&seq, options, transfer, time.as_ref())?;
    let (src, dst, paired) = correspondences(&views);
    let (homography, homography_error) = if paired == 0 {
        (None, Some(no_pairs_reason(&views)))
    } else {
        match estimate_homography(&src, &dst, &HomographyOptions::default()) {
            Ok(h) => (Some(h), None),
            Err(e) => (None, Some(format!("event → frame homography: {e}"))),
        }
    };

    let event_to_frame = homography.as_ref().map(|h| {
        let m = h.homography.to_row_major();
        let s = m[8];
        EventToFrameCalibration {
            homography: m.iter().map(|v| v / s).collect(),
            event_width: geometry.width.into(),
            event_height: geometry.height.into(),
            frame_width: frame_sensor.width,
            frame_height: frame_sensor.height,
            views: paired,
            points: h.num_inliers(),
            rms_px: h.inlier_residuals.rms,
            max_px: h.inlier_residuals.max,
        }
    });
    let mut file = CalibrationFile::new(event_to_frame, time.clone());
    file.frame_camera = options.frame_camera.clone();
    let undistorted_homography = options
        .frame_camera
        .as_ref()
        .filter(|_| paired > 0)
        .and_then(|c| {
            let cam = c.camera();
            let dst: Vec<Point2<f64>> = dst
                .iter()
                .map(|p| cam.undistort_pixel(*p))
                .collect::<std::result::Result<_, _>>()
                .ok()?;
            estimate_homography(&src, &dst, &HomographyOptions::default()).ok()
        });
    Ok(CalibrationReport {
        views,
        homography,
        undistorted_homography,
        homography_error,
        time,
        time_error,
        file,
    })
}

/// The frames to examine: at most `max_views`, evenly spread.
/// Frame `i` of `seq` as linear-light luminance; errors name the frame file.
fn frame_luminance(
    seq: &SequenceReader,
    i: usize,
    transfer: Transfer,
) -> Result<crate::image::FloatImage, CalibrateError> {
    let image = seq.read_frame(i)?;
    let luma = from_rig_image(&image, transfer).map_err(|source| CalibrateError::Frame {
        file: seq.frames()[i].file.clone(),
        source,
    })?;
    Ok(luma.luminance())
}

fn chosen_frames(n: usize, max_views: usize) -> Vec<usize> {
    let k = max_views.clamp(1, n);
    (0..k).map(|i| i * n / k).collect()
}

fn examine_views(
    seq: &SequenceReader,
    options: &CalibrateOptions,
    transfer: Transfer,
    time: Option<&TimeCalibration>,
) -> Result<Vec<ViewResult>, CalibrateError> {
    let (ev_w, ev_h) = (
        seq.geometry().width as usize,
        seq.geometry().height as usize,
    );
    let detector = DetectorOptions::default();
    let half_exposure_us = seq
        .manifest()
        .frame_sensor
        .as_ref()
        .and_then(|f| f.exposure_us)
        .map_or(0, |e| (e / 2.0).round() as i64);
    let mut views = Vec::new();
    for i in chosen_frames(seq.frames().len(), options.max_views) {
        let record = &seq.frames()[i];
        let luma = frame_luminance(seq, i, transfer)?;
        // Detect in the encoded domain, where a board's contrast looks as a person sees it.
        let encoded: Vec<f32> = luma
            .data()
            .iter()
            .map(|&v| transfer.from_linear(v))
            .collect();
        let in_frame = detect_chessboard_f32(
            luma.width(),
            luma.height(),
            &encoded,
            &options.board,
            &detector,
        )
        .map_err(|e| format!("{}: {e}", record.file))
        .map(|mut d| {
            if options.refine_frame_in_linear_light {
                refine_in_linear_light(&luma, &mut d, &options.board, &detector);
            }
            d
        });
        // The frame's mid-exposure on the event clock: from the sync that recorded it, else
        // from the clock relation just calibrated.
        let mid = record.mid_exposure_us().or_else(|| {
            time.map(|t| {
                let f = record.device_ns.div_euclid(1000) + half_exposure_us;
                let df = (f - t.reference_us) as f64;
                f + (t.offset_us + t.drift_ppm * 1e-6 * df).round() as i64
            })
        });
        let in_events = match mid {
            None => Err(format!(
                "{}: exposure unknown on the event clock (no trigger sync, no clock calibration)",
                record.file
            )),
            Some(mid) => {
                let mut events = EventBuffer::default();
                let mut triggers: Vec<TriggerEvent> = Vec::new();
                let half = options.event_window_us / 2;
                seq.read_window(mid - half, mid + half, &mut events, &mut triggers)?;
                if events.is_empty() {
                    Err(format!("no events within ±{half} µs of {}", record.file))
                } else {
                    let img = count_image(events.as_slice(), ev_w, ev_h);
                    detect_chessboard_f32(ev_w, ev_h, &img, &options.board, &detector)
                        .map_err(|e| format!("events around {}: {e}", record.file))
                }
            }
        };
        views.push(ViewResult {
            frame: i,
            in_frame,
            in_events,
        });
    }
    Ok(views)
}

/// Refines a frame's corners once more on linear light. A camera pixel integrates linear
/// light, so there a straight edge's profile is the pixel's area coverage, symmetric about the
/// edge; the transfer curve (sRGB's is steepest near black) makes a pixel that barely touches a
/// bright square look half bright, which pulls sub-pixel corners towards pixel centres. On the
/// simulated board this cut the corner error from 0.12 to 0.03 px rms. A corner that does not
/// refine, or moves by more than a pixel, keeps its position from the encoded image.
fn refine_in_linear_light(
    luma: &crate::image::FloatImage,
    detection: &mut BoardDetection,
    board: &BoardSpec,
    detector: &DetectorOptions,
) {
    let Some(sub) = &detector.subpixel else {
        return;
    };
    let Ok(gray) = GrayImage::from_f32(luma.width(), luma.height(), luma.data(), "linear") else {
        return;
    };
    let mut corners = detection.corners.clone();
    let refined = refine_grid(&gray, &mut corners, board.cols, board.rows, sub);
    for (i, c) in corners.into_iter().enumerate() {
        if refined[i] && (c - detection.corners[i]).norm() <= 1.0 {
            detection.corners[i] = c;
        }
    }
}

/// Corner pairs (event image → frame) of every view seen by both sensors.
fn correspondences(views: &[ViewResult]) -> (Vec<Point2<f64>>, Vec<Point2<f64>>, usize) {
    let mut src = Vec::new();
    let mut dst = Vec::new();
    let mut paired = 0;
    for v in views {
        if let (Ok(f), Ok(e)) = (&v.in_frame, &v.in_events) {
            src.extend_from_slice(&e.corners);
            dst.extend_from_slice(&f.corners);
            paired += 1;
        }
    }
    (src, dst, paired)
}

fn no_pairs_reason(views: &[ViewResult]) -> String {
    let frames = views.iter().filter(|v| v.in_frame.is_ok()).count();
    let events = views.iter().filter(|v| v.in_events.is_ok()).count();
    format!(
        "no frame had the board found by both sensors ({} examined: board in {frames} frames, \
         in {events} event images)",
        views.len()
    )
}

/// From the strobe edges when the manifest names the strobe channel and edges exist; otherwise
/// from scene activity.
fn time_calibration(
    seq: &SequenceReader,
    options: &CalibrateOptions,
    transfer: Transfer,
) -> Result<TimeCalibration, CalibrateError> {
    let manifest = seq.manifest();
    let frames = seq.frames();
    if let Some(ch) = manifest.rig.strobe_channel {
        if seq.triggers().iter().any(|t| t.channel == ch) {
            let stamps: Vec<_> = frames.iter().map(|f| f.stamp()).collect();
            let mut config = strobe_sync_config(manifest);
            config.matching.offset_hint_us = stored_offset_hint(frames);
            let sync = sync_frames(seq.triggers(), ch, &stamps, &config).map_err(|source| {
                CalibrateError::TriggerSync {
                    channel: ch,
                    source,
                }
            })?;
            let model = sync.clock.model;
            let reference_us = model.device_ref_us;
            return Ok(TimeCalibration {
                method: "triggers".into(),
                // At the reference sample the model predicts event_ref + intercept.
                offset_us: (model.event_ref_us - reference_us) as f64 + model.intercept_us,
                reference_us,
                drift_ppm: model.drift_ppm(),
                residual_rms_us: sync.clock.rms_us,
                samples: sync.clock.inlier_count,
            });
        }
    }
    activity_time(seq, options, transfer)
}

/// Frame changes (mean |Δ log I| of consecutive frames) against event counts.
fn activity_time(
    seq: &SequenceReader,
    options: &CalibrateOptions,
    transfer: Transfer,
) -> Result<TimeCalibration, CalibrateError> {
    let frames = seq.frames();
    if frames.len() < 9 {
        return Err(CalibrateError::TooFewFrames {
            frames: frames.len(),
        });
    }
    let mut changes = Vec::with_capacity(frames.len() - 1);
    let mut prev: Option<(i64, Vec<f32>)> = None;
    for (i, record) in frames.iter().enumerate() {
        let luma = frame_luminance(seq, i, transfer)?;
        let log: Vec<f32> = luma
            .data()
            .iter()
            .map(|&v| (v.max(0.0) + 1e-3).ln())
            .collect();
        // Mid-exposure on the frame camera's clock, µs.
        let t = record.device_ns.div_euclid(1000);
        if let Some((pt, p)) = &prev {
            if t > *pt {
                let change = p
                    .iter()
                    .zip(&log)
                    .map(|(a, b)| (a - b).abs() as f64)
                    .sum::<f64>()
                    / log.len() as f64;
                changes.push(FrameChange {
                    from_us: *pt,
                    to_us: t,
                    change,
                });
            }
        }
        prev = Some((t, log));
    }
    let mut events = EventBuffer::default();
    let mut triggers = Vec::new();
    let (t0, t1) = seq.time_range().ok_or_else(|| CalibrateError::NoEvents {
        events: seq.events_path(),
    })?;
    seq.read_window(t0, t1 + 1, &mut events, &mut triggers)?;
    let est = estimate_activity_offset(
        &events.t,
        &changes,
        &ActivityOptions {
            max_offset_us: options.max_offset_us,
            ..ActivityOptions::default()
        },
    )?;
    Ok(TimeCalibration {
        method: "activity".into(),
        offset_us: est.offset_us,
        reference_us: est.reference_us,
        drift_ppm: est.drift_ppm,
        residual_rms_us: est.plateau_half_width_us,
        samples: changes.len(),
    })
}
