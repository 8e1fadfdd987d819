//! The frame camera's own clock and its exposure strobe, as a wired beamsplitter rig records
//! them: the GS camera stamps each frame on its clock, and its exposure-active output, wired to
//! the event camera's trigger-in, leaves a rising edge at exposure start and a falling edge at
//! exposure end on the event clock.
//!
//! A simulated sequence with a strobe is what `evshutter calibrate` needs to check its time
//! calibration against a known truth: `frames.csv` device stamps are on the frame clock, the
//! edges in `triggers.csv` on the event clock, and the two differ by a known offset and drift.
use evshutter_rig::events::TriggerEvent;
use evshutter_rig::sync::{ExposureWindow, WindowOrigin};

/// A [`FrameStrobe`] value no wired rig could have: which field, its value and why.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("strobe {field} = {value}: {reason}")]
pub struct StrobeError {
    pub field: &'static str,
    pub value: String,
    pub reason: &'static str,
}

/// The frame camera's clock and strobe wiring.
///
/// Clock relation (the form `calibration.toml` `[time]` reports):
/// `event time = frame time + offset_us + drift_ppm·1e-6·frame time`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameStrobe {
    /// Trigger-in channel the strobe is wired to (0..=15).
    pub channel: u8,
    /// Exposure of each frame as the strobe shows it, µs (the first row's start to the last
    /// row's end for a rolling shutter).
    pub exposure_us: i64,
    /// Event-clock time at frame-clock 0, µs (fractions allowed: the clocks are independent).
    pub offset_us: f64,
    /// Rate error of the frame clock against the event clock, ppm.
    pub drift_ppm: f64,
}

impl FrameStrobe {
    /// Checks the values; the error names the field and its value.
    pub fn validate(&self) -> Result<(), StrobeError> {
        let err = |field, value: String, reason| {
            Err(StrobeError {
                field,
                value,
                reason,
            })
        };
        if self.channel > 15 {
            return err(
                "channel",
                self.channel.to_string(),
                "trigger channels are 0..=15",
            );
        }
        if self.exposure_us <= 0 {
            return err(
                "exposure_us",
                self.exposure_us.to_string(),
                "must be positive (two edges per frame)",
            );
        }
        if !self.offset_us.is_finite() {
            return err("offset_us", self.offset_us.to_string(), "must be finite");
        }
        if !(self.drift_ppm.is_finite() && self.drift_ppm.abs() < 1e5) {
            return err(
                "drift_ppm",
                self.drift_ppm.to_string(),
                "must be finite and within ±1e5",
            );
        }
        Ok(())
    }

    /// The exposure window on the event clock of a frame whose first row's mid-exposure is
    /// `first_row_mid_us` (row windows as [`RowTiming`](crate::timing::RowTiming):
    /// `[mid − ⌊exp/2⌋, +exp)`).
    pub fn window(&self, first_row_mid_us: i64, readout_us: i64) -> ExposureWindow {
        let start = first_row_mid_us - self.exposure_us / 2;
        ExposureWindow {
            start,
            end: start + readout_us + self.exposure_us,
            // What a synced recording stores: the window the edges measured.
            origin: WindowOrigin::Measured,
        }
    }

    /// The window's two edges (rising at start, falling at end; active high).
    pub fn edges(&self, window: &ExposureWindow) -> [TriggerEvent; 2] {
        [
            TriggerEvent {
                t: window.start,
                channel: self.channel,
                rising: true,
            },
            TriggerEvent {
                t: window.end,
                channel: self.channel,
                rising: false,
            },
        ]
    }

    /// The frame clock's reading, ns, at event-clock time `event_us` (the inverse of the clock
    /// relation; nanoseconds keep the fraction a camera's timestamp would carry).
    pub fn frame_clock_ns(&self, event_us: i64) -> i64 {
        let f_us = (event_us as f64 - self.offset_us) / (1.0 + self.drift_ppm * 1e-6);
        (f_us * 1000.0).round() as i64
    }

    /// The true offset (event − frame time, µs) at frame-clock time `frame_us`: what a
    /// calibration reporting the offset at reference `frame_us` should find.
    pub fn offset_at_us(&self, frame_us: f64) -> f64 {
        self.offset_us + self.drift_ppm * 1e-6 * frame_us
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clock_round_trips_and_edges_bracket_the_exposure() {
        let s = FrameStrobe {
            channel: 2,
            exposure_us: 2001,
            offset_us: 1234.37,
            drift_ppm: 25.0,
        };
        s.validate().unwrap();
        let w = s.window(100_000, 0);
        assert_eq!((w.start, w.end), (99_000, 101_001));
        let e = s.edges(&w);
        assert!(e[0].rising && !e[1].rising && e[0].channel == 2);
        let f_ns = s.frame_clock_ns(w.start);
        let f_us = f_ns as f64 / 1000.0;
        // event = frame + offset + drift·frame.
        let back = f_us + s.offset_at_us(f_us);
        assert!((back - w.start as f64).abs() < 1e-3, "{back}");
        let e = FrameStrobe { channel: 16, ..s }.validate().unwrap_err();
        assert_eq!(
            e.to_string(),
            "strobe channel = 16: trigger channels are 0..=15"
        );
        assert!(FrameStrobe {
            exposure_us: 0,
            ..s
        }
        .validate()
        .is_err());
    }
}
