//! A synthetic rig for the sync tests: a GS camera on its own drifting clock, its strobe edges on
//! the event clock, and faults injected at known frames so tests can check every count exactly.
//!
//! Each exposure really starts at a continuous time: the camera's nominal frame grid plus up to
//! ±0.5 µs of timing jitter. Both clocks then quantize it to whole µs on their own (the camera
//! reports round(device time), the event camera sees round(offset + (1 + drift)·device time)), as
//! real hardware does. The jitter matters: without it, an integer frame period and a drift near
//! zero give both clocks the same rounding on every frame, and no fit on integer timestamps can
//! see a drift below about 1 µs over the recording's span.
//!
//! Faults go on distinct frames at least three apart and never on the first or last two frames,
//! so each one has clean neighbours and its effect can be predicted alone.
use crate::events::TriggerEvent;
use crate::rng::SplitMix64;

use super::frames::FrameStamp;

/// The camera and the clocks.
#[derive(Clone, Copy, Debug)]
pub(crate) struct RigSpec {
    pub fps: f64,
    pub exposure_us: i64,
    pub frames: usize,
    /// `event = offset + (1 + drift)·device`.
    pub offset_us: f64,
    pub drift_ppm: f64,
    /// Device time of the first exposure.
    pub device0_us: i64,
    pub first_id: u64,
    pub channel: u8,
}

impl RigSpec {
    pub fn new(fps: f64, exposure_us: i64, offset_us: f64, drift_ppm: f64) -> Self {
        Self {
            fps,
            exposure_us,
            frames: 1000,
            offset_us,
            drift_ppm,
            device0_us: 5_123_457,
            first_id: 4_242,
            channel: 0,
        }
    }
}

/// How many of each fault to inject.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct FaultSpec {
    pub lost_starts: usize,
    pub lost_ends: usize,
    pub lost_windows: usize,
    pub exact_duplicates: usize,
    pub bounce_starts: usize,
    pub bounce_ends: usize,
    pub dropped_frames: usize,
    pub jittered_starts: usize,
    pub jittered_ends: usize,
    pub glitches: usize,
    pub seed: u64,
}

impl FaultSpec {
    /// A few of everything.
    pub fn some(seed: u64) -> Self {
        Self {
            lost_starts: 5,
            lost_ends: 6,
            lost_windows: 3,
            exact_duplicates: 4,
            bounce_starts: 5,
            bounce_ends: 4,
            dropped_frames: 7,
            jittered_starts: 3,
            jittered_ends: 2,
            glitches: 2,
            seed,
        }
    }
}

/// What was done to one frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Fault {
    LostStart,
    LostEnd,
    LostWindow,
    ExactDuplicate,
    BounceStart,
    BounceEnd,
    Dropped,
    /// Start edge moved by this many µs.
    JitterStart(i64),
    /// End edge moved by this many µs.
    JitterEnd(i64),
    /// A short extra pulse after this frame's exposure.
    Glitch,
}

/// One exposure as it really happened.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Truth {
    pub id: u64,
    pub device_t: i64,
    pub start: i64,
    pub end: i64,
    pub fault: Option<Fault>,
}

pub(crate) struct Synthetic {
    pub triggers: Vec<TriggerEvent>,
    pub frames: Vec<FrameStamp>,
    pub truth: Vec<Truth>,
}

/// Uniform in `lo..=hi`.
fn range(rng: &mut SplitMix64, lo: i64, hi: i64) -> i64 {
    lo + rng.below((hi - lo + 1) as u64) as i64
}

pub(crate) fn generate(rig: &RigSpec, faults: &FaultSpec) -> Synthetic {
    let mut rng = SplitMix64::new(faults.seed);
    let mut timing = SplitMix64::new(faults.seed ^ 0x5EED_F00D_71A1);
    let drift = rig.drift_ppm * 1e-6;
    let to_event = |device: f64| (rig.offset_us + (1.0 + drift) * device).round() as i64;
    let mut truth: Vec<Truth> = (0..rig.frames)
        .map(|k| {
            let exposed =
                rig.device0_us as f64 + k as f64 * 1e6 / rig.fps + timing.next_f64() - 0.5;
            Truth {
                id: rig.first_id + k as u64,
                device_t: exposed.round() as i64,
                start: to_event(exposed),
                end: to_event(exposed + rig.exposure_us as f64),
                fault: None,
            }
        })
        .collect();

    let plan = [
        (faults.lost_starts, Fault::LostStart),
        (faults.lost_ends, Fault::LostEnd),
        (faults.lost_windows, Fault::LostWindow),
        (faults.exact_duplicates, Fault::ExactDuplicate),
        (faults.bounce_starts, Fault::BounceStart),
        (faults.bounce_ends, Fault::BounceEnd),
        (faults.dropped_frames, Fault::Dropped),
        (faults.jittered_starts, Fault::JitterStart(0)),
        (faults.jittered_ends, Fault::JitterEnd(0)),
        (faults.glitches, Fault::Glitch),
    ];
    let mut slots: Vec<usize> = (2..rig.frames - 2).step_by(3).collect();
    rng.shuffle(&mut slots);
    let mut slots = slots.into_iter();
    let exposure = rig.exposure_us;
    let jitter_max = (exposure / 3).clamp(21, 60);
    for (count, fault) in plan {
        for _ in 0..count {
            let k = slots
                .next()
                .expect("too many faults for the number of frames");
            let sign = if rng.next_u64().is_multiple_of(2) {
                1
            } else {
                -1
            };
            truth[k].fault = Some(match fault {
                Fault::JitterStart(_) => Fault::JitterStart(sign * range(&mut rng, 20, jitter_max)),
                Fault::JitterEnd(_) => Fault::JitterEnd(sign * range(&mut rng, 20, jitter_max)),
                f => f,
            });
        }
    }

    // (time, order) keys keep an exact duplicate right after its original after sorting.
    let mut edges: Vec<(i64, usize, TriggerEvent)> = Vec::new();
    let mut push = |t: i64, rising: bool, channel: u8| {
        let order = edges.len();
        edges.push((t, order, TriggerEvent { t, channel, rising }));
    };
    let ch = rig.channel;
    for (k, tr) in truth.iter().enumerate() {
        let next_start = truth.get(k + 1).map_or(tr.end + 10_000, |n| n.start);
        let off = next_start - tr.end;
        let (mut s, mut e) = (Some(tr.start), Some(tr.end));
        match tr.fault {
            Some(Fault::LostStart) => s = None,
            Some(Fault::LostEnd) => e = None,
            Some(Fault::LostWindow) => (s, e) = (None, None),
            Some(Fault::JitterStart(j)) => s = Some(tr.start + j),
            Some(Fault::JitterEnd(j)) => e = Some(tr.end + j),
            _ => {}
        }
        if let Some(s) = s {
            push(s, true, ch);
            match tr.fault {
                Some(Fault::ExactDuplicate) if k % 2 == 0 => push(s, true, ch),
                Some(Fault::BounceStart) => {
                    push(s + range(&mut rng, 1, exposure / 2 - 1), true, ch)
                }
                _ => {}
            }
        }
        if let Some(e) = e {
            push(e, false, ch);
            match tr.fault {
                Some(Fault::ExactDuplicate) if k % 2 == 1 => push(e, false, ch),
                Some(Fault::BounceEnd) => {
                    push(e + range(&mut rng, 1, exposure.min(off) / 2 - 1), false, ch);
                }
                Some(Fault::Glitch) => {
                    push(e + off / 2, true, ch);
                    push(e + off / 2 + 3, false, ch);
                }
                _ => {}
            }
        }
    }
    // Another trigger input busy at the same time: sync must ignore it.
    let (t_lo, t_hi) = (truth[0].start - 5_000, truth[rig.frames - 1].end + 5_000);
    for t in (t_lo..t_hi).step_by(1_777) {
        push(t, true, ch + 1);
        push(t + 300, false, ch + 1);
    }
    edges.sort_by_key(|&(t, order, _)| (t, order));

    let frames = truth
        .iter()
        .filter(|t| t.fault != Some(Fault::Dropped))
        .map(|t| FrameStamp {
            id: t.id,
            device_t: t.device_t,
        })
        .collect();
    Synthetic {
        triggers: edges.into_iter().map(|(_, _, e)| e).collect(),
        frames,
        truth,
    }
}
