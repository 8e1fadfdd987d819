//! A whole simulated sequence from a scene: RS frames at a frame rate, their blurry versions and
//! GS ground truth, and the events of the whole span (what `evshutter simulate --scene` runs).
//!
//! The events are simulated continuously from the first exposure start to the last exposure
//! end, with adaptive sampling of the scene's luminance (rendered on the event sensor's own
//! pixel grid when it differs from the frame camera's, through the event → frame homography),
//! and written before each frame, so a stopped run keeps every frame with its events.
use std::path::Path;
use std::time::{Duration, Instant};

use evshutter_calibration::Homography;
use evshutter_rig::events::{EventBuffer, Geometry, TriggerEvent};
use evshutter_rig::sequence::{Manifest, WriterOptions};

use super::events::{
    centred_homography, resample_to_event_sensor, simulate_adaptive_sensors, AdaptiveConfig,
    EventSimConfig, EventSimulator,
};
use super::output::{
    render_frame, FramePlan, SimSequenceOptions, SimSequenceWriter, SimulationInfo,
};
use super::strobe::FrameStrobe;
use super::{render_luma, Scene, SimSequenceError};

/// Where in each RS frame the GS ground truth is taken.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RefPoint {
    /// Mid-exposure of the first row.
    First,
    /// Mid-exposure of the central row (the paper's t_ref).
    Middle,
    /// Mid-exposure of the last row.
    Last,
    /// This many µs after the first row's mid-exposure.
    Offset(i64),
}

impl RefPoint {
    /// The time for a frame whose row 0 is at `t0` with readout `readout_us` and height `h`.
    pub fn time_us(self, t0: i64, readout_us: i64, h: u32) -> i64 {
        let timing = crate::timing::RowTiming {
            height: h,
            first_row_mid_us: t0,
            readout_us,
            exposure_us: 0,
        };
        match self {
            RefPoint::First => t0,
            RefPoint::Middle => timing.middle_mid_us(),
            RefPoint::Last => timing.last_row_mid_us(),
            RefPoint::Offset(d) => t0 + d,
        }
    }

    /// The same point as the simulator from GS frames names it, for frames of height `h`.
    pub fn as_ref_time(self, h: u32) -> super::interpolate::RefTime {
        use super::interpolate::RefTime;
        match self {
            RefPoint::First => RefTime::Row(0),
            RefPoint::Middle => RefTime::MiddleRow,
            RefPoint::Last => RefTime::Row(h.saturating_sub(1)),
            RefPoint::Offset(d) => RefTime::OffsetUs(d),
        }
    }
}

impl std::str::FromStr for RefPoint {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "first" => Ok(RefPoint::First),
            "middle" => Ok(RefPoint::Middle),
            "last" => Ok(RefPoint::Last),
            other => other.parse::<i64>().map(RefPoint::Offset).map_err(|_| {
                format!("t_ref {other:?}: expected first, middle, last or µs after row 0")
            }),
        }
    }
}

/// The event sensor when it is not the frame camera's pixel grid (a misaligned beamsplitter).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EventSensorGrid {
    pub geometry: Geometry,
    /// Maps event pixels to frame pixels (`[simulation] event_to_frame` stores it row-major).
    pub event_to_frame: Homography,
}

impl EventSensorGrid {
    /// An event sensor of `geometry` behind a beamsplitter over a `frame` = (width, height)
    /// image: its centre on the frame's centre shifted by `shift_frame_px`, one event pixel
    /// `frame_px_per_event_px` frame pixels wide, rotated by `rotation_rad` against the frame
    /// (a similarity; [`centred_homography`]).
    pub fn centred(
        geometry: Geometry,
        frame: (usize, usize),
        frame_px_per_event_px: f64,
        rotation_rad: f64,
        shift_frame_px: (f64, f64),
    ) -> Self {
        Self {
            geometry,
            event_to_frame: centred_homography(
                (geometry.width as usize, geometry.height as usize),
                frame,
                frame_px_per_event_px,
                rotation_rad,
                shift_frame_px,
            ),
        }
    }

    /// An event sensor of `geometry` with the whole event → frame homography given, row-major
    /// (as `[simulation] event_to_frame` stores it).
    pub fn from_row_major(geometry: Geometry, event_to_frame: [f64; 9]) -> Self {
        Self {
            geometry,
            event_to_frame: Homography::from_row_major(event_to_frame),
        }
    }
}

/// Everything a scene simulation needs besides the scene.
#[derive(Clone, Debug)]
pub struct SceneSimSettings {
    /// RS frames to simulate.
    pub frames: usize,
    /// RS frame rate (frame starts are `1e6 / fps` µs apart).
    pub frame_rate_hz: f64,
    /// Row 0's mid-exposure of the first frame, µs on the event clock.
    pub start_us: i64,
    pub readout_us: i64,
    /// Exposure of the blurry RS images (the sharp ones are instantaneous).
    pub blurry_exposure_us: i64,
    pub t_refs: Vec<RefPoint>,
    pub events: EventSimConfig,
    pub adaptive: AdaptiveConfig,
    pub event_sensor: Option<EventSensorGrid>,
    /// The scene's name or spec file, for `[simulation] scene`.
    pub scene_name: String,
    pub writer: WriterOptions,
    /// The frame camera's own clock and its exposure strobe wired to trigger-in (a
    /// calibration sequence: device stamps on that clock, strobe edges among the events).
    pub strobe: Option<FrameStrobe>,
}

/// What a simulation did.
#[derive(Clone, Debug)]
pub struct SceneSimReport {
    pub frames: usize,
    pub events: u64,
    pub samples_rendered: u64,
    pub render_time: Duration,
    pub event_time: Duration,
    pub frame_time: Duration,
    pub elapsed: Duration,
    pub manifest: Manifest,
}

fn info(settings: &SceneSimSettings, events: &EventSimConfig) -> SimulationInfo {
    SimulationInfo::of_simulation(
        settings.scene_name.clone(),
        events,
        settings.blurry_exposure_us,
        settings
            .event_sensor
            .map(|g| g.event_to_frame.to_row_major()),
    )
}

/// Simulates `settings.frames` RS frames of `scene` and their events into a new sequence.
/// `progress(done, total)` is called after every frame.
pub fn simulate_scene(
    scene: &Scene,
    settings: &SceneSimSettings,
    out: &Path,
    progress: impl FnMut(usize, usize),
) -> Result<SceneSimReport, SimSequenceError> {
    let sensors = [(settings.events.clone(), out)];
    let mut reports = simulate_scene_sensors(scene, settings, &sensors, progress)?;
    Ok(reports.remove(0))
}

/// [`simulate_scene`] for several event sensors at once, one sequence each: `sensors` pairs
/// each sensor's model (it replaces `settings.events`) with its new sequence folder. Every
/// frame and every luminance sample is rendered once for all of them
/// ([`simulate_adaptive_sensors`]), and each sequence is exactly what [`simulate_scene`] writes
/// for that sensor alone — e.g. `evshutter bench`'s clean and noisy sensors for the price of
/// one render. The sensors must share `log_eps`. One report per sensor; the render times in
/// each are those of the shared pass.
pub fn simulate_scene_sensors(
    scene: &Scene,
    settings: &SceneSimSettings,
    sensors: &[(EventSimConfig, &Path)],
    mut progress: impl FnMut(usize, usize),
) -> Result<Vec<SceneSimReport>, SimSequenceError> {
    let start = Instant::now();
    if settings.frames == 0 {
        return Err(SimSequenceError::NoFrames);
    }
    if !(settings.frame_rate_hz.is_finite() && settings.frame_rate_hz > 0.0) {
        return Err(SimSequenceError::FrameRate {
            value: settings.frame_rate_hz,
        });
    }
    if settings.t_refs.is_empty() {
        return Err(SimSequenceError::NoTRefs);
    }
    let (w, h) = (scene.width as u32, scene.height as u32);
    let geometry = settings
        .event_sensor
        .map_or(Geometry::new(w as u16, h as u16), |g| g.geometry);
    if settings.event_sensor.is_none() && (w > 2048 || h > 2048) {
        return Err(SimSequenceError::FrameTooLarge {
            source_name: settings.scene_name.clone(),
            width: w,
            height: h,
        });
    }
    if let Some(s) = &settings.strobe {
        s.validate()?;
    }
    let mut writers = Vec::with_capacity(sensors.len());
    let mut sims = Vec::with_capacity(sensors.len());
    for (events, out) in sensors {
        let mut options =
            SimSequenceOptions::new(w, h, settings.readout_us, geometry, info(settings, events));
        options.frame_rate_hz = Some(settings.frame_rate_hz);
        options.writer = settings.writer;
        options.strobe = settings.strobe;
        let (writer, sim) = open_outputs(out, &options, geometry, events)?;
        writers.push(writer);
        sims.push(sim);
    }
    let event_grid = settings.event_sensor;
    let render_events = |t: i64| -> Result<crate::image::FloatImage, String> {
        let luma = render_luma(scene, t);
        match event_grid {
            None => Ok(luma),
            Some(g) => resample_to_event_sensor(
                &luma,
                g.event_to_frame,
                g.geometry.width as usize,
                g.geometry.height as usize,
            )
            .map_err(|e| e.to_string()),
        }
    };
    let period_us = (1e6 / settings.frame_rate_hz).round() as i64;
    let half_exp = settings.blurry_exposure_us / 2;
    let span_end = |k: usize| {
        let t0 = settings.start_us + k as i64 * period_us;
        let last_gt = settings
            .t_refs
            .iter()
            .map(|r| r.time_us(t0, settings.readout_us, h))
            .max()
            .unwrap_or(t0);
        (t0 + settings.readout_us + settings.blurry_exposure_us - half_exp).max(last_gt) + 1
    };
    // Every strobe edge of the run, in time order (windows never overlap at a sane frame rate;
    // sorting keeps the writer's order rule even when they do).
    let mut edges: Vec<TriggerEvent> = settings.strobe.map_or_else(Vec::new, |s| {
        (0..settings.frames)
            .flat_map(|k| {
                let t0 = settings.start_us + k as i64 * period_us;
                s.edges(&s.window(t0, settings.readout_us))
            })
            .collect()
    });
    edges.sort_by_key(|e| e.t);
    let mut next_edge = 0;
    let strobe_start = edges.first().map_or(i64::MAX, |e| e.t);
    let mut t_events = (settings.start_us - half_exp).min(strobe_start).min(
        settings
            .t_refs
            .iter()
            .map(|r| r.time_us(settings.start_us, settings.readout_us, h))
            .min()
            .unwrap_or(settings.start_us),
    );
    if t_events < 0 {
        return Err(SimSequenceError::StartTooEarly {
            first_us: t_events,
            min_start_us: settings.start_us - t_events,
        });
    }
    let mut report = SceneSimReport {
        frames: 0,
        events: 0,
        samples_rendered: 0,
        render_time: Duration::ZERO,
        event_time: Duration::ZERO,
        frame_time: Duration::ZERO,
        elapsed: Duration::ZERO,
        manifest: Manifest::new(evshutter_rig::sequence::EventSensor::new(geometry), None),
    };
    let mut events_of_sensor = vec![0u64; sensors.len()];
    let mut events: Vec<EventBuffer> = (0..sensors.len()).map(|_| EventBuffer::new()).collect();
    for k in 0..settings.frames {
        let t0 = settings.start_us + k as i64 * period_us;
        let mut end = span_end(k).max(t_events);
        if k + 1 == settings.frames {
            // The last strobe edge belongs in the stream too.
            end = end.max(edges.last().map_or(end, |e| e.t + 1));
        }
        events.iter_mut().for_each(EventBuffer::clear);
        let adaptive = illumination_bounded(scene, &settings.adaptive, t_events, end);
        let stats = simulate_adaptive_sensors(
            &mut sims,
            render_events,
            t_events,
            end,
            &adaptive,
            &mut events,
        )
        .map_err(|e| SimSequenceError::FrameEvents {
            frame: k,
            source: Box::new(e),
        })?;
        report.samples_rendered += stats.samples_rendered;
        report.render_time += stats.render_time;
        report.event_time += stats.sim_time;
        t_events = end;
        let first_edge = next_edge;
        next_edge += edges[next_edge..].partition_point(|e| e.t < end);
        for ((writer, events), count) in writers.iter_mut().zip(&events).zip(&mut events_of_sensor)
        {
            writer.write_events(events.as_slice(), &edges[first_edge..next_edge])?;
            *count += events.len() as u64;
        }
        let t = Instant::now();
        let plan = FramePlan {
            frame_id: k as u64,
            first_row_mid_us: t0,
            gt_refs_us: settings
                .t_refs
                .iter()
                .map(|r| r.time_us(t0, settings.readout_us, h))
                .collect(),
        };
        let frame = render_frame(
            scene,
            &plan,
            settings.readout_us,
            settings.blurry_exposure_us,
        )?;
        report.frame_time += t.elapsed();
        for writer in &mut writers {
            writer.write_frame(&frame)?;
        }
        report.frames += 1;
        progress(k + 1, settings.frames);
    }
    report.elapsed = start.elapsed();
    writers
        .into_iter()
        .zip(events_of_sensor)
        .map(|(writer, events)| {
            Ok(SceneSimReport {
                events,
                manifest: writer.finish()?,
                ..report.clone()
            })
        })
        .collect()
}

/// The adaptive sampler only sees its samples: an illumination that oscillates faster than its
/// longest step (a blinking calibration monitor) looks constant between two samples in the same
/// phase, and no event would fire. The scene knows how fast its light changes, so the longest
/// step is capped to resolve it (`max_log_step` of log change, 32 steps per oscillation).
fn illumination_bounded(
    scene: &Scene,
    adaptive: &AdaptiveConfig,
    t0_us: i64,
    t1_us: i64,
) -> AdaptiveConfig {
    let step_s = scene.illumination.ev.max_step(
        scene.seconds(t0_us),
        scene.seconds(t1_us),
        adaptive.max_log_step / std::f64::consts::LN_2,
    );
    let mut out = adaptive.clone();
    if step_s.is_finite() {
        let step_us = (step_s * 1e6).floor().clamp(1.0, i64::MAX as f64) as i64;
        out.max_step_us = out.max_step_us.min(step_us.max(out.min_step_us));
    }
    out
}

/// The sequence writer of `out` and an event simulator on the event sensor's grid: the two
/// sinks every simulation (from a scene or from GS frames) feeds.
pub(crate) fn open_outputs(
    out: &Path,
    options: &SimSequenceOptions,
    geometry: Geometry,
    events: &EventSimConfig,
) -> Result<(SimSequenceWriter, EventSimulator), SimSequenceError> {
    let writer = SimSequenceWriter::create(out, options).map_err(|e| SimSequenceError::Create {
        path: out.to_path_buf(),
        source: Box::new(e),
    })?;
    let sim = EventSimulator::new(
        geometry.width as usize,
        geometry.height as usize,
        events.clone(),
    )?;
    Ok((writer, sim))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::output::SimSequence;

    /// Two frames of the built-in `translate` scene, 64 px wide, with event digests in the manifest.
    fn small_translate() -> (Scene, SceneSimSettings) {
        let options = crate::sim::spec::BuildOptions {
            width: Some(64),
            ..Default::default()
        };
        let scene = crate::sim::builtin::scene("translate", &options).unwrap();
        let settings = SceneSimSettings {
            frames: 2,
            frame_rate_hz: 30.0,
            start_us: 100_000,
            readout_us: 10_000,
            blurry_exposure_us: 4_000,
            t_refs: vec![RefPoint::Middle],
            events: EventSimConfig::clean(),
            adaptive: AdaptiveConfig::default(),
            event_sensor: None,
            scene_name: "translate".into(),
            writer: WriterOptions {
                digests: true,
                ..WriterOptions::default()
            },
            strobe: None,
        };
        (scene, settings)
    }

    #[test]
    fn sensors_simulated_in_one_pass_get_the_sequences_of_their_own_runs() {
        let (scene, settings) = small_translate();
        let dir = tempfile::tempdir().unwrap();
        let at = |name: &str| dir.path().join(name);
        let sensors = [
            EventSimConfig::clean(),
            EventSimConfig::noisy().with_seed(7),
        ];
        let (shared_clean, shared_noisy) = (at("shared-clean"), at("shared-noisy"));
        let shared = simulate_scene_sensors(
            &scene,
            &settings,
            &[
                (sensors[0].clone(), shared_clean.as_path()),
                (sensors[1].clone(), shared_noisy.as_path()),
            ],
            |_, _| {},
        )
        .unwrap();
        let mut digests = Vec::new();
        for (i, (events, shared_dir)) in sensors
            .iter()
            .zip([&shared_clean, &shared_noisy])
            .enumerate()
        {
            let alone_dir = at(&format!("alone-{i}"));
            let single = SceneSimSettings {
                events: events.clone(),
                ..settings.clone()
            };
            let alone = simulate_scene(&scene, &single, &alone_dir, |_, _| {}).unwrap();
            assert!(alone.events > 100, "{} events", alone.events);
            assert_eq!(shared[i].events, alone.events, "sensor {i}");
            // The same sample times: one render served both sensors.
            assert_eq!(
                shared[i].samples_rendered, alone.samples_rendered,
                "sensor {i}"
            );
            assert_eq!(shared[i].frames, 2);
            let (a, b) = (
                SimSequence::open(&alone_dir).unwrap(),
                SimSequence::open(shared_dir).unwrap(),
            );
            let digest = a.sequence().manifest().status.digests.clone();
            assert!(digest.is_some());
            assert_eq!(digest, b.sequence().manifest().status.digests, "sensor {i}");
            assert_eq!(a.simulation(), b.simulation(), "sensor {i}");
            for f in 0..a.len() {
                assert_eq!(a.read_sharp(f).unwrap(), b.read_sharp(f).unwrap());
                assert_eq!(a.read_blurry(f).unwrap(), b.read_blurry(f).unwrap());
                assert_eq!(a.read_gt(f, 0).unwrap(), b.read_gt(f, 0).unwrap());
            }
            digests.push(digest);
        }
        assert_ne!(digests[0], digests[1], "the two sensors' events differ");
    }

    #[test]
    fn sensors_with_different_log_eps_are_refused_by_name() {
        let (scene, settings) = small_translate();
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("a"), dir.path().join("b"));
        let other = EventSimConfig {
            log_eps: 1e-2,
            ..EventSimConfig::clean()
        };
        let err = simulate_scene_sensors(
            &scene,
            &settings,
            &[(EventSimConfig::clean(), a.as_path()), (other, b.as_path())],
            |_, _| {},
        )
        .unwrap_err();
        let text = format!("{err}: {:?}", std::error::Error::source(&err));
        assert!(text.contains("log_eps"), "{text}");
    }

    #[test]
    fn a_centred_event_sensor_lands_on_the_frame_centre() {
        // 10×10 event pixels of 2 frame pixels each over a 40×30 frame, shifted by (3, -1).
        let g = EventSensorGrid::centred(Geometry::new(10, 10), (40, 30), 2.0, 0.0, (3.0, -1.0));
        let (u, v) = g.event_to_frame.apply(4.5, 4.5);
        assert!(
            (u - 22.5).abs() < 1e-9 && (v - 13.5).abs() < 1e-9,
            "({u}, {v})"
        );
        let (u, _) = g.event_to_frame.apply(5.5, 4.5);
        assert!(
            (u - 24.5).abs() < 1e-9,
            "one event pixel is two frame pixels: {u}"
        );
        // A quarter turn maps the event x axis onto the frame's y axis.
        let r = EventSensorGrid::centred(
            Geometry::new(10, 10),
            (10, 10),
            1.0,
            std::f64::consts::FRAC_PI_2,
            (0.0, 0.0),
        );
        let (u, v) = r.event_to_frame.apply(5.5, 4.5);
        assert!(
            (u - 4.5).abs() < 1e-9 && (v - 5.5).abs() < 1e-9,
            "({u}, {v})"
        );
        let m = [1.0, 0.0, 2.0, 0.0, 1.0, 3.0, 0.0, 0.0, 1.0];
        let h = EventSensorGrid::from_row_major(Geometry::new(4, 4), m);
        assert_eq!(h.event_to_frame.to_row_major(), m);
    }
}
