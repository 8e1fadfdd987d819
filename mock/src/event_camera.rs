//! The mock event camera: a recorded packet stream replayed through
//! [`EventCamera`](evshutter_rig::device::EventCamera), with faults.
use std::collections::VecDeque;
use std::sync::Arc;
use std::time::Duration;

use evshutter_rig::device::{
    BufferPool, DeviceError, EventCamera, EventCameraInfo, EventSettings, PacketStats, RawPacket,
    TriggerChannel, TriggerInput,
};
use evshutter_rig::events::Geometry;
use evshutter_rig::formats::raw_header::TIME_BASE_KEY;
use evshutter_rig::formats::{EventFormat, FormatError};
use evshutter_rig::rng::SplitMix64;

use crate::faults::{EventFaults, FaultLog};
use crate::pacing::ReplayClock;
use crate::replay_state::{replay_acquisition, ReplayState};
use crate::rng::fault_stream;
use crate::source::{ChunkedStream, PacketSource};
use crate::trigger_edit::TriggerEditor;

/// What the next `next_packet` call hands out, in stream order.
enum Delivery {
    Packet {
        index: u64,
        host_ns: i64,
        due_ns: u64,
        bytes: Vec<u8>,
    },
    /// Data was lost here: reported as `Overflow`.
    Loss { packets: u64, bytes: u64 },
    /// A stall, replayed as fast as possible: one `Timeout`.
    Stall,
}

struct Transport {
    drop: SplitMix64,
    short: SplitMix64,
    stall: SplitMix64,
}

/// A replayed event camera.
///
/// Packets are the source's packets (for a recorded USB stream, exactly the recorded transfer
/// sizes), lent from a ring of pool buffers: a consumer that holds every buffer makes the mock
/// drop packets and report `Overflow`, like a real transfer ring.
pub struct MockEventCamera {
    info: EventCameraInfo,
    settings: EventSettings,
    source: Box<dyn PacketSource>,
    state: ReplayState,
    pool: BufferPool,
    faults: EventFaults,
    transport: Transport,
    editor: TriggerEditor,
    channels: Vec<TriggerChannel>,
    enabled: [bool; 16],
    queue: VecDeque<Delivery>,
    next_index: u64,
    /// Stall time added to every later due time (real-time pacing).
    delay_ns: u64,
    ended: bool,
    stats: PacketStats,
    log: FaultLog,
}

impl std::fmt::Debug for MockEventCamera {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MockEventCamera")
            .field("info", &self.info)
            .field("stats", &self.stats)
            .field("log", &self.log)
            .finish()
    }
}

impl MockEventCamera {
    /// Replays a raw EVT 3.0 stream at its recorded packet boundaries and arrival times (e.g.
    /// `ros_evt3_vga_triggers.evt3` with its `.chunks.txt`). `geometry` is needed when the
    /// stream has no header; `channels` are the trigger inputs it has (enabled at start).
    pub fn from_chunks(
        stream: ChunkedStream,
        geometry: Option<Geometry>,
        channels: Vec<TriggerChannel>,
        clock: Arc<ReplayClock>,
        faults: EventFaults,
    ) -> Result<Self, DeviceError> {
        let name = format!("mock event camera ({})", stream.path().display());
        let described = stream
            .header()
            .map(|h| h.describe())
            .transpose()
            .map_err(|reason| data_error(&name, FormatError::unusable(stream.path(), reason)))?
            .flatten();
        if let Some(d) = described.filter(|d| d.format != EventFormat::Evt3) {
            return Err(DeviceError::Unsupported {
                device: name,
                what: format!("replaying {} streams (EVT 3.0 only)", d.format),
            });
        }
        let header_geometry = described.and_then(|d| d.geometry);
        if let (Some(h), Some(g)) = (header_geometry, geometry) {
            if h != g {
                return Err(DeviceError::invalid_setting(
                    &name,
                    "geometry",
                    g,
                    format!("the stream's header says {h}"),
                ));
            }
        }
        let geometry = header_geometry.or(geometry).ok_or_else(|| {
            DeviceError::invalid_setting(
                &name,
                "geometry",
                "none",
                "a headerless stream needs its sensor size",
            )
        })?;
        let time_base_us = match stream.header() {
            Some(h) => h.time_base_us(EventFormat::Evt3).map_err(|reason| {
                DeviceError::invalid_setting(&name, TIME_BASE_KEY, "header", reason.to_string())
            })?,
            None => 0,
        };
        let info = EventCameraInfo {
            name,
            model: "replay".into(),
            serial: stream
                .header()
                .and_then(|h| h.get("serial_number"))
                .unwrap_or("")
                .to_string(),
            geometry,
            format: EventFormat::Evt3,
            system_id: stream
                .header()
                .and_then(|h| h.get("system_ID"))
                .and_then(|v| v.trim().parse().ok()),
            time_base_us,
        };
        Self::new(
            info,
            Box::new(stream.into_source()),
            channels,
            clock,
            faults,
        )
    }

    pub(crate) fn new(
        info: EventCameraInfo,
        source: Box<dyn PacketSource>,
        channels: Vec<TriggerChannel>,
        clock: Arc<ReplayClock>,
        faults: EventFaults,
    ) -> Result<Self, DeviceError> {
        if let Err((field, value)) = faults.check() {
            return Err(DeviceError::invalid_setting(
                &info.name,
                field,
                value,
                "a probability is in 0..=1",
            ));
        }
        if let Err(reason) = clock.pacing().check() {
            return Err(DeviceError::invalid_setting(
                &info.name, "pacing", "", reason,
            ));
        }
        if let Some(c) = channels.iter().find(|c| c.id > 15) {
            return Err(DeviceError::invalid_setting(
                &info.name,
                "trigger channel",
                c.id,
                "EVT 3.0 channels are 0..=15",
            ));
        }
        let settings = EventSettings::default();
        let pool = BufferPool::new(
            settings.transfer.ring_buffers,
            settings.transfer.buffer_bytes,
        );
        Ok(Self {
            info,
            settings,
            source,
            state: ReplayState::new(clock, "the device"),
            pool,
            transport: Transport {
                drop: fault_stream(faults.seed, 1),
                short: fault_stream(faults.seed, 2),
                stall: fault_stream(faults.seed, 3),
            },
            editor: TriggerEditor::new(&faults),
            faults,
            channels,
            enabled: [true; 16],
            queue: VecDeque::new(),
            next_index: 0,
            delay_ns: 0,
            ended: false,
            stats: PacketStats::default(),
            log: FaultLog::default(),
        })
    }

    /// What was injected so far.
    pub fn fault_log(&self) -> FaultLog {
        self.log
    }

    /// The ring the packets are lent from.
    pub fn pool(&self) -> &BufferPool {
        &self.pool
    }

    /// Pulls one source packet and turns it into deliveries, applying the faults.
    fn refill(&mut self) -> Result<(), DeviceError> {
        if self.faults.disconnect_at_packet == Some(self.next_index) {
            return Err(self.state.disconnect(&self.info.name, &mut self.log));
        }
        let Some(p) = self
            .source
            .next_packet()
            .map_err(|e| data_error(&self.info.name, e))?
        else {
            self.ended = true;
            return Ok(());
        };
        let index = self.next_index;
        self.next_index += 1;
        let mut bytes = p.bytes;
        self.editor.edit(&mut bytes, &self.enabled, &mut self.log);
        if self.transport.stall.chance(self.faults.stall_packet) {
            self.log.stalls += 1;
            if self.state.clock.is_real_time() {
                self.delay_ns += self.faults.stall.as_nanos() as u64;
            } else {
                self.queue.push_back(Delivery::Stall);
            }
        }
        let stall_ns = self.delay_ns as i64;
        if self.transport.drop.chance(self.faults.drop_packet) {
            self.log.packets_dropped += 1;
            self.log.bytes_dropped += bytes.len() as u64;
            self.push_loss(1, bytes.len() as u64);
            return Ok(());
        }
        let mut cut = 0;
        if !bytes.is_empty() && self.transport.short.chance(self.faults.short_packet) {
            let keep = self.transport.short.below(bytes.len() as u64) as usize;
            cut = (bytes.len() - keep) as u64;
            bytes.truncate(keep);
            self.log.short_packets += 1;
            self.log.bytes_cut += cut;
            self.stats.short_packets += 1;
        }
        self.queue.push_back(Delivery::Packet {
            index,
            host_ns: p.host_ns.saturating_add(stall_ns),
            due_ns: p.due_ns.saturating_add(self.delay_ns),
            bytes,
        });
        if cut > 0 {
            self.push_loss(0, cut);
        }
        Ok(())
    }

    fn push_loss(&mut self, packets: u64, bytes: u64) {
        if let Some(Delivery::Loss {
            packets: p,
            bytes: b,
        }) = self.queue.back_mut()
        {
            *p += packets;
            *b += bytes;
        } else {
            self.queue.push_back(Delivery::Loss { packets, bytes });
        }
    }

    fn overflow(&mut self, packets: u64, bytes: u64) -> DeviceError {
        self.stats.overflow(&self.info.name, packets, bytes)
    }
}

fn data_error(name: &str, source: FormatError) -> DeviceError {
    DeviceError::data(name, source)
}

replay_acquisition!(MockEventCamera);

impl EventCamera for MockEventCamera {
    fn info(&self) -> &EventCameraInfo {
        &self.info
    }

    fn configure(&mut self, settings: &EventSettings) -> Result<(), DeviceError> {
        let t = &settings.transfer;
        t.check_positive(&self.info.name)?;
        t.check_unchanged_while_running(
            &self.info.name,
            &self.settings.transfer,
            self.state.is_running(),
        )?;
        if *t != self.settings.transfer {
            self.pool = BufferPool::new(t.ring_buffers, t.buffer_bytes);
        }
        // Biases and the rate limit are kept for `settings()` but cannot change a recording.
        self.settings = settings.clone();
        Ok(())
    }

    fn settings(&self) -> &EventSettings {
        &self.settings
    }

    fn next_packet(&mut self, timeout: Duration) -> Result<RawPacket, DeviceError> {
        self.state
            .check_streaming(&self.info.name, "read packets")?;
        loop {
            if self.queue.is_empty() {
                if self.ended {
                    return Err(DeviceError::EndOfStream {
                        device: self.info.name.clone(),
                    });
                }
                self.refill()?;
                continue;
            }
            let due_ns = match self.queue.front() {
                Some(Delivery::Loss { packets, bytes }) => {
                    let (p, b) = (*packets, *bytes);
                    self.queue.pop_front();
                    return Err(self.overflow(p, b));
                }
                Some(Delivery::Stall) => {
                    self.queue.pop_front();
                    self.stats.timeouts += 1;
                    return Err(DeviceError::timeout(&self.info.name, timeout));
                }
                Some(Delivery::Packet { due_ns, .. }) => *due_ns,
                None => continue,
            };
            self.state
                .wait_until(&self.info.name, due_ns, timeout, &mut self.stats.timeouts)?;
            let Some(Delivery::Packet {
                index,
                host_ns,
                bytes,
                ..
            }) = self.queue.pop_front()
            else {
                continue;
            };
            let Some(mut buf) = self.pool.take() else {
                // The consumer holds every ring buffer: the transport has nowhere to put it.
                self.log.pool_exhausted += 1;
                let n = bytes.len() as u64;
                return Err(self.overflow(1, n));
            };
            buf.as_mut_vec().extend_from_slice(&bytes);
            self.stats.count_packet(host_ns, bytes.len());
            return Ok(RawPacket {
                index,
                host_ns,
                data: buf,
            });
        }
    }

    fn stats(&self) -> PacketStats {
        self.stats
    }

    fn trigger_input(&mut self) -> Option<&mut dyn TriggerInput> {
        Some(self)
    }
}

impl TriggerInput for MockEventCamera {
    fn channels(&self) -> &[TriggerChannel] {
        &self.channels
    }

    fn set_enabled(&mut self, channel: u8, enabled: bool) -> Result<(), DeviceError> {
        if !self.channels.iter().any(|c| c.id == channel) {
            let known: Vec<String> = self.channels.iter().map(|c| c.id.to_string()).collect();
            return Err(DeviceError::invalid_setting(
                &self.info.name,
                "trigger channel",
                channel,
                format!("this camera has channels {}", known.join(", ")),
            ));
        }
        self.enabled[channel as usize] = enabled;
        Ok(())
    }

    fn is_enabled(&self, channel: u8) -> bool {
        self.channels.iter().any(|c| c.id == channel) && self.enabled[channel as usize & 15]
    }
}
