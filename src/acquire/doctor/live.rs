//! The strobe wire and the two clocks, checked on running cameras: the frame camera runs with
//! the rig's exposure, rate and strobe; every trigger-in channel of the event camera is on, so
//! a wire on the wrong channel is found, not just missed; exposure-start edges are counted per
//! channel and their period compared with the frames' own timestamps.
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use evshutter_rig::device::{DeviceError, EventCamera, FrameCamera, FrameSettings};
use evshutter_rig::events::{EventBuffer, TriggerEvent};
use evshutter_rig::formats::evt3::Evt3Decoder;
use evshutter_rig::formats::{EventFormat, StreamDecoder, TimePolicy};

use super::{Check, Status};
use crate::acquire::rigfile::RigDescription;

/// How long the live checks run.
#[derive(Clone, Copy, Debug)]
pub struct LiveOptions {
    /// Frames to take.
    pub frames: usize,
    /// Longest wait for one frame.
    pub frame_timeout: Duration,
}

impl Default for LiveOptions {
    fn default() -> Self {
        Self {
            frames: 100,
            frame_timeout: Duration::from_secs(2),
        }
    }
}

/// Drift beyond this is not a crystal's tolerance: a timestamp unit or a rate is wrong.
pub const MAX_DRIFT_PPM: f64 = 1000.0;

/// What the cameras delivered while the frame camera ran.
struct Observed {
    /// Frame device timestamps, µs.
    frames_us: Vec<f64>,
    /// Exposure-start edges by channel, event µs.
    starts: BTreeMap<u8, Vec<i64>>,
}

/// The strobe and clock-drift checks (skipped for a rig without `[trigger]`).
pub fn strobe_and_clock(
    events: &mut dyn EventCamera,
    frames: &mut dyn FrameCamera,
    rig: &RigDescription,
    options: &LiveOptions,
) -> Vec<Check> {
    let Some(wiring) = &rig.trigger else {
        return vec![Check::new(
            "strobe",
            Status::Skip,
            "the rig has no [trigger] (no strobe wire): sync comes from scene activity",
        )];
    };
    let observed = match observe(events, frames, rig, options) {
        Ok(o) => o,
        Err(e) => return vec![Check::new("strobe", Status::Fail, e)],
    };
    let channel = wiring.event_channel;
    let n = observed.frames_us.len();
    let on = |ch: u8| observed.starts.get(&ch).map_or(0, Vec::len);
    let strobe = if (n / 2..=2 * n).contains(&on(channel)) && n > 0 {
        Check::new(
            "strobe",
            Status::Pass,
            format!(
                "{} exposure-start edges on channel {channel} for {n} frames",
                on(channel)
            ),
        )
    } else if let Some((&other, e)) = observed
        .starts
        .iter()
        .filter(|(&c, e)| c != channel && !e.is_empty())
        .max_by_key(|(_, e)| e.len())
    {
        Check::new(
            "strobe",
            Status::Fail,
            format!(
                "{} edges on channel {channel} (trigger.event_channel) for {n} frames, but {} \
                 on channel {other}: the wire ends at channel {other}; set trigger.event_channel \
                 = {other}",
                on(channel),
                e.len()
            ),
        )
    } else if on(channel) == 0 {
        Check::new(
            "strobe",
            Status::Fail,
            format!(
                "no edges on any trigger-in channel while {n} frames were taken: check the wire \
                 from {} to the event camera's trigger-in and its pull-up to 3.3 V (an open-drain \
                 output gives no edge without it; docs/rig.md, Wiring)",
                wiring.strobe.line
            ),
        )
    } else {
        Check::new(
            "strobe",
            Status::Fail,
            format!(
                "{} edges on channel {channel} for {n} frames: edges are lost or doubled; check \
                 the polarity (trigger.active_low) and the pull-up (docs/rig.md)",
                on(channel)
            ),
        )
    };
    let clock = match observed.starts.get(&channel) {
        Some(e) if strobe.status == Status::Pass => clock_drift(e, &observed.frames_us),
        _ => Check::new("clock drift", Status::Skip, "needs the strobe edges"),
    };
    vec![strobe, clock]
}

/// Runs the frame camera for `options.frames` frames with every trigger-in channel on.
fn observe(
    events: &mut dyn EventCamera,
    frames: &mut dyn FrameCamera,
    rig: &RigDescription,
    options: &LiveOptions,
) -> Result<Observed, String> {
    let wiring = rig.trigger.as_ref().expect("checked by the caller");
    let name = events.info().name.clone();
    let format = events.info().format;
    let err = |what: &str, e: DeviceError| format!("{what}: {e}");
    if let Some(t) = events.trigger_input() {
        let ids: Vec<u8> = t.channels().iter().map(|c| c.id).collect();
        for id in ids {
            t.set_enabled(id, true).map_err(|e| err("trigger-in", e))?;
        }
    }
    let fc = &rig.frame_camera;
    frames
        .configure(&FrameSettings {
            exposure_us: fc.exposure_us,
            frame_rate_hz: fc.frame_rate_hz,
            pixel_format: fc.store,
        })
        .map_err(|e| err("frame camera settings", e))?;
    match frames.strobe_output() {
        Some(s) => s
            .set_strobe(Some(&wiring.strobe))
            .map_err(|e| err("strobe output", e))?,
        None => {
            return Err(format!(
                "{}: the frame camera has no strobe output to drive trigger.strobe_line",
                frames.info().name
            ))
        }
    }
    events.start().map_err(|e| err(&name, e))?;
    frames.start().map_err(|e| err("frame camera start", e))?;
    let mut bytes = Vec::new();
    let mut frames_us = Vec::new();
    let mut drain = |events: &mut dyn EventCamera, until: Instant| {
        while Instant::now() < until {
            match events.next_packet(Duration::from_millis(1)) {
                Ok(p) => bytes.extend_from_slice(p.bytes()),
                Err(DeviceError::Timeout { .. }) | Err(DeviceError::Overflow { .. }) => {}
                Err(_) => break,
            }
        }
    };
    let mut failure = None;
    while frames_us.len() < options.frames {
        match frames.next_frame(options.frame_timeout) {
            Ok(f) => frames_us.push(f.info.device_ns as f64 / 1000.0),
            Err(e) => {
                failure = Some(err("frame camera", e));
                break;
            }
        }
        drain(events, Instant::now() + Duration::from_millis(2));
    }
    drain(events, Instant::now() + Duration::from_millis(100));
    let _ = frames.stop();
    let _ = events.stop();
    if let Some(f) = failure {
        return Err(f);
    }
    if format != EventFormat::Evt3 {
        return Err(format!(
            "{name}: counting edges needs EVT 3.0 data, the camera sends {format}"
        ));
    }
    let mut dec = Evt3Decoder::new(None, TimePolicy::Monotonic);
    let (mut ev, mut triggers) = (EventBuffer::new(), Vec::<TriggerEvent>::new());
    dec.decode(&bytes, &mut ev, &mut triggers);
    dec.finish();
    let mut starts: BTreeMap<u8, Vec<i64>> = BTreeMap::new();
    for t in triggers.iter().filter(|t| t.rising != wiring.active_low) {
        starts.entry(t.channel).or_default().push(t.t);
    }
    Ok(Observed { frames_us, starts })
}

/// The ratio of the strobe's period on the event clock to the frames' period on the frame
/// camera's clock, as ppm. Each period is the slope of time over frame number, with gaps
/// (a lost frame or edge) numbered by rounding to the median step.
pub fn clock_drift(edges_us: &[i64], frames_us: &[f64]) -> Check {
    let edges: Vec<f64> = edges_us.iter().map(|&t| t as f64).collect();
    match (period(&edges), period(frames_us)) {
        (Some(pe), Some(pf)) => {
            let ppm = (pe / pf - 1.0) * 1e6;
            let detail = format!(
                "event clock {ppm:+.0} ppm against the frame camera's (strobe period {pe:.2} µs, \
                 frame period {pf:.2} µs, {} frames)",
                frames_us.len()
            );
            if ppm.abs() <= MAX_DRIFT_PPM {
                Check::new("clock drift", Status::Pass, detail)
            } else {
                Check::new(
                    "clock drift",
                    Status::Fail,
                    format!(
                        "{detail}: more than {MAX_DRIFT_PPM} ppm is no crystal's tolerance; the \
                         frames' timestamps are not in ns, or the edges are not this camera's strobe"
                    ),
                )
            }
        }
        _ => Check::new(
            "clock drift",
            Status::Skip,
            "fewer than 10 edges or frames: run longer (--frames)",
        ),
    }
}

/// Least-squares slope of `t` over its (gap-aware) index.
fn period(t: &[f64]) -> Option<f64> {
    if t.len() < 10 {
        return None;
    }
    let mut steps: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    steps.sort_by(f64::total_cmp);
    let step = steps[steps.len() / 2];
    if step <= 0.0 {
        return None;
    }
    let idx: Vec<f64> = t.iter().map(|&v| ((v - t[0]) / step).round()).collect();
    let n = t.len() as f64;
    let (mi, mt) = (idx.iter().sum::<f64>() / n, t.iter().sum::<f64>() / n);
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for (i, v) in idx.iter().zip(t) {
        sxy += (i - mi) * (v - mt);
        sxx += (i - mi) * (i - mi);
    }
    (sxx > 0.0).then(|| sxy / sxx)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drift_is_the_ratio_of_the_periods_and_survives_gaps() {
        let frames: Vec<f64> = (0..100).map(|i| 1e6 + i as f64 * 20_000.0).collect();
        // The event clock runs 50 ppm fast; edge 40 was lost.
        let edges: Vec<i64> = (0..100)
            .filter(|&i| i != 40)
            .map(|i| 7_000 + (i as f64 * 20_001.0) as i64)
            .collect();
        let c = clock_drift(&edges, &frames);
        assert_eq!(c.status, Status::Pass, "{}", c.detail);
        assert!(c.detail.starts_with("event clock +50 ppm"), "{}", c.detail);
        let c = clock_drift(&edges, &frames.iter().map(|t| t * 1.01).collect::<Vec<_>>());
        assert_eq!(c.status, Status::Fail, "{}", c.detail);
        assert_eq!(clock_drift(&edges[..5], &frames).status, Status::Skip);
    }
}
