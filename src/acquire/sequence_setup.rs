//! What a sequence says about correcting its frames — shared by `evshutter correct` and
//! `evshutter preview`, so the live preview corrects a frame exactly as the offline command
//! does: the row timing from a frame's exposure window, the event → frame alignment, and the
//! event model (contrast thresholds, log ε).
use std::path::Path;

use evshutter_rig::sequence::Manifest;
use evshutter_rig::sync::ExposureWindow;

use crate::acquire::calibrate::{CalibrationFile, CalibrationFileError, CALIBRATION_FILE};
use crate::correct::alignment::{AlignmentError, EventToFrame};
use crate::correct::{Contrast, EventModel};
use crate::timing::{RowTiming, TimingError};

/// Why a frame's timing, the alignment or the event model cannot be had from a sequence.
#[derive(Debug, thiserror::Error)]
pub enum SetupError {
    /// A row timing that cannot be (the error names the value).
    #[error(transparent)]
    Timing(#[from] TimingError),
    /// A strobe window too short to span the readout.
    #[error(
        "exposure window [{start}, {end}) µs is {} µs long, shorter than the readout ({readout_us} µs): a strobe window spans the readout",
        end - start
    )]
    ShortWindow {
        start: i64,
        end: i64,
        readout_us: i64,
    },
    /// The sequence's calibration file cannot be used (the error names it).
    #[error(transparent)]
    Calibration(#[from] CalibrationFileError),
    /// A calibration built in memory whose homography is not 3×3.
    #[error("event_to_frame.homography has {numbers} numbers, expected 9")]
    Homography { numbers: usize },
    /// The sensors cannot be aligned as the manifest or calibration says.
    #[error(transparent)]
    Alignment(#[from] AlignmentError),
    /// Neither the caller nor the manifest gives the contrast threshold.
    #[error(
        "the contrast threshold is unknown: the sequence has no [simulation] contrast_pos/contrast_neg; give --contrast C"
    )]
    UnknownContrast,
}

/// What a frame's exposure window spans.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WindowMeaning {
    /// Row 0's own exposure (`frames.csv` without a strobe; `docs/format.md`): row 0's
    /// mid-exposure is the window's middle, the exposure its length.
    RowZero,
    /// The camera's exposure-active strobe (a sequence with `[rig] strobe_channel`, and the
    /// live preview's windows): row 0's exposure start to the last row's end, so `readout +
    /// exposure` long. A zero-length window is an instantaneous (sharp) frame at row 0.
    StrobeSpan,
}

impl WindowMeaning {
    /// How a sequence's `frames.csv` windows are to be read.
    pub fn of_sequence(m: &Manifest) -> Self {
        if m.rig.strobe_channel.is_some() {
            WindowMeaning::StrobeSpan
        } else {
            WindowMeaning::RowZero
        }
    }
}

/// The row timing of a frame of `height` rows with `readout_us` from its exposure window on
/// the event clock, read as `meaning` says. A strobe window shorter than the readout (but not
/// empty) cannot be one and is an error naming both lengths, not a guess.
pub fn frame_timing(
    window: &ExposureWindow,
    height: u32,
    readout_us: i64,
    meaning: WindowMeaning,
) -> Result<RowTiming, SetupError> {
    let len = window.len_us();
    let timing = match meaning {
        WindowMeaning::RowZero => RowTiming::new(height, window.mid_t(), readout_us, len)?,
        WindowMeaning::StrobeSpan if len == 0 => {
            RowTiming::new(height, window.start, readout_us, 0)?
        }
        WindowMeaning::StrobeSpan if len >= readout_us => {
            let exposure = len - readout_us;
            RowTiming::new(height, window.start + exposure / 2, readout_us, exposure)?
        }
        WindowMeaning::StrobeSpan => {
            return Err(SetupError::ShortWindow {
                start: window.start,
                end: window.end,
                readout_us,
            })
        }
    };
    Ok(timing)
}

/// The event→frame mapping of a sequence: its calibration file, else `[simulation]
/// event_to_frame`, else the identity.
pub fn sequence_alignment(
    dir: &Path,
    m: &Manifest,
    w: usize,
    h: usize,
) -> Result<EventToFrame, SetupError> {
    let cal = dir.join(CALIBRATION_FILE);
    let file = if cal.exists() {
        Some(CalibrationFile::load(&cal)?)
    } else {
        None
    };
    alignment(file.as_ref(), m, w, h)
}

/// The event→frame mapping from a calibration (if it has one), else the manifest's
/// `[simulation] event_to_frame`, else the identity.
pub fn alignment(
    calibration: Option<&CalibrationFile>,
    m: &Manifest,
    w: usize,
    h: usize,
) -> Result<EventToFrame, SetupError> {
    let g = m.event_sensor.geometry();
    if let Some(e) = calibration.and_then(|c| c.event_to_frame.as_ref()) {
        if e.homography.len() != 9 {
            return Err(SetupError::Homography {
                numbers: e.homography.len(),
            });
        }
        return Ok(EventToFrame::homography(g, w, h, e.to_homography())?);
    }
    Ok(EventToFrame::from_table(&m.simulation, g, w, h)?)
}

/// Contrast thresholds and log ε: `contrast` if given, else the manifest's `[simulation]`.
pub fn event_model(
    contrast: Option<f32>,
    log_eps: Option<f32>,
    m: Option<&Manifest>,
) -> Result<(Contrast, f32), SetupError> {
    let sim = m.and_then(|m| EventModel::from_simulation(&m.simulation).ok());
    let c = match (contrast, sim) {
        (Some(c), _) => Contrast::symmetric(c),
        (None, Some(s)) => s.contrast,
        (None, None) => return Err(SetupError::UnknownContrast),
    };
    Ok((c, log_eps.or(sim.map(|s| s.log_eps)).unwrap_or(1e-3)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use evshutter_rig::sync::WindowOrigin;

    fn w(start: i64, end: i64) -> ExposureWindow {
        ExposureWindow {
            start,
            end,
            origin: WindowOrigin::Measured,
        }
    }

    use WindowMeaning::{RowZero, StrobeSpan};

    #[test]
    fn sharp_window_is_row_zero_either_way() {
        for meaning in [RowZero, StrobeSpan] {
            let t = frame_timing(&w(1000, 1000), 100, 20_000, meaning).unwrap();
            assert_eq!(
                (t.first_row_mid_us, t.exposure_us),
                (1000, 0),
                "{meaning:?}"
            );
        }
    }

    #[test]
    fn strobe_window_spans_readout_and_exposure() {
        // Rows exposed 5000 µs, readout 20000: the strobe is high 25000 µs from row 0's start.
        let t = frame_timing(&w(10_000, 35_000), 100, 20_000, StrobeSpan).unwrap();
        assert_eq!((t.first_row_mid_us, t.exposure_us), (12_500, 5_000));
        assert_eq!(t.last_row_mid_us(), 32_500);
        // A global shutter: the window is the exposure.
        let g = frame_timing(&w(10_000, 15_000), 100, 0, StrobeSpan).unwrap();
        assert_eq!((g.first_row_mid_us, g.exposure_us), (12_500, 5_000));
        // Too short to span the readout: an error, not a guess.
        let e = frame_timing(&w(10_000, 15_000), 100, 20_000, StrobeSpan).unwrap_err();
        assert!(e.to_string().contains("shorter than the readout"), "{e}");
    }

    #[test]
    fn a_row_zero_window_longer_than_the_readout_stays_row_zeros() {
        // 30 ms exposure, 20 ms readout, no strobe: row 0's window, whatever its length.
        let t = frame_timing(&w(10_000, 40_000), 100, 20_000, RowZero).unwrap();
        assert_eq!((t.first_row_mid_us, t.exposure_us), (25_000, 30_000));
    }

    #[test]
    fn a_broken_calibration_file_is_named_with_its_key_and_value() {
        use evshutter_rig::sequence::EventSensor;
        use evshutter_rig::Geometry;
        let dir = tempfile::tempdir().unwrap();
        let cal = dir.path().join(CALIBRATION_FILE);
        std::fs::create_dir_all(cal.parent().unwrap()).unwrap();
        std::fs::write(&cal, "format = \"evshutter-calibration\"\nversion = 7\n").unwrap();
        let m = Manifest::new(EventSensor::new(Geometry::new(64, 48)), None);
        let e = sequence_alignment(dir.path(), &m, 64, 48)
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            format!(
                "{}: version = 7: this reader knows version 1",
                cal.display()
            )
        );
        assert!(matches!(
            event_model(None, None, Some(&m)),
            Err(SetupError::UnknownContrast)
        ));
    }
}
