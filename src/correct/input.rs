//! What a correction takes: the RS image, its timing, the events, the reference time and the
//! event sensor's photometric model.
use evshutter_rig::events::EventSlice;
use evshutter_rig::sequence::Manifest;
use rayon::prelude::*;

use super::CorrectError;
use crate::correct::alignment::EventToFrame;
use crate::correct::fnf::FnfFrame;
use crate::image::{FloatImage, Transfer};
use crate::timing::RowTiming;

/// The event sensor's contrast thresholds in log-intensity units: an ON event means
/// `log(I + ε)` rose by `pos`, an OFF event that it fell by `neg`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contrast {
    pub pos: f32,
    pub neg: f32,
}

impl Contrast {
    pub fn symmetric(c: f32) -> Self {
        Self { pos: c, neg: c }
    }

    pub fn check(&self) -> Result<(), CorrectError> {
        for (name, value) in [("contrast_pos", self.pos), ("contrast_neg", self.neg)] {
            if !(value > 0.0 && value.is_finite()) {
                return Err(CorrectError::BadContrast { name, value });
            }
        }
        Ok(())
    }

    /// The log-intensity step of an event with the sensor's polarity `on`.
    #[inline(always)]
    pub fn step(&self, on: bool) -> f32 {
        if on {
            self.pos
        } else {
            -self.neg
        }
    }
}

/// The event model a simulated sequence records in its manifest's `[simulation]` table
/// (docs/format.md §9): thresholds and the ε of `log(I + ε)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EventModel {
    pub contrast: Contrast,
    pub log_eps: f32,
    /// The simulation had neither shot nor leak noise (`shot_noise_hz = leak_hz = 0`): every
    /// event is signal, so denoising could only remove some ([`super::Denoise::for_stream`]).
    pub noise_free: bool,
}

impl EventModel {
    /// Reads `contrast_pos`, `contrast_neg` and `log_eps`; a missing key is an error naming it
    /// (estimate the contrast from the data instead: [`super::estimate_contrast`]).
    pub fn from_simulation(table: &toml::Table) -> Result<Self, CorrectError> {
        let get = |key: &str| -> Result<f32, CorrectError> {
            let full = format!("simulation.{key}");
            let v = table.get(key).ok_or(CorrectError::MissingMetadata {
                key: full.clone(),
                hint: "the manifest does not record the event model; give it on the command line or estimate the contrast from the data",
            })?;
            v.as_float()
                .or_else(|| v.as_integer().map(|i| i as f64))
                .map(|f| f as f32)
                .ok_or_else(|| CorrectError::BadMetadata {
                    key: full,
                    value: v.to_string(),
                    why: "not a number".into(),
                })
        };
        let model = Self {
            contrast: Contrast {
                pos: get("contrast_pos")?,
                neg: get("contrast_neg")?,
            },
            log_eps: get("log_eps")?,
            noise_free: ["shot_noise_hz", "leak_hz"].iter().all(|k| {
                table
                    .get(*k)
                    .and_then(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64)))
                    == Some(0.0)
            }),
        };
        model.contrast.check()?;
        if !(model.log_eps >= 0.0 && model.log_eps.is_finite()) {
            return Err(CorrectError::BadLogEps(model.log_eps));
        }
        Ok(model)
    }
}

/// How the frame camera's stored values relate to irradiance, from the manifest. Absent is an
/// error: correcting gamma-encoded values as if linear is wrong by a gamma everywhere.
pub fn frame_transfer(manifest: &Manifest) -> Result<Transfer, CorrectError> {
    let value = manifest
        .frame_sensor
        .as_ref()
        .and_then(|f| f.transfer.clone())
        .ok_or(CorrectError::MissingMetadata {
            key: "frame_sensor.transfer".into(),
            hint: "unknown transfer: say whether the frames are \"linear\" or \"srgb\"",
        })?;
    value.parse().map_err(|why| CorrectError::BadMetadata {
        key: "frame_sensor.transfer".into(),
        value,
        why,
    })
}

/// One RS image and everything needed to correct it to the GS image at `t_ref_us`.
#[derive(Clone, Copy, Debug)]
pub struct CorrectionInput<'a> {
    /// The RS image in linear light (decode files with their [`Transfer`] first).
    pub rs: &'a FloatImage,
    pub timing: RowTiming,
    /// Events on the event clock (absolute µs), sorted; at least those of the frame's span.
    pub events: EventSlice<'a>,
    pub t_ref_us: i64,
    pub contrast: Contrast,
    /// ε in `log(I + ε)`: the same ε as the event simulator's `log_eps` (or the sensor's dark
    /// level in the frame's linear units), so image and events agree on the log scale.
    pub log_eps: f32,
    pub alignment: &'a EventToFrame,
}

impl<'a> CorrectionInput<'a> {
    /// Checks everything but the events and the pixel values: sizes, thresholds, ε.
    fn check_shape(&self) -> Result<(), CorrectError> {
        let (w, h, _) = self.rs.dims();
        let (fw, fh) = self.alignment.frame_size();
        if (fw, fh) != (w, h) {
            return Err(CorrectError::SizeMismatch {
                what: "the event-to-frame alignment",
                image_width: w,
                image_height: h,
                width: fw,
                height: fh,
            });
        }
        if self.timing.height as usize != h {
            return Err(CorrectError::SizeMismatch {
                what: "the row timing",
                image_width: w,
                image_height: h,
                width: w,
                height: self.timing.height as usize,
            });
        }
        self.contrast.check()?;
        if !(self.log_eps >= 0.0 && self.log_eps.is_finite()) {
            return Err(CorrectError::BadLogEps(self.log_eps));
        }
        Ok(())
    }

    /// Checks everything but the events (enough for `none`).
    pub fn check_image(&self) -> Result<(), CorrectError> {
        self.check_shape()?;
        if !all_finite(self.rs.data()) {
            return Err(self.non_finite());
        }
        Ok(())
    }

    fn non_finite(&self) -> CorrectError {
        let (x, y, c, value) = self.rs.first_non_finite().expect("a non-finite sample");
        CorrectError::NonFinite { x, y, c, value }
    }

    /// [`Self::check_image`] and a copy of the RS image (every method's output starts as one).
    /// Both are memory-bound passes, run by all threads: rayon's indexed collect writes the
    /// copy into uninitialised memory (no zeroing pass).
    pub fn checked_copy(&self) -> Result<FloatImage, CorrectError> {
        self.check_shape()?;
        let src = self.rs.data();
        let (data, ok) = rayon::join(
            || src.par_iter().copied().collect::<Vec<f32>>(),
            || src.par_chunks(1 << 15).all(all_finite),
        );
        if !ok {
            return Err(self.non_finite());
        }
        let (w, h, ch) = self.rs.dims();
        Ok(FloatImage::from_vec(w, h, ch, data).expect("same size as the input"))
    }

    /// Checks the sizes, thresholds and events (not the pixel values: see
    /// [`Self::checked_copy`]) and returns the validated frame.
    pub fn frame(&self) -> Result<FnfFrame<'a>, CorrectError> {
        self.check_shape()?;
        Ok(FnfFrame::new(
            self.events,
            &self.timing,
            self.alignment,
            self.t_ref_us,
        )?)
    }
}

/// No NaN or infinity, in a loop without early exit per sample so it vectorises; the position
/// is searched only when there is one.
fn all_finite(data: &[f32]) -> bool {
    data.iter().fold(true, |ok, v| {
        ok & (v.to_bits() & 0x7f80_0000 != 0x7f80_0000)
    })
}
