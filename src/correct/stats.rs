//! What a correction decided and did, for logs and reports.
use std::fmt;

use serde::Serialize;

use super::Method;

/// Counts of one correction. Tiles are [`super::Options::tile`] pixels square.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct CorrectionStats {
    pub method: Option<Method>,
    pub t_ref_us: i64,
    /// Events in the time span the method reads.
    pub events_in_span: usize,
    /// Events inside their row's FnF window (those that describe the GS → RS change).
    pub events_fnf: usize,
    /// Of those, events before t_ref (polarity and time flipped).
    pub events_flipped: usize,
    /// Events inside their row's exposure window (the deblurring evidence).
    pub events_exposure: usize,
    /// Events the alignment maps outside the frame (dropped).
    pub events_outside_frame: usize,
    pub tiles: usize,
    /// Tiles with FnF events (or motion evidence, for warp/linear).
    pub tiles_active: usize,
    /// Tiles passed through untouched because nothing in them needs correcting.
    pub tiles_skipped: usize,
    /// Tiles left as they were because their evidence was too weak to act on (`integrate`
    /// and `edi`: fewer FnF events than [`super::Options::min_tile_events`], a count a
    /// tile's surviving noise events do not reach).
    pub tiles_weak_evidence: usize,
    /// Deblurring: `None` when the method does not deblur.
    pub deblur: Option<DeblurStats>,
    /// Motion estimation (warp/linear).
    pub motion: Option<MotionStats>,
    /// Event denoising: `None` when it is off.
    pub denoise: Option<super::DenoiseStats>,
    /// The network's decision (`net` only).
    pub net: Option<crate::correct::model::NetStats>,
    /// Pixels whose value the method changed.
    pub pixels_changed: usize,
    /// A sweep step after the first: the event counts are those of the incremental pass (the
    /// events between the previous and this t_ref), not of a full FnF.
    pub incremental: bool,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct DeblurStats {
    /// Why deblurring ran or not (`"sharp input"`, `"no events in any exposure"`, `"ran"`).
    pub decision: &'static str,
    /// Tiles deblurred (events inside their rows' exposure windows).
    pub tiles_deblurred: usize,
    pub tiles_sharp: usize,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct MotionStats {
    /// Tiles whose motion was estimated (enough events).
    pub tiles_estimated: usize,
    /// Tiles with some events but too few to estimate (left untouched).
    pub tiles_too_few_events: usize,
    /// Of the estimated tiles, those whose best motion did not beat zero motion significantly
    /// (noise, or content at rest): their own estimate is zero motion.
    pub tiles_at_rest: usize,
    /// Objective evaluations over all tiles.
    pub evaluations: usize,
    /// Tiles whose search started from the previous frame's trajectory
    /// ([`super::Options::warm_start`]) and kept its result.
    pub tiles_warm: usize,
    /// Tiles with motion whose warp the events contradicted on at least half of the pixels it
    /// changed (those pixels keep the RS image; `warp`'s do-no-harm check).
    pub tiles_fallback: usize,
    /// Pixels the warp changed that the events contradicted (kept at the RS value).
    pub pixels_fallback: usize,
    /// Largest per-row displacement of an estimated tile's model over its rows, px.
    pub max_displacement_px: f32,
}

impl fmt::Display for CorrectionStats {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let name = self.method.map_or("?", |m| m.name());
        write!(
            f,
            "{name} @ {} µs: events {} in span, {} FnF ({} flipped), {} in exposures, {} outside frame; tiles {} active / {} skipped / {} weak evidence of {}; {} pixels changed",
            self.t_ref_us,
            self.events_in_span,
            self.events_fnf,
            self.events_flipped,
            self.events_exposure,
            self.events_outside_frame,
            self.tiles_active,
            self.tiles_skipped,
            self.tiles_weak_evidence,
            self.tiles,
            self.pixels_changed
        )?;
        if let Some(d) = &self.deblur {
            write!(
                f,
                "; deblur: {} ({} tiles deblurred, {} sharp)",
                d.decision, d.tiles_deblurred, d.tiles_sharp
            )?;
        }
        if let Some(d) = &self.denoise {
            write!(
                f,
                "; denoise (BAF ±{} µs): {} of {} events removed",
                d.dt_us, d.removed, d.examined
            )?;
        }
        if let Some(m) = &self.motion {
            write!(
                f,
                "; motion: {} tiles estimated ({} at rest, {} warm-started), {} with too few events, {} evaluations, max {:.2} px; fallback (events disagree): {} tiles, {} pixels",
                m.tiles_estimated,
                m.tiles_at_rest,
                m.tiles_warm,
                m.tiles_too_few_events,
                m.evaluations,
                m.max_displacement_px,
                m.tiles_fallback,
                m.pixels_fallback
            )?;
        }
        Ok(())
    }
}
