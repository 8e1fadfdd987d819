//! The writer threads: events (EVT 3.0 + index + triggers), the frame encoder (PNG/EXR off the
//! commit path) and the frames writer. A writer that fails stops the recording and drains its
//! queue, counting what it could not store, so upstream threads never block on a dead writer.
use std::sync::atomic::Ordering::Relaxed;

use evshutter_rig::events::TriggerEvent;
use evshutter_rig::sequence::{
    encode_image, EventsWriter, FrameMeta, FrameRecord, FramesWriter, LiveChunk, LossRecord,
    PngCompression,
};

use super::context::Shared;
use super::counters::Counters;
use super::losses::{loss, ENCODE_FAILED};
use super::messages::{EncodeJob, Encoded, WriterMsg};
use super::queue::{Rx, Tx};

/// What the events writer thread hands back.
pub struct EventsOutcome {
    pub writer: EventsWriter,
    /// Every trigger edge written (for trigger sync after the recording).
    pub triggers: Vec<TriggerEvent>,
    pub error: Option<String>,
    /// Events that reached the writer after it failed (never acknowledged).
    pub events_discarded: u64,
}

pub fn write_events(mut w: EventsWriter, rx: Rx<WriterMsg>, ctx: &Shared) -> EventsOutcome {
    let c = &ctx.counters;
    let mut triggers = Vec::new();
    let mut error: Option<String> = None;
    let mut discarded = 0u64;
    let fail = |e: String, error: &mut Option<String>| {
        tracing::error!("events writer: {e}");
        *error = Some(e);
        ctx.stop.store(true, Relaxed);
        ctx.watermark.close();
    };
    for msg in rx {
        match msg {
            WriterMsg::Events {
                events,
                triggers: t,
                raw,
            } => {
                if error.is_some() {
                    discarded += events.len() as u64;
                    continue;
                }
                // The camera's bytes as they came where they can be, else re-encoded.
                let stored = match &raw {
                    Some(r) => w.write_live(&LiveChunk {
                        bytes: &r.bytes,
                        events: events.as_slice(),
                        triggers: &t,
                        before: r.before,
                        after: r.after,
                        continuous: r.continuous,
                    }),
                    None => Ok(false),
                };
                let result = match stored {
                    Ok(true) => Ok(()),
                    Ok(false) => w.write(events.as_slice(), &t),
                    Err(e) => Err(e),
                };
                match result {
                    Ok(()) => {
                        let n = w.counts();
                        c.events_written.store(n.events, Relaxed);
                        c.triggers_written.store(n.triggers, Relaxed);
                        c.raw_bytes_written.store(n.raw_bytes, Relaxed);
                        triggers.extend_from_slice(&t);
                    }
                    Err(e) => {
                        discarded += events.len() as u64;
                        fail(e.to_string(), &mut error);
                    }
                }
            }
            WriterMsg::Checkpoint(seq) => {
                if error.is_none() {
                    match w.checkpoint() {
                        Ok(()) => ctx.watermark.raise(seq),
                        Err(e) => fail(e.to_string(), &mut error),
                    }
                }
            }
            WriterMsg::Loss(l) => {
                if let Err(e) = w.note_loss(&l) {
                    if error.is_none() {
                        fail(e.to_string(), &mut error);
                    }
                }
            }
        }
    }
    ctx.watermark.close();
    EventsOutcome {
        writer: w,
        triggers,
        error,
        events_discarded: discarded,
    }
}

/// Encodes frames (PNG or EXR by pixel format) and gives the pool buffer back at once.
pub fn encode_frames(rx: Rx<EncodeJob>, tx: Tx<Encoded>, compression: PngCompression) {
    for job in rx {
        let meta = FrameMeta::from(&job.frame.info);
        let bytes = job
            .frame
            .image()
            .map_err(|e| e.to_string())
            .and_then(|v| encode_image(v, compression).map_err(|e| e.to_string()));
        drop(job.frame);
        if tx
            .send(Encoded {
                seq: job.seq,
                meta,
                bytes,
            })
            .is_err()
        {
            break;
        }
    }
}

/// What the frames writer thread hands back.
pub struct FramesOutcome {
    pub writer: FramesWriter,
    pub records: Vec<FrameRecord>,
    pub error: Option<String>,
    /// Frames received but not committed because a writer had failed.
    pub frames_discarded: u64,
    pub losses: Vec<LossRecord>,
}

pub fn write_frames(mut w: FramesWriter, rx: Rx<Encoded>, ctx: &Shared) -> FramesOutcome {
    let mut out = Vec::new();
    let mut losses = Vec::new();
    let mut error: Option<String> = None;
    let mut discarded = 0u64;
    for enc in rx {
        if error.is_some() {
            discarded += 1;
            continue;
        }
        if !ctx.watermark.wait_for(enc.seq) {
            // The events before this frame are not durable: committing it would break the
            // "whole up to the last frame" rule.
            error = Some(format!(
                "frame id {}: the events writer stopped before its checkpoint",
                enc.meta.frame_id
            ));
            discarded += 1;
            continue;
        }
        match enc.bytes {
            Ok(bytes) => match w.write_encoded(&enc.meta, &bytes) {
                Ok(record) => {
                    Counters::add(&ctx.counters.frames_written, 1);
                    out.push(record);
                }
                Err(e) => {
                    tracing::error!("frames writer: {e}");
                    error = Some(e.to_string());
                    discarded += 1;
                    ctx.stop.store(true, Relaxed);
                }
            },
            Err(why) => {
                let mut l = loss(
                    "frames",
                    ENCODE_FAILED,
                    1,
                    format!("frame id {}: {why}", enc.meta.frame_id),
                );
                l.host_ns = enc.meta.host_ns;
                let _ = w.note_loss(&l);
                losses.push(l);
            }
        }
    }
    FramesOutcome {
        writer: w,
        records: out,
        error,
        frames_discarded: discarded,
        losses,
    }
}
