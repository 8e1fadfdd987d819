//! A whole simulated sequence from real GS frames (what `evshutter simulate --frames DIR`
//! runs): sharp RS, blurry RS and GS ground truth by flow-based interpolation
//! ([`super::interpolate`]), and the events of the whole span from the same latent video.
//!
//! One sweep over the frame pairs computes each pair's flow and each latent frame once: the
//! RS images accumulate them (Eq. 1 per row) and the ESIM simulator is advanced through every
//! latent frame's luminance, from the first GS frame to the last, at the latent frames' times
//! (1 µs resolution). With adaptive interpolation the latent frames are ≤ 1 px apart, which is
//! what keeps the simulator's linear-in-time log intensity close to the real motion (vid2e).
//! The events of a frame's span are written before the frame, so a stopped run keeps every
//! frame with its events; the sequence layout is the one `--scene` writes (`docs/format.md`
//! §9), with the source folder and the interpolation recorded in `[simulation]`.
use std::path::Path;
use std::time::{Duration, Instant};

use evshutter_rig::events::{EventBuffer, Geometry};
use evshutter_rig::sequence::{EventSensor, Manifest, WriterOptions};

use super::events::{resample_to_event_sensor, EventSimConfig};
use super::interpolate::{
    plan_rs_frames, simulate_rs_sweep, GsSequence, RsFrames, RsSimSettings, SimStats, SweepItem,
};
use super::output::{RenderedFrame, SimSequenceOptions, SimulationInfo, SourceFrames};
use super::pipeline::{open_outputs, EventSensorGrid};
use super::SimSequenceError;
use crate::image::FloatImage;

/// Everything a simulation from GS frames needs besides the frames.
#[derive(Clone, Debug)]
pub struct FramesSimSettings {
    /// Readout, blurry exposure (0 = the blurry images equal the sharp ones), interpolation,
    /// which RS frames, t_refs, flow parameters.
    pub rs: RsSimSettings,
    /// Keep at most this many of the RS frames `rs.frames` asks for (the first ones).
    pub max_frames: Option<usize>,
    /// Recorded as `[frame_sensor] frame_rate_hz` (the RS frame rate, when periodic).
    pub frame_rate_hz: Option<f64>,
    pub events: EventSimConfig,
    pub event_sensor: Option<EventSensorGrid>,
    /// The source folder and timestamps file, for `[simulation]`.
    pub source_folder: String,
    pub source_timestamps: String,
    pub writer: WriterOptions,
}

/// What a simulation from GS frames did.
#[derive(Clone, Debug)]
pub struct FramesSimReport {
    pub frames: usize,
    pub events: u64,
    /// Latent frames fed to the event simulator (GS frames included).
    pub latent_frames: u64,
    /// Flow, steps and synthesis figures of the sweep.
    pub stats: SimStats,
    pub event_time: Duration,
    pub elapsed: Duration,
    pub manifest: Manifest,
}

/// The first-row mid-exposure times of the RS frames `settings` gives, checked: they fit the
/// sequence, and the readout is not longer than the interval between two frames (a rolling
/// shutter reads frame k + 1 only after the last row of frame k).
pub fn plan_frames(
    seq: &GsSequence,
    settings: &FramesSimSettings,
) -> Result<Vec<i64>, SimSequenceError> {
    let mut starts = plan_rs_frames(seq, &settings.rs)?;
    if let Some(n) = settings.max_frames {
        if n == 0 {
            return Err(SimSequenceError::NoFrames);
        }
        starts.truncate(n);
    }
    for pair in starts.windows(2) {
        let gap = pair[1] - pair[0];
        if settings.rs.readout_us > gap {
            return Err(SimSequenceError::ReadoutOverlap {
                readout_us: settings.rs.readout_us,
                gap_us: gap,
                from_us: pair[0],
                to_us: pair[1],
            });
        }
    }
    Ok(starts)
}

/// Simulates RS frames and events from `seq` into a new sequence folder `out`.
/// `progress(done, total)` is called after every frame pair.
pub fn simulate_frames(
    seq: &GsSequence,
    settings: &FramesSimSettings,
    out: &Path,
    mut progress: impl FnMut(usize, usize),
) -> Result<FramesSimReport, SimSequenceError> {
    let start = Instant::now();
    if settings.rs.t_refs.is_empty() {
        return Err(SimSequenceError::NoTRefs);
    }
    let starts = plan_frames(seq, settings)?;
    let first_us = seq.time(0);
    if first_us < 0 {
        return Err(SimSequenceError::NegativeFrameTime {
            timestamps: settings.source_timestamps.clone(),
            first_us,
        });
    }
    let (w, h) = (seq.width() as u32, seq.height() as u32);
    let geometry = settings
        .event_sensor
        .map_or(Geometry::new(w as u16, h as u16), |g| g.geometry);
    if settings.event_sensor.is_none() && (w > 2048 || h > 2048) {
        return Err(SimSequenceError::FrameTooLarge {
            source_name: settings.source_folder.clone(),
            width: w,
            height: h,
        });
    }
    let mut rs = settings.rs.clone();
    rs.frames = RsFrames::At(starts.clone());
    let info = SimulationInfo {
        source_frames: Some(SourceFrames {
            folder: settings.source_folder.clone(),
            timestamps: settings.source_timestamps.clone(),
            frames: seq.len() as u64,
            interpolation: rs.interpolation.to_string(),
        }),
        ..SimulationInfo::of_simulation(
            settings.source_folder.clone(),
            &settings.events,
            rs.exposure_us,
            settings
                .event_sensor
                .map(|g| g.event_to_frame.to_row_major()),
        )
    };
    let mut options = SimSequenceOptions::new(w, h, rs.readout_us, geometry, info);
    options.frame_rate_hz = settings.frame_rate_hz;
    options.writer = settings.writer;
    let (mut writer, mut sim) = open_outputs(out, &options, geometry, &settings.events)?;
    let grid = settings.event_sensor;
    let to_event_sensor = |img: &FloatImage| -> Result<Option<FloatImage>, SimSequenceError> {
        Ok(match grid {
            None => None,
            Some(g) => Some(resample_to_event_sensor(
                img,
                g.event_to_frame,
                g.geometry.width as usize,
                g.geometry.height as usize,
            )?),
        })
    };

    let mut events = EventBuffer::new();
    let mut report = FramesSimReport {
        frames: 0,
        events: 0,
        latent_frames: 0,
        stats: SimStats::default(),
        event_time: Duration::ZERO,
        elapsed: Duration::ZERO,
        manifest: Manifest::new(EventSensor::new(geometry), None),
    };
    let stats = simulate_rs_sweep(seq, &rs, true, |item| -> Result<(), SimSequenceError> {
        match item {
            SweepItem::Latent { t_us, image, .. } => {
                let clock = Instant::now();
                let resampled = to_event_sensor(image)?;
                let luma = resampled.as_ref().unwrap_or(image);
                if report.latent_frames == 0 {
                    sim.reset(t_us, luma)
                } else {
                    sim.advance(t_us, luma, &mut events).map(|_| ())
                }
                .map_err(|e| SimSequenceError::LatentEvents {
                    t_us,
                    source: Box::new(e),
                })?;
                report.latent_frames += 1;
                report.event_time += clock.elapsed();
            }
            SweepItem::Rs(f) => {
                writer.write_events(events.as_slice(), &[])?;
                report.events += events.len() as u64;
                events.clear();
                let frame = RenderedFrame {
                    frame_id: report.frames as u64,
                    first_row_mid_us: f.sharp_timing.first_row_mid_us,
                    blurry: f.blurry.unwrap_or_else(|| f.sharp.clone()),
                    sharp: f.sharp,
                    gt: f.gt,
                };
                writer.write_frame(&frame)?;
                report.frames += 1;
            }
            SweepItem::PairDone { index, pairs } => progress(index + 1, pairs),
        }
        Ok(())
    })?;
    writer.write_events(events.as_slice(), &[])?;
    report.events += events.len() as u64;
    report.stats = stats;
    report.manifest = writer.finish()?;
    report.elapsed = start.elapsed();
    Ok(report)
}
