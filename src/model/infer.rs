//! Correcting one frame with the network: the RS image and the event tensor in, the GS image at
//! t_ref out (linear light, like every method), with the decision counted in
//! [`NetStats`].
//!
//! Do no harm: with no FnF events in the frame there is no evidence of any change, and the
//! network is not run (the RS image is returned, counted as a fallback).
use std::sync::{Arc, OnceLock};

use candle_core::{Device, Tensor};
use serde::Serialize;

use super::input::{event_tensor, srgb_planes, Encoding};
use super::weights::{load_bytes, LoadedNet};
use super::ModelError;
use crate::correct::{Correction, CorrectionInput, CorrectionStats, Method};
use crate::image::{srgb_to_linear, FloatImage};

/// The shipped weights (FnF encoding), compiled into the binary so `--method net` works on a
/// fresh clone with no download.
pub const BUILTIN_WEIGHTS: &[u8] = include_bytes!("shipped/fnf.safetensors");

/// What the network did with a frame.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct NetStats {
    /// `"ran"`, or why it did not (`"no FnF events"`).
    pub decision: &'static str,
    /// Events in the network's input tensor.
    pub events: usize,
    /// What the event tensor was divided by (its nonzero entries' RMS).
    pub event_scale: f32,
}

/// A loaded network, ready to correct frames (shareable between threads).
pub struct NetCorrector {
    loaded: LoadedNet,
}

impl NetCorrector {
    pub fn new(loaded: LoadedNet) -> Self {
        Self { loaded }
    }

    /// The built-in weights, loaded once per process.
    pub fn builtin() -> Result<Arc<NetCorrector>, ModelError> {
        static CELL: OnceLock<Result<Arc<NetCorrector>, String>> = OnceLock::new();
        CELL.get_or_init(|| {
            load_bytes(BUILTIN_WEIGHTS, "built-in weights")
                .map(|l| Arc::new(NetCorrector::new(l)))
                .map_err(|e| e.to_string())
        })
        .clone()
        .map_err(|why| ModelError::Weights {
            file: "built-in weights".into(),
            why,
        })
    }

    pub fn loaded(&self) -> &LoadedNet {
        &self.loaded
    }

    pub fn encoding(&self) -> Encoding {
        self.loaded.net.encoding()
    }

    /// Corrects `input.rs` to the GS image at `input.t_ref_us`.
    pub fn correct(&self, input: &CorrectionInput<'_>) -> Result<Correction, ModelError> {
        let image = input.checked_copy()?;
        let ev = event_tensor(input, self.encoding())?;
        let mut stats = CorrectionStats {
            method: Some(Method::Net),
            t_ref_us: input.t_ref_us,
            events_fnf: if self.encoding() == Encoding::Fnf {
                ev.events
            } else {
                0
            },
            events_flipped: ev.flipped,
            ..Default::default()
        };
        if ev.events == 0 {
            stats.net = Some(NetStats {
                decision: "no FnF events",
                events: 0,
                event_scale: ev.scale,
            });
            return Ok(Correction { image, stats });
        }
        let (w, h, channels) = image.dims();
        let dev = Device::Cpu;
        let rs = Tensor::from_vec(srgb_planes(&image), (1, 3, h, w), &dev)?;
        let events = Tensor::from_vec(ev.planes.data, (1, ev.planes.planes, h, w), &dev)?;
        let out = self.loaded.net.forward(&rs, &events)?.image;
        let planes = out.flatten_all()?.to_vec1::<f32>()?;
        let n = w * h;
        let mut changed = 0usize;
        let rgb = FloatImage::from_fn(w, h, 3, |x, y, px| {
            for (c, v) in px.iter_mut().enumerate() {
                *v = srgb_to_linear(planes[c * n + y * w + x].clamp(0.0, 1.0));
            }
        })
        .map_err(|e| ModelError::Input(e.to_string()))?;
        let result = if channels == 3 { rgb } else { rgb.luminance() };
        for (a, b) in result
            .data()
            .chunks(channels)
            .zip(image.data().chunks(channels))
        {
            if a != b {
                changed += 1;
            }
        }
        stats.pixels_changed = changed;
        stats.net = Some(NetStats {
            decision: "ran",
            events: ev.events,
            event_scale: ev.scale,
        });
        Ok(Correction {
            image: result,
            stats,
        })
    }
}
