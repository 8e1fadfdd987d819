//! The decoder thread: raw packets → time-sorted events and triggers, with the recording's
//! duration cut and the decoder reset after every device loss.
use std::sync::atomic::Ordering::Relaxed;

use evshutter_rig::device::EventCameraInfo;
use evshutter_rig::events::{EventBuffer, TriggerEvent};
use evshutter_rig::formats::{stream_decoder, DecodeStats, StreamDecoder, TimePolicy};

use super::context::Shared;
use super::counters::Counters;
use super::error::RecordError;
use super::losses::{loss, DECODE, OVERFLOW};
use super::messages::{EventMsg, LiveBytes, PacketMsg};
use super::queue::{Rx, Tx};

/// Host↔event offset samples kept (one per packet; enough for a median).
const MAX_OFFSET_SAMPLES: usize = 1 << 16;

/// The decoder for a camera's packet format (events outside its geometry are dropped and
/// counted by the decoder).
pub fn decoder_for(info: &EventCameraInfo) -> Result<Box<dyn StreamDecoder>, RecordError> {
    let g = Some(info.geometry);
    let p = TimePolicy::Monotonic;
    let base = info.time_base_us;
    match stream_decoder(info.format, g, p, base) {
        Some(d) => Ok(d),
        None => Err(RecordError::NoDecoder {
            device: info.name.clone(),
            format: info.format,
        }),
    }
}

/// CD events a decoder has dropped so far for want of state (time, row, vector base) or for
/// lying off the sensor.
fn events_dropped(stats: &DecodeStats) -> u64 {
    stats.events_before_time
        + stats.events_missing_y
        + stats.events_missing_base
        + stats.out_of_bounds_events
}

/// Decodes until the reader is gone or the duration is reached. With `keep_bytes`, every
/// batch also carries the packet's bytes (whole words), so the writer can store them as they
/// came instead of re-encoding (EVT 3.0 cameras).
pub fn decode(
    mut decoder: Box<dyn StreamDecoder>,
    keep_bytes: bool,
    rx: Rx<PacketMsg>,
    tx: Tx<EventMsg>,
    ctx: &Shared,
) -> DecodeStats {
    let c = &ctx.counters;
    let mut end_t: Option<i64> = None;
    let mut last_t: Option<i64> = None;
    // A byte of a word split across packets, held for the packet that completes it.
    let mut held: Option<u8> = None;
    let mut continuous = true;
    // Bytes of the camera's stream so far, delivered or reported lost: words start at even
    // offsets, so after losing an odd number of bytes the next packet starts inside a word and
    // its first byte is skipped (otherwise every later word would be misread).
    let mut stream_offset: u64 = 0;
    let mut realign = false;
    while let Some(msg) = rx.recv() {
        let out = match msg {
            PacketMsg::Lost {
                packets,
                bytes,
                host_ns,
            } => {
                decoder.reset_state();
                held = None;
                continuous = false;
                match bytes {
                    Some(b) => {
                        stream_offset += b;
                        realign = true;
                    }
                    // Unknown: assume whole words were lost (USB transfers carry whole words).
                    None => stream_offset += stream_offset % 2,
                }
                let mut l = loss(
                    "events",
                    OVERFLOW,
                    packets,
                    "packets lost by the device (ring full, failed or short transfer); decoder restarted",
                );
                l.host_ns = Some(host_ns);
                l.t_us = last_t;
                l.bytes = bytes;
                EventMsg::Loss(l)
            }
            PacketMsg::Packet(p) => {
                let mut events = EventBuffer::with_capacity(p.bytes().len() / 2);
                let mut triggers = Vec::new();
                let before = decoder.resync_point();
                let mut packet = p.bytes();
                stream_offset += packet.len() as u64;
                if std::mem::take(&mut realign) && (stream_offset - packet.len() as u64) % 2 == 1 {
                    packet = &packet[packet.len().min(1)..];
                }
                let dropped_before = events_dropped(decoder.stats());
                decoder.decode(packet, &mut events, &mut triggers);
                // A packet whose events the decoder dropped (no row or vector base yet, off the
                // sensor) is stored re-encoded: restatements name only the row and base the
                // decoder has, so a reader of the whole file may still hold older ones and would
                // decode what the live decoder dropped.
                let dropped = events_dropped(decoder.stats()) != dropped_before;
                let mut raw = keep_bytes.then(|| {
                    let mut bytes = Vec::with_capacity(packet.len() + 1);
                    bytes.extend(held.take());
                    bytes.extend_from_slice(packet);
                    if bytes.len() % 2 == 1 {
                        held = bytes.pop();
                    }
                    LiveBytes {
                        bytes,
                        before,
                        after: decoder.resync_point(),
                        continuous: std::mem::replace(&mut continuous, true),
                    }
                });
                let host_ns = p.host_ns;
                drop(p);
                let first = [events.t.first(), triggers.first().map(|t| &t.t)]
                    .into_iter()
                    .flatten()
                    .min()
                    .copied();
                if let (None, Some(t0), Some(d)) = (end_t, first, ctx.config.duration_us) {
                    end_t = Some(t0.saturating_add(d));
                }
                let mut cut = false;
                if let Some(end) = end_t {
                    cut = truncate_at(&mut events, &mut triggers, end);
                }
                if cut || dropped {
                    // The bytes hold events beyond the cut, or events dropped (above): store the kept
                    // events re-encoded.
                    raw = None;
                }
                let last = [events.t.last(), triggers.last().map(|t| &t.t)]
                    .into_iter()
                    .flatten()
                    .max()
                    .copied();
                if let Some(t) = last {
                    let mut offsets = ctx
                        .event_minus_host_us
                        .lock()
                        .unwrap_or_else(|e| e.into_inner());
                    if offsets.len() < MAX_OFFSET_SAMPLES {
                        offsets.push(t - host_ns.div_euclid(1000));
                    }
                    drop(offsets);
                    last_t = Some(t);
                    c.last_t_us.store(t.max(0) as u64, Relaxed);
                }
                Counters::add(&c.events_decoded, events.len() as u64);
                Counters::add(&c.triggers_decoded, triggers.len() as u64);
                if cut {
                    // Frames are cut on the devices' shared host clock at this packet.
                    ctx.stop_host_ns.store(host_ns, Relaxed);
                    ctx.stop.store(true, Relaxed);
                    let _ = tx.send(EventMsg::Batch {
                        events,
                        triggers,
                        raw,
                    });
                    break;
                }
                if events.is_empty() && triggers.is_empty() && raw.is_none() {
                    continue;
                }
                EventMsg::Batch {
                    events,
                    triggers,
                    raw,
                }
            }
        };
        if tx.send(out).is_err() {
            break;
        }
    }
    decoder.finish();
    let stats = decoder.stats().clone();
    let dropped = stats.events_before_time
        + stats.events_missing_y
        + stats.events_missing_base
        + stats.out_of_bounds_events;
    if dropped > 0 || stats.trailing_bytes > 0 {
        let mut l = loss(
            "events",
            DECODE,
            dropped,
            format!(
                "events the decoder could not place ({} before a time word, {} without a row, {} without a vector base, {} off the sensor); {} trailing bytes",
                stats.events_before_time,
                stats.events_missing_y,
                stats.events_missing_base,
                stats.out_of_bounds_events,
                stats.trailing_bytes
            ),
        );
        l.bytes = Some(stats.trailing_bytes);
        l.t_us = last_t;
        let _ = tx.send(EventMsg::Loss(l));
    }
    stats
}

/// Drops the events and triggers at or after `end`; `true` if anything was dropped.
fn truncate_at(events: &mut EventBuffer, triggers: &mut Vec<TriggerEvent>, end: i64) -> bool {
    let n = events.t.partition_point(|&t| t < end);
    let m = triggers.partition_point(|t| t.t < end);
    let cut = n < events.len() || m < triggers.len();
    events.x.truncate(n);
    events.y.truncate(n);
    events.t.truncate(n);
    events.on.truncate(n);
    triggers.truncate(m);
    cut
}
