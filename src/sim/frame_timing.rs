//! The RS frame camera's timing as a user gives it (readout, exposure, frame rate, ground-truth
//! times), checked against what a camera could make before anything is simulated, and the RS
//! frame times that follow from a frame rate.
//!
//! The simulators accept some timings no camera makes (a readout of 0, or longer than the frame
//! interval, where one frame would start before the last is read out), and a t_ref seconds away
//! from its frame is valid but simulates seconds of events for nothing; a front end checks
//! with [`check_frame_timing`] first, and names its own flag from [`FrameTimingError::field`].
use super::interpolate::RsFrames;
use super::pipeline::RefPoint;

/// A frame timing no camera makes: the field, its value and why.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{field} = {value}: {reason}")]
pub struct FrameTimingError {
    /// `readout_us`, `exposure_us`, `frame_rate_hz` or `t_ref`.
    pub field: &'static str,
    pub value: String,
    pub reason: String,
}

fn refuse(
    field: &'static str,
    value: impl ToString,
    reason: impl Into<String>,
) -> FrameTimingError {
    FrameTimingError {
        field,
        value: value.to_string(),
        reason: reason.into(),
    }
}

/// Checks a rolling shutter's timing: a positive readout shorter than the frame interval, a
/// non-negative exposure, a positive frame rate, and ground-truth offsets inside the readout.
pub fn check_frame_timing(
    readout_us: i64,
    exposure_us: i64,
    frame_rate_hz: f64,
    t_refs: &[RefPoint],
) -> Result<(), FrameTimingError> {
    if readout_us <= 0 {
        return Err(refuse(
            "readout_us",
            readout_us,
            "must be positive (a rolling shutter reads its rows over time; use a GS camera for 0)",
        ));
    }
    if exposure_us < 0 {
        return Err(refuse("exposure_us", exposure_us, "must be ≥ 0"));
    }
    let interval_us = frame_interval_us(frame_rate_hz)?;
    if readout_us as f64 >= interval_us {
        return Err(refuse(
            "readout_us",
            readout_us,
            format!(
                "not shorter than the frame interval {interval_us:.0} µs at {frame_rate_hz} frames/s (the next frame would start before this one is read out)"
            ),
        ));
    }
    for t in t_refs {
        if let RefPoint::Offset(d) = *t {
            if d < 0 || d > readout_us {
                return Err(refuse(
                    "t_ref",
                    d,
                    format!("µs after row 0 must lie within the readout 0 ..= {readout_us} µs"),
                ));
            }
        }
    }
    Ok(())
}

/// `1e6 / frame_rate_hz`, for a positive, finite rate.
fn frame_interval_us(frame_rate_hz: f64) -> Result<f64, FrameTimingError> {
    if !(frame_rate_hz.is_finite() && frame_rate_hz > 0.0) {
        return Err(refuse("frame_rate_hz", frame_rate_hz, "must be positive"));
    }
    Ok(1e6 / frame_rate_hz)
}

/// The frame period at `frame_rate_hz`, rounded to whole µs (the event clock's resolution).
pub fn frame_period_us(frame_rate_hz: f64) -> Result<i64, FrameTimingError> {
    Ok(frame_interval_us(frame_rate_hz)?.round() as i64)
}

/// RS frames at `frame_rate_hz` from GS frames: every period that fits the GS frames, or
/// `first`'s count of frames starting at its time (row 0's mid-exposure, µs).
pub fn periodic_rs_frames(
    frame_rate_hz: f64,
    first: Option<(i64, usize)>,
) -> Result<RsFrames, FrameTimingError> {
    let period_us = frame_period_us(frame_rate_hz)?;
    Ok(match first {
        None => RsFrames::Every { period_us },
        Some((t0, n)) => RsFrames::At((0..n as i64).map(|k| t0 + k * period_us).collect()),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timings_no_camera_makes_are_refused_naming_the_field() {
        let ok = |readout, exposure, fps, t_refs: &[RefPoint]| {
            check_frame_timing(readout, exposure, fps, t_refs)
        };
        assert_eq!(ok(20_000, 8_000, 30.0, &[RefPoint::Middle]), Ok(()));
        assert_eq!(ok(0, 0, 30.0, &[]).unwrap_err().field, "readout_us");
        assert_eq!(ok(1, -1, 30.0, &[]).unwrap_err().field, "exposure_us");
        let e = ok(1, 0, 0.0, &[]).unwrap_err();
        assert_eq!((e.field, e.value.as_str()), ("frame_rate_hz", "0"));
        assert!(ok(1, 0, f64::NAN, &[]).is_err());
        // 25 frames/s: 40 ms between frames, so a 40 ms readout overlaps the next frame.
        let e = ok(40_000, 0, 25.0, &[]).unwrap_err();
        assert_eq!(e.field, "readout_us");
        assert!(e.reason.contains("frame interval 40000 µs"), "{e}");
        assert_eq!(ok(39_999, 0, 25.0, &[]), Ok(()));
        let e = ok(20_000, 0, 30.0, &[RefPoint::Offset(27_000_000)]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "t_ref = 27000000: µs after row 0 must lie within the readout 0 ..= 20000 µs"
        );
        assert!(ok(20_000, 0, 30.0, &[RefPoint::Offset(-1)]).is_err());
        assert_eq!(ok(20_000, 0, 30.0, &[RefPoint::Offset(20_000)]), Ok(()));
    }

    #[test]
    fn periodic_frames_follow_the_rounded_period() {
        assert_eq!(frame_period_us(30.0), Ok(33_333));
        assert_eq!(
            periodic_rs_frames(30.0, None).unwrap(),
            RsFrames::Every { period_us: 33_333 }
        );
        assert_eq!(
            periodic_rs_frames(40.0, Some((1_000, 3))).unwrap(),
            RsFrames::At(vec![1_000, 26_000, 51_000])
        );
        assert_eq!(
            periodic_rs_frames(-1.0, None).unwrap_err().field,
            "frame_rate_hz"
        );
    }
}
