//! The recorder's front half without writers: device readers → decoder → a forwarder that
//! offers everything to a [`Tap`]. `evshutter preview` runs this when it does not record, so
//! what it shows comes through exactly the readers and decoder a recording uses.
use std::sync::atomic::Ordering::Relaxed;
use std::time::Duration;

use crossbeam_channel::{never, select};
use evshutter_rig::device::{EventCamera, FrameCamera};

use super::context::{RecordConfig, Shared};
use super::counters::CounterSnapshot;
use super::decode::{decode, decoder_for};
use super::error::RecordError;
use super::messages::{EventMsg, FrameMsg};
use super::queue::queue;
use super::readers::{read_events, read_frames, DeviceEnd};
use super::tap::Tap;

/// How a live stream ended.
#[derive(Clone, Debug)]
pub struct LiveReport {
    pub events_end: DeviceEnd,
    pub frames_end: Option<DeviceEnd>,
    pub counters: CounterSnapshot,
    /// Losses the devices or decoder reported (as `kind: detail`).
    pub losses: Vec<String>,
}

/// Streams `events` (and `frames`) into `tap` until the devices end or `config.interrupt` is
/// set. Nothing is written. The tap is told [`super::TapMsg::End`] at the end.
pub fn stream_live<E: EventCamera, F: FrameCamera>(
    mut events: E,
    mut frames: Option<F>,
    tap: &Tap,
    config: &RecordConfig,
) -> Result<LiveReport, RecordError> {
    let decoder = decoder_for(events.info())?;
    events.start()?;
    if let Some(f) = &mut frames {
        f.start()?;
    }
    let ctx = Shared::new(config);
    let cap = config.queue_capacity.max(1);
    let (packets_tx, packets_rx, _) = queue("packets", cap);
    let (batches_tx, batches_rx, _) = queue("batches", cap);
    let (frames_tx, frames_rx, _) = queue("frames", 8);
    let joined = std::thread::scope(|s| {
        let ctx = &ctx;
        let ev_reader = s.spawn(move || read_events(&mut events, packets_tx, ctx).0);
        let fr_reader = s.spawn(move || frames.as_mut().map(|f| read_frames(f, frames_tx, ctx).0));
        let decoder = s.spawn(move || decode(decoder, false, packets_rx, batches_tx, ctx));
        let forward = s.spawn(move || {
            let (never_e, never_f) = (never::<EventMsg>(), never::<FrameMsg>());
            let (mut events_open, mut frames_open) = (true, true);
            while events_open || frames_open {
                let er = if events_open {
                    &batches_rx.rx
                } else {
                    &never_e
                };
                let fr = if frames_open { &frames_rx.rx } else { &never_f };
                select! {
                    recv(er) -> msg => match msg {
                        Ok(EventMsg::Batch { events, triggers, .. }) => {
                            tap.offer_events(&events, &triggers)
                        }
                        Ok(EventMsg::Loss(l)) => note(ctx, l),
                        Err(_) => events_open = false,
                    },
                    recv(fr) -> msg => match msg {
                        Ok(FrameMsg::Frame(frame)) => tap.offer_frame(&frame),
                        Ok(FrameMsg::Loss(l)) => note(ctx, l),
                        Err(_) => frames_open = false,
                    },
                }
            }
        });
        while !forward.is_finished() {
            std::thread::sleep(Duration::from_millis(50));
            let interrupted = config.interrupt.as_ref().is_some_and(|f| f.load(Relaxed));
            if interrupted && !ctx.stop.swap(true, Relaxed) {
                tracing::info!("interrupted: stopping the devices");
            }
        }
        let panicked = |thread: &'static str| RecordError::Panicked { thread };
        forward.join().map_err(|_| panicked("forwarder"))?;
        decoder.join().map_err(|_| panicked("decoder"))?;
        Ok::<_, RecordError>((
            ev_reader.join().map_err(|_| panicked("event reader"))?,
            fr_reader.join().map_err(|_| panicked("frame reader"))?,
        ))
    });
    let (events_end, frames_end) = match joined {
        Ok(v) => v,
        Err(e) => {
            tap.end(format!("failed: {e}"));
            return Err(e);
        }
    };
    let losses = ctx
        .losses
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .iter()
        .map(|l| format!("{}: {}", l.kind, l.detail))
        .collect();
    tap.end(format!("events: {events_end}"));
    Ok(LiveReport {
        events_end,
        frames_end,
        counters: ctx.counters.snapshot(),
        losses,
    })
}

fn note(ctx: &Shared, l: evshutter_rig::sequence::LossRecord) {
    tracing::warn!(source = %l.source, kind = %l.kind, count = l.count, "loss: {}", l.detail);
    ctx.losses.lock().unwrap_or_else(|e| e.into_inner()).push(l);
}
