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
    /// Tiles that went back to the RS image: the network's output there agreed less with
    /// the events than the RS image did (`correct::guard`).
    pub tiles_reverted: usize,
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

    /// Corrects `input.rs` to the GS image at `input.t_ref_us`, every pixel from the network.
    pub fn correct(&self, input: &CorrectionInput<'_>) -> Result<Correction, ModelError> {
        self.correct_tiles(input, None)
    }

    /// As [`Self::correct`], but with `pass_through_tile = Some(t)` every t×t tile without a
    /// single FnF event keeps the RS image exactly: no event there means no brightness change
    /// between t_ref and those rows' times, so the RS pixels already are the GS pixels, and the
    /// network has no evidence to change them (counted as skipped tiles).
    pub fn correct_tiles(
        &self,
        input: &CorrectionInput<'_>,
        pass_through_tile: Option<usize>,
    ) -> Result<Correction, ModelError> {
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
                tiles_reverted: 0,
            });
            return Ok(Correction { image, stats });
        }
        let (w, h, channels) = image.dims();
        let n = w * h;
        // Tiles with an FnF event (before the planes move into the tensor).
        let tiles = pass_through_tile.filter(|t| *t > 0).map(|t| {
            let (tx, ty) = (w.div_ceil(t), h.div_ceil(t));
            let mut active = vec![false; tx * ty];
            for p in 0..ev.planes.planes {
                for (i, v) in ev.planes.data[p * n..(p + 1) * n].iter().enumerate() {
                    if *v != 0.0 {
                        active[(i / w / t) * tx + (i % w) / t] = true;
                    }
                }
            }
            (t, tx, ty, active)
        });
        let dev = Device::Cpu;
        let rs = Tensor::from_vec(srgb_planes(&image), (1, 3, h, w), &dev)?;
        let events = Tensor::from_vec(ev.planes.data, (1, ev.planes.planes, h, w), &dev)?;
        let out = self.loaded.net.forward(&rs, &events)?.image;
        let planes = out.flatten_all()?.to_vec1::<f32>()?;
        let mut changed = 0usize;
        let rgb = FloatImage::from_fn(w, h, 3, |x, y, px| {
            for (c, v) in px.iter_mut().enumerate() {
                *v = srgb_to_linear(planes[c * n + y * w + x].clamp(0.0, 1.0));
            }
        })
        .map_err(|e| ModelError::Input(e.to_string()))?;
        let mut result = if channels == 3 { rgb } else { rgb.luminance() };
        if let Some((t, tx, ty, active)) = tiles {
            for y in 0..h {
                for x in 0..w {
                    if !active[(y / t) * tx + x / t] {
                        result.pixel_mut(x, y).copy_from_slice(image.pixel(x, y));
                    }
                }
            }
            stats.tiles = tx * ty;
            stats.tiles_active = active.iter().filter(|a| **a).count();
            stats.tiles_skipped = stats.tiles - stats.tiles_active;
        }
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
            tiles_reverted: 0,
        });
        Ok(Correction {
            image: result,
            stats,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::correct::alignment::EventToFrame;
    use crate::correct::model::weights::{fresh_seeded, LoadedNet};
    use crate::correct::Contrast;
    use crate::timing::RowTiming;
    use evshutter_rig::events::{EventBuffer, Geometry};

    fn untrained() -> NetCorrector {
        let vm = candle_nn::VarMap::new();
        NetCorrector::new(LoadedNet {
            net: fresh_seeded(Encoding::Fnf, &vm, 3).unwrap(),
            metadata: Default::default(),
            source: "untrained".into(),
        })
    }

    fn input<'a>(
        rs: &'a FloatImage,
        ev: &'a EventBuffer,
        align: &'a EventToFrame,
        h: u32,
    ) -> CorrectionInput<'a> {
        CorrectionInput {
            rs,
            timing: RowTiming::new(h, 1_000, 3_000, 0).unwrap(),
            events: ev.as_slice(),
            t_ref_us: 2_500,
            contrast: Contrast::symmetric(0.2),
            log_eps: 1e-3,
            alignment: align,
        }
    }

    #[test]
    fn bad_input_gives_clear_errors_and_no_evidence_changes_nothing() {
        let net = untrained();
        let rs = FloatImage::filled(20, 18, 3, 0.3).unwrap();
        let align = EventToFrame::identity(Geometry::new(20, 18), 20, 18).unwrap();
        let mut ev = EventBuffer::new();
        ev.push(3, 17, 1_200, true); // row 17 is read at 4 000 µs: before t_ref, outside FnF
        ev.push(4, 0, 3_900, false); // row 0 (1 000 µs): after its time and t_ref, outside too

        // The image does not match the events' mapping.
        let wide = FloatImage::filled(22, 18, 3, 0.3).unwrap();
        let e = net
            .correct(&input(&wide, &ev, &align, 18))
            .unwrap_err()
            .to_string();
        assert!(e.contains("22x18") && e.contains("20x18"), "{e}");
        // No event in the frame's span.
        let mut late = EventBuffer::new();
        late.push(1, 1, 90_000, true);
        let e = net
            .correct(&input(&rs, &late, &align, 18))
            .unwrap_err()
            .to_string();
        assert!(e.contains("no event falls in the frame's time span"), "{e}");
        // Events, but none between its row's time and t_ref: the RS image, counted.
        let c = net.correct(&input(&rs, &ev, &align, 18)).unwrap();
        assert_eq!(c.image, rs);
        assert_eq!(c.stats.net.as_ref().unwrap().decision, "no FnF events");
        assert_eq!(c.stats.pixels_changed, 0);
    }

    #[test]
    fn an_untrained_network_returns_the_rs_image() {
        // The output head starts at zero and the flows at zero: the shortcut alone.
        let net = untrained();
        let rs = FloatImage::from_fn(32, 32, 3, |x, y, px| {
            for (c, v) in px.iter_mut().enumerate() {
                *v = 0.05 + 0.8 * (((x * 7 + y * 3 + c * 5) % 17) as f32 / 17.0);
            }
        })
        .unwrap();
        let align = EventToFrame::identity(Geometry::new(32, 32), 32, 32).unwrap();
        let mut ev = EventBuffer::new();
        for i in 0..200u16 {
            ev.push(i % 32, 20 + i % 12, 2_600 + i as i64 * 3, i % 3 == 0);
        }
        let c = net.correct(&input(&rs, &ev, &align, 32)).unwrap();
        assert_eq!(c.stats.net.as_ref().unwrap().decision, "ran");
        let worst = c
            .image
            .data()
            .iter()
            .zip(rs.data())
            .map(|(a, b)| (a - b).abs())
            .fold(0f32, f32::max);
        assert!(
            worst < 1e-4,
            "untrained output differs from the RS image by {worst}"
        );
    }
}

/// What the shipped weights score on the procedural validation scenes 0..4 (t_ref at the
/// central row), less a 0.25 dB margin: `evshutter eval-net --no-photos --scenes 4` prints the
/// figure; the regression test below fails when the built-in weights fall under it.
pub const SHIPPED_MIN_PSNR_DB: f64 = SHIPPED_PSNR_DB - 0.25;
/// The measured figure (see [`SHIPPED_MIN_PSNR_DB`]).
pub const SHIPPED_PSNR_DB: f64 = 24.77;

#[cfg(test)]
mod shipped {
    use super::*;
    use crate::correct::model::evaluate::evaluate_net;
    use crate::correct::model::train::data::TextureSet;

    #[test]
    fn built_in_weights_load_and_keep_their_score() {
        let net = NetCorrector::builtin().expect("the built-in weights load");
        assert_eq!(net.encoding(), Encoding::Fnf);
        for key in ["step", "trained_on", "validation_psnr_db"] {
            assert!(
                net.loaded().metadata.contains_key(key),
                "metadata lacks {key}"
            );
        }
        let (_, summary) = evaluate_net(&net, &TextureSet::default(), 4).unwrap();
        let middle = summary.iter().find(|s| s.t_ref == "middle").unwrap();
        assert!(
            middle.net_psnr >= SHIPPED_MIN_PSNR_DB,
            "built-in weights score {:.2} dB, below the recorded {SHIPPED_MIN_PSNR_DB:.2}",
            middle.net_psnr
        );
    }
}
