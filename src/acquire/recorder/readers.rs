//! Device reader threads: they only pull from a device and hand on what they got, so a slow
//! consumer shows up as a queue that fills (counted) and, once the device's own buffer pool is
//! exhausted, as an overflow the device reports (a counted loss), never as a silent gap.
use std::sync::atomic::Ordering::Relaxed;
use std::time::Instant;

use evshutter_rig::device::{DeviceError, EventCamera, FrameCamera, FrameStats, PacketStats};
use serde::Serialize;

use super::context::Shared;
use super::counters::Counters;
use super::losses::{loss, FRAME_DROPPED};
use super::messages::{FrameMsg, PacketMsg};
use super::queue::Tx;

/// Why a device reader stopped.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
#[serde(tag = "kind", content = "detail", rename_all = "snake_case")]
pub enum DeviceEnd {
    /// The source has no more data (replays only).
    EndOfStream,
    /// The recording was stopped (duration reached, the other device failed, a writer failed).
    Stopped,
    /// No data for longer than the stall limit.
    Stalled(String),
    Disconnected(String),
    Failed(String),
}

impl DeviceEnd {
    /// This end stops the whole recording with an error.
    pub fn is_fatal(&self) -> bool {
        matches!(
            self,
            Self::Stalled(_) | Self::Disconnected(_) | Self::Failed(_)
        )
    }

    fn from_error(e: &DeviceError) -> Self {
        match e {
            DeviceError::EndOfStream { .. } => Self::EndOfStream,
            DeviceError::Disconnected { .. } => Self::Disconnected(e.to_string()),
            _ => Self::Failed(e.to_string()),
        }
    }
}

impl std::fmt::Display for DeviceEnd {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::EndOfStream => f.write_str("end of stream"),
            Self::Stopped => f.write_str("stopped"),
            Self::Stalled(s) | Self::Disconnected(s) | Self::Failed(s) => f.write_str(s),
        }
    }
}

/// Pulls packets until the stream ends, the device fails or the recording stops.
pub fn read_events<E: EventCamera>(
    cam: &mut E,
    tx: Tx<PacketMsg>,
    ctx: &Shared,
) -> (DeviceEnd, PacketStats) {
    let c = &ctx.counters;
    let mut last_data = Instant::now();
    let end = loop {
        if ctx.stop.load(Relaxed) {
            break DeviceEnd::Stopped;
        }
        let msg = match cam.next_packet(ctx.config.poll) {
            Ok(p) => {
                last_data = Instant::now();
                Counters::add(&c.packets, 1);
                Counters::add(&c.packet_bytes, p.bytes().len() as u64);
                PacketMsg::Packet(p)
            }
            Err(DeviceError::Overflow {
                lost_packets,
                lost_bytes,
                ..
            }) => {
                Counters::add(&c.overflows, 1);
                Counters::add(&c.packets_lost, lost_packets);
                Counters::add(&c.bytes_lost, lost_bytes.unwrap_or(0));
                PacketMsg::Lost {
                    packets: lost_packets,
                    bytes: lost_bytes,
                    host_ns: evshutter_rig::device::host_now_ns(),
                }
            }
            Err(DeviceError::Timeout { .. }) => {
                Counters::add(&c.timeouts, 1);
                if last_data.elapsed() > ctx.config.stall_limit {
                    break DeviceEnd::Stalled(format!(
                        "{}: no data for {:.1} s",
                        cam.info().name,
                        last_data.elapsed().as_secs_f64()
                    ));
                }
                continue;
            }
            Err(e) => break DeviceEnd::from_error(&e),
        };
        if tx.send(msg).is_err() {
            break DeviceEnd::Stopped;
        }
    };
    if end.is_fatal() {
        ctx.stop.store(true, Relaxed);
    }
    let _ = cam.stop();
    (end, cam.stats())
}

/// Pulls frames; frames the camera lost become loss records in stream order.
pub fn read_frames<F: FrameCamera>(
    cam: &mut F,
    tx: Tx<FrameMsg>,
    ctx: &Shared,
) -> (DeviceEnd, FrameStats) {
    let c = &ctx.counters;
    let mut last_data = Instant::now();
    let mut reported_lost = 0u64;
    let end = loop {
        if ctx.stop.load(Relaxed) {
            break DeviceEnd::Stopped;
        }
        match cam.next_frame(ctx.config.poll) {
            Ok(frame) => {
                last_data = Instant::now();
                Counters::add(&c.frames_received, 1);
                let lost = frame.info.lost_before;
                if lost > 0 {
                    reported_lost += lost;
                    Counters::add(&c.frames_lost, lost);
                    let mut l = loss(
                        "frames",
                        FRAME_DROPPED,
                        lost,
                        format!("before frame id {}", frame.info.id),
                    );
                    l.host_ns = Some(frame.info.host_ns);
                    if tx.send(FrameMsg::Loss(l)).is_err() {
                        break DeviceEnd::Stopped;
                    }
                }
                if tx.send(FrameMsg::Frame(frame)).is_err() {
                    break DeviceEnd::Stopped;
                }
            }
            Err(DeviceError::Timeout { .. }) => {
                Counters::add(&c.timeouts, 1);
                if last_data.elapsed() > ctx.config.stall_limit {
                    break DeviceEnd::Stalled(format!(
                        "{}: no frame for {:.1} s",
                        cam.info().name,
                        last_data.elapsed().as_secs_f64()
                    ));
                }
            }
            Err(e) => break DeviceEnd::from_error(&e),
        }
    };
    if end.is_fatal() {
        ctx.stop.store(true, Relaxed);
    }
    let _ = cam.stop();
    let stats = cam.stats();
    let total = stats.frames_lost + stats.frames_lost_no_buffer;
    if total > reported_lost {
        Counters::add(&c.frames_lost, total - reported_lost);
        let _ = tx.send(FrameMsg::Loss(loss(
            "frames",
            FRAME_DROPPED,
            total - reported_lost,
            "after the last delivered frame",
        )));
    }
    (end, stats)
}
