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

use anyhow::{bail, Context, Result};
use evshutter_rig::events::{EventBuffer, Geometry};
use evshutter_rig::sequence::{EventSensor, Manifest, WriterOptions};

use super::events::{resample_to_event_sensor, EventSimConfig};
use super::interpolate::{
    plan_rs_frames, simulate_rs_sweep, GsSequence, RsFrames, RsSimSettings, SimStats, SweepItem,
};
use super::output::{RenderedFrame, SimSequenceOptions, SimulationInfo, SourceFrames};
use super::pipeline::{open_outputs, EventSensorGrid};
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
pub fn plan_frames(seq: &GsSequence, settings: &FramesSimSettings) -> Result<Vec<i64>> {
    let mut starts = plan_rs_frames(seq, &settings.rs)?;
    if let Some(n) = settings.max_frames {
        if n == 0 {
            bail!("frames = 0: nothing to simulate");
        }
        starts.truncate(n);
    }
    for pair in starts.windows(2) {
        let gap = pair[1] - pair[0];
        if settings.rs.readout_us > gap {
            bail!(
                "readout_us = {} is longer than the {gap} µs between RS frames at {} and {} µs: \
                 a rolling shutter reads the next frame only after the last row of this one \
                 (lower the readout or the RS frame rate)",
                settings.rs.readout_us,
                pair[0],
                pair[1]
            );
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
) -> Result<FramesSimReport> {
    let start = Instant::now();
    if settings.rs.t_refs.is_empty() {
        bail!("t_refs is empty: name at least one ground-truth time");
    }
    let starts = plan_frames(seq, settings)?;
    let first_us = seq.time(0);
    if first_us < 0 {
        bail!(
            "{}: the first frame is at {first_us} µs, but event times start at 0 (shift the \
             timestamps)",
            settings.source_timestamps
        );
    }
    let (w, h) = (seq.width() as u32, seq.height() as u32);
    let geometry = settings
        .event_sensor
        .map_or(Geometry::new(w as u16, h as u16), |g| g.geometry);
    if settings.event_sensor.is_none() && (w > 2048 || h > 2048) {
        bail!(
            "{}: {w}×{h} frames are too large for an EVT 3.0 event sensor of the same grid \
             (≤ 2048 per side)",
            settings.source_folder
        );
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
    let to_event_sensor = |img: &FloatImage| -> Result<Option<FloatImage>> {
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
    let stats = simulate_rs_sweep(seq, &rs, true, |item| -> Result<()> {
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
                .with_context(|| {
                    format!("simulating events up to the latent frame at {t_us} µs")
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
