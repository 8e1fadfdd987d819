//! Camera + decoder: the "decoded events" view of an event camera.
//!
//! Cameras deliver bytes and decoders turn bytes into events; this adapter joins the two and
//! owns the one rule that links them: after an overflow the bytes do not continue, so the
//! decoder forgets its row, vector base and time state before it reads on.
use std::time::Duration;

use super::{DeviceError, EventCamera};
use crate::events::{EventBuffer, TriggerEvent};
use crate::formats::{stream_decoder, DecodeStats, StreamDecoder, TimePolicy};

/// What one packet gave.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PacketEvents {
    pub index: u64,
    pub host_ns: i64,
    pub bytes: usize,
    pub events: usize,
    pub triggers: usize,
}

/// Counters of the decoded stream.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct StreamCounts {
    pub packets: u64,
    pub bytes: u64,
    pub events: u64,
    pub triggers: u64,
    /// Decoder restarts after an overflow (each one may drop the events up to the next time
    /// word, counted in [`DecodeStats`]).
    pub decoder_resets: u64,
    pub first_host_ns: Option<i64>,
    pub last_host_ns: Option<i64>,
}

impl StreamCounts {
    /// Mean CD event rate over host time, events per second.
    pub fn event_rate(&self) -> Option<f64> {
        let span = self.last_host_ns? - self.first_host_ns?;
        (span > 0).then(|| self.events as f64 / (span as f64 * 1e-9))
    }
}

/// An event camera whose packets are decoded as they arrive.
pub struct EventStream<C> {
    camera: C,
    decoder: Box<dyn StreamDecoder>,
    counts: StreamCounts,
}

impl<C: EventCamera> EventStream<C> {
    /// Picks the decoder for the camera's format and geometry (events outside it are dropped
    /// and counted).
    pub fn new(camera: C, policy: TimePolicy) -> Result<Self, DeviceError> {
        let info = camera.info();
        let g = Some(info.geometry);
        let base = info.time_base_us;
        let decoder = stream_decoder(info.format, g, policy, base).ok_or_else(|| {
            DeviceError::Unsupported {
                device: info.name.clone(),
                what: format!("streaming the {} format", info.format),
            }
        })?;
        Ok(Self {
            camera,
            decoder,
            counts: StreamCounts::default(),
        })
    }

    /// Decodes the next packet, appending its events and triggers. Errors are the camera's
    /// ([`EventCamera::next_packet`]); after [`DeviceError::Overflow`] the decoder has already
    /// been reset, so the caller only counts the loss and calls again.
    pub fn next_events(
        &mut self,
        timeout: Duration,
        events: &mut EventBuffer,
        triggers: &mut Vec<TriggerEvent>,
    ) -> Result<PacketEvents, DeviceError> {
        let packet = match self.camera.next_packet(timeout) {
            Ok(p) => p,
            Err(e) => {
                if matches!(e, DeviceError::Overflow { .. }) {
                    self.decoder.reset_state();
                    self.counts.decoder_resets += 1;
                }
                return Err(e);
            }
        };
        let (n_events, n_triggers) = (events.len(), triggers.len());
        self.decoder.decode(packet.bytes(), events, triggers);
        let out = PacketEvents {
            index: packet.index,
            host_ns: packet.host_ns,
            bytes: packet.bytes().len(),
            events: events.len() - n_events,
            triggers: triggers.len() - n_triggers,
        };
        let c = &mut self.counts;
        c.packets += 1;
        c.bytes += out.bytes as u64;
        c.events += out.events as u64;
        c.triggers += out.triggers as u64;
        c.first_host_ns.get_or_insert(out.host_ns);
        c.last_host_ns = Some(out.host_ns);
        Ok(out)
    }

    /// Marks the end of the stream (bytes of an unfinished word are counted as trailing).
    pub fn finish(&mut self) {
        self.decoder.finish();
    }

    pub fn camera(&self) -> &C {
        &self.camera
    }

    pub fn camera_mut(&mut self) -> &mut C {
        &mut self.camera
    }

    pub fn into_camera(self) -> C {
        self.camera
    }

    pub fn decode_stats(&self) -> &DecodeStats {
        self.decoder.stats()
    }

    pub fn counts(&self) -> &StreamCounts {
        &self.counts
    }
}
