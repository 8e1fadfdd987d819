//! The synchroniser: the one place where the event and frame streams meet. It forwards event
//! batches to the events writer, and for every frame asks the events writer for a checkpoint
//! before handing the frame to the encoder, so the frames writer commits a frame only once the
//! events that arrived before it are durable.
use std::sync::atomic::Ordering::Relaxed;

use crossbeam_channel::{never, select};
use evshutter_rig::sequence::LossRecord;

use super::context::Shared;
use super::messages::{EncodeJob, EventMsg, FrameMsg, WriterMsg};
use super::queue::{Rx, Tx};

/// What the synchroniser saw.
#[derive(Clone, Copy, Debug, Default)]
pub struct SyncCounts {
    /// Frames that arrived after the duration cut (outside the recording, not a loss).
    pub frames_after_stop: u64,
}

pub fn synchronise(
    events: Rx<EventMsg>,
    frames: Rx<FrameMsg>,
    writer: Tx<WriterMsg>,
    encoder: Tx<EncodeJob>,
    ctx: &Shared,
) -> SyncCounts {
    let mut counts = SyncCounts::default();
    let (never_e, never_f) = (never::<EventMsg>(), never::<FrameMsg>());
    let (mut events_open, mut frames_open) = (true, true);
    let mut seq = 0u64;
    let note = |l: LossRecord, writer: &Tx<WriterMsg>| {
        tracing::warn!(source = %l.source, kind = %l.kind, count = l.count, "loss: {}", l.detail);
        ctx.losses
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(l.clone());
        writer.send(WriterMsg::Loss(l)).is_ok()
    };
    while events_open || frames_open {
        let er = if events_open { &events.rx } else { &never_e };
        let fr = if frames_open { &frames.rx } else { &never_f };
        let ok = select! {
            recv(er) -> msg => {
                events.note_received();
                match msg {
                    Ok(EventMsg::Batch { events, triggers, raw }) => {
                        if let Some(tap) = &ctx.config.tap {
                            tap.offer_events(&events, &triggers);
                        }
                        writer.send(WriterMsg::Events { events, triggers, raw }).is_ok()
                    }
                    Ok(EventMsg::Loss(l)) => note(l, &writer),
                    Err(_) => { events_open = false; true }
                }
            }
            recv(fr) -> msg => {
                frames.note_received();
                match msg {
                    Ok(FrameMsg::Frame(frame)) => {
                        if frame.info.host_ns > ctx.stop_host_ns.load(Relaxed) {
                            counts.frames_after_stop += 1;
                            true
                        } else {
                            seq += 1;
                            if let Some(tap) = &ctx.config.tap {
                                tap.offer_frame(&frame);
                            }
                            writer.send(WriterMsg::Checkpoint(seq)).is_ok()
                                && encoder.send(EncodeJob { seq, frame }).is_ok()
                        }
                    }
                    Ok(FrameMsg::Loss(l)) => note(l, &writer),
                    Err(_) => { frames_open = false; true }
                }
            }
        };
        if !ok {
            break;
        }
    }
    counts
}
