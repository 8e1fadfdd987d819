//! The camera driver: a Prophesee EVK4 (IMX636) on any [`UsbTransport`], as an
//! [`EventCamera`].
//!
//! Opening follows the notes' open order (§3): identify (system id, info frames, serial), ISSD
//! stop / destroy / init, filters bypassed, ERC, then the factory biases are read — after the
//! reset and init, as OpenEB's `Imx636_LL_Biases` reads them, so what an earlier run (ours or
//! another program's) left in the bias registers never becomes the baseline — trigger-in,
//! drain stale data, serial again, then the full configuration (biases, ROI, pixel masks).
//! Closing writes the factory biases back before ISSD destroy (as neuromorphic-drivers does).
//! `start`
//! clears a halt on the data endpoint, puts the transfer ring in flight and runs ISSD start;
//! `stop` runs ISSD stop and winds the ring down (what it already received stays readable).
//! Dropping or [`PropheseeCamera::close`] stops a running camera and runs ISSD destroy, so a
//! camera is never left streaming. Every setting is checked before anything is written, so a
//! refused setting leaves the camera as it was.
use std::collections::BTreeMap;
use std::sync::mpsc::RecvTimeoutError;
use std::time::Duration;

use super::biases::{self, BiasSpec};
use super::ids::{self, SystemId, CMD_READ_SYSTEM_ID, EP_DATA_IN, MIN_RELEASE_VERSION};
use super::protocol::{prop, CommandError, CommandErrorKind, Tz};
use super::registers::{self, addr, ClockMode, Roi, Step};
use super::ring::{Loss, Ring, RingConfig, RingItem, RingStats};
use super::transport::{UsbError, UsbTransport, VendorRequest};
use crate::device::{
    Acquisition, DeviceError, EventCamera, EventCameraInfo, EventSettings, PacketStats, RawPacket,
    TransferSettings, TriggerChannel, TriggerInput,
};
use crate::events::Geometry;
use crate::formats::EventFormat;

/// IMX636 resolution.
pub const IMX636_GEOMETRY: Geometry = Geometry {
    width: 1280,
    height: 720,
};

/// Stale-data drain at open (§3 open order, step 9): 128 KiB reads with a 1 s timeout until a
/// timeout or an empty read; at most this many reads (a sensor that never stops is an error
/// the stream will show, not a reason to hang in open).
const DRAIN_READ_BYTES: usize = 128 << 10;
const DRAIN_TIMEOUT: Duration = Duration::from_secs(1);
const DRAIN_MAX_READS: usize = 4096;
const SYSTEM_ID_TIMEOUT: Duration = Duration::from_secs(1);

/// What a camera says about itself before anything is written to it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Identity {
    pub system: SystemId,
    /// The TZ serial: 64 bits where the firmware answers 8 bytes, as OpenEB reads it
    /// (`TzLibUSBBoardCommand::get_serial`: `get64`, falling back to `get32`).
    pub serial: u64,
    /// TZ release version (0x79), e.g. 0x30800.
    pub release_version: Option<u32>,
    pub build_date: Option<u32>,
    /// TZ device count.
    pub devices: Option<u32>,
    /// Device 0's name, e.g. "CCam5 Imx636 Event-Based Camera".
    pub device_name: Option<String>,
    /// Device 0's compatible strings, e.g. `psee,ccam5_imx636`.
    pub compatible: Vec<String>,
}

impl Identity {
    pub fn serial_string(&self) -> String {
        ids::format_serial(self.serial)
    }
}

/// Reads the system id (vendor control request 0x72), the info frames and the serial. Writes
/// nothing, so listing cameras never disturbs one.
pub fn identify(transport: &mut dyn UsbTransport, device: &str) -> Result<Identity, DeviceError> {
    let request = VendorRequest {
        request: CMD_READ_SYSTEM_ID,
        value: 0,
        index: 0,
        length: 2,
    };
    let answer = transport
        .control_in(request, SYSTEM_ID_TIMEOUT)
        .map_err(|e| usb_error(device, "reading the system id (control request 0x72)", e))?;
    let Some(&byte) = answer.first() else {
        return Err(io_error(
            device,
            std::io::ErrorKind::InvalidData,
            "the system-id request (0x72) answered no bytes".into(),
        ));
    };
    let mut tz = Tz::new(transport);
    // Info frames are optional (a command the firmware does not know is absent, not an
    // error); silence or a disconnect is an error.
    let optional = |r: Result<u32, CommandError>| -> Result<Option<u32>, DeviceError> {
        match r {
            Ok(v) => Ok(Some(v)),
            Err(e)
                if matches!(
                    e.kind,
                    CommandErrorKind::Unknown | CommandErrorKind::Refused(_)
                ) =>
            {
                Ok(None)
            }
            Err(e) => Err(command_error(device, e)),
        }
    };
    let release_version =
        optional(tz.read_u32(prop::RELEASE_VERSION, &[], "release version (0x79)"))?;
    let build_date = optional(tz.read_u32(prop::BUILD_DATE, &[], "build date (0x7A)"))?;
    let devices = optional(tz.read_u32(prop::DEVICES, &[], "device count (0x10000)"))?;
    let strings = |r: Result<Vec<String>, CommandError>| match r {
        Ok(v) => Ok(v),
        Err(e)
            if matches!(
                e.kind,
                CommandErrorKind::Unknown | CommandErrorKind::Refused(_)
            ) =>
        {
            Ok(Vec::new())
        }
        Err(e) => Err(command_error(device, e)),
    };
    let compatible =
        strings(tz.read_strings(prop::DEVICE_COMPATIBLE, "device compatible (0x10003)"))?;
    let device_name = strings(tz.read_strings(prop::DEVICE_NAME, "device name (0x10001)"))?
        .into_iter()
        .next();
    let serial = tz.serial().map_err(|e| command_error(device, e))?;
    Ok(Identity {
        system: SystemId::from_byte(byte),
        serial,
        release_version,
        build_date,
        devices,
        device_name,
        compatible,
    })
}

/// How the driver sets the camera up at open (biases, ERC and the transfer ring are in
/// [`EventSettings`], changeable later through [`EventCamera::configure`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CameraOptions {
    pub settings: EventSettings,
    pub clock: ClockMode,
    pub roi: Option<Roi>,
    /// Trigger-in channels enabled at open (IMX636: Main = 0). The rig needs the GS strobe,
    /// and real cameras start with trigger-in off, so the default enables it.
    pub trigger_in: Vec<u8>,
}

impl Default for CameraOptions {
    fn default() -> Self {
        Self {
            settings: EventSettings::default(),
            clock: ClockMode::Internal,
            roi: None,
            trigger_in: vec![0],
        }
    }
}

/// How the stream ended, kept so every later call says the same.
#[derive(Clone, Debug)]
enum StreamEnd {
    Stopped,
    /// An emulated camera played its whole recording.
    RecordingOver,
    Disconnected(String),
    Failed(String),
}

/// An open Prophesee EVK4.
pub struct PropheseeCamera {
    info: EventCameraInfo,
    identity: Identity,
    transport: Box<dyn UsbTransport>,
    settings: EventSettings,
    clock: ClockMode,
    roi: Option<Roi>,
    channels: Vec<TriggerChannel>,
    trigger_enabled: bool,
    /// Factory byte of each adjustable bias ([`biases::adjustable`] order).
    factory: Vec<u8>,
    /// Byte last written to each adjustable bias.
    written: Vec<u8>,
    /// ERC events per period in force (`None`: off).
    erc: Option<u32>,
    stale_bytes: u64,
    ring: Option<Ring>,
    /// A packet held back while the overflow before it is reported.
    pending: Option<RawPacket>,
    end: Option<StreamEnd>,
    running: bool,
    closed: bool,
    stats: PacketStats,
}

impl std::fmt::Debug for PropheseeCamera {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PropheseeCamera")
            .field("info", &self.info)
            .field("running", &self.running)
            .field("stats", &self.stats)
            .finish()
    }
}

impl PropheseeCamera {
    /// Opens the camera on `transport` (`location` names it in messages until its serial is
    /// known) and configures it with `options`.
    pub fn open(
        mut transport: Box<dyn UsbTransport>,
        location: &str,
        options: CameraOptions,
    ) -> Result<Self, DeviceError> {
        let identity = identify(&mut *transport, location)?;
        let name = format!("EVK4 {}", identity.serial_string());
        match identity.system {
            SystemId::Evk4Imx636 => {}
            SystemId::Evk3HdGen41 => {
                return Err(DeviceError::Unsupported {
                    device: format!("{location} ({})", identity.system),
                    what: "streaming from the Gen4.1 sensor (only the IMX636 register \
                           sequences are implemented)"
                        .into(),
                })
            }
            other => {
                return Err(DeviceError::Unsupported {
                    device: location.to_string(),
                    what: format!("{other}: expected an EVK4 (system id 0x31)"),
                })
            }
        }
        if let Some(v) = identity
            .release_version
            .filter(|&v| v < MIN_RELEASE_VERSION)
        {
            return Err(DeviceError::Unsupported {
                device: name,
                what: format!(
                    "firmware release 0x{v:X} (0x{MIN_RELEASE_VERSION:X} or newer is needed; \
                     update it with Metavision's firmware updater)"
                ),
            });
        }
        let channels = vec![TriggerChannel {
            id: 0,
            name: "main".into(),
        }];
        let mut cam = Self {
            info: EventCameraInfo {
                name,
                model: identity.system.model().to_string(),
                serial: identity.serial_string(),
                geometry: IMX636_GEOMETRY,
                format: EventFormat::Evt3,
                system_id: Some(identity.system.byte() as u32),
                time_base_us: 0,
            },
            identity,
            transport,
            settings: EventSettings::default(),
            clock: options.clock,
            roi: None,
            channels,
            trigger_enabled: false,
            factory: Vec::new(),
            written: Vec::new(),
            erc: None,
            stale_bytes: 0,
            ring: None,
            pending: None,
            end: None,
            running: false,
            // Nothing to undo until the sequences below have run.
            closed: true,
            stats: PacketStats::default(),
        };
        // Refuse bad options before writing anything.
        let erc = cam.check_settings(&options.settings)?;
        cam.check_roi(options.roi)?;
        for &ch in &options.trigger_in {
            cam.check_channel(ch)?;
        }
        cam.check_chip()?;
        cam.closed = false;
        cam.run(&registers::issd_stop())?;
        cam.run(registers::ISSD_DESTROY)?;
        cam.run(registers::ISSD_INIT)?;
        cam.run(registers::FILTERS_BYPASSED)?;
        cam.run(&registers::erc_init(erc))?;
        cam.erc = erc;
        // After the reset: these are the chip's own trims, not a previous run's offsets.
        cam.factory = biases::adjustable()
            .map(|b| cam.read(b.register).map(|v| v as u8))
            .collect::<Result<_, _>>()?;
        let trigger = !options.trigger_in.is_empty();
        cam.run(&registers::trigger_in(trigger))?;
        cam.trigger_enabled = trigger;
        cam.drain()?;
        let serial = Tz::new(&mut *cam.transport)
            .serial()
            .map_err(|e| command_error(&cam.info.name, e))?;
        if serial != cam.identity.serial {
            return Err(io_error(
                &cam.info.name,
                std::io::ErrorKind::InvalidData,
                format!(
                    "the serial changed during open (now {})",
                    ids::format_serial(serial)
                ),
            ));
        }
        // Step 11, the full configuration.
        let bytes = cam.bias_bytes(&options.settings)?;
        cam.write_biases(&bytes, true)?;
        cam.run(&registers::roi(options.roi))?;
        cam.roi = options.roi;
        cam.run(&registers::pixel_masks_off())?;
        cam.settings = normalised(&options.settings);
        Ok(cam)
    }

    pub fn identity(&self) -> &Identity {
        &self.identity
    }

    /// Factory bytes of the adjustable biases, by name.
    pub fn factory_biases(&self) -> BTreeMap<&'static str, u8> {
        biases::adjustable()
            .zip(&self.factory)
            .map(|(b, &v)| (b.name, v))
            .collect()
    }

    /// The bias bytes in force, by name.
    pub fn bias_values(&self) -> BTreeMap<&'static str, u8> {
        biases::adjustable()
            .zip(&self.written)
            .map(|(b, &v)| (b.name, v))
            .collect()
    }

    /// Bytes of stale data drained at open.
    pub fn stale_bytes_drained(&self) -> u64 {
        self.stale_bytes
    }

    pub fn clock_mode(&self) -> ClockMode {
        self.clock
    }

    pub fn roi(&self) -> Option<Roi> {
        self.roi
    }

    /// Sets (or with `None` removes) the region of interest; allowed while streaming.
    pub fn set_roi(&mut self, roi: Option<Roi>) -> Result<(), DeviceError> {
        self.check_live()?;
        self.check_roi(roi)?;
        self.run(&registers::roi(roi))?;
        self.roi = roi;
        Ok(())
    }

    /// Transport-side counters of the current (or last) stream.
    pub fn ring_stats(&self) -> RingStats {
        self.ring.as_ref().map(Ring::stats).unwrap_or_default()
    }

    /// Stops the camera if it runs and shuts the sensor down (ISSD destroy), reporting errors
    /// that dropping would swallow.
    pub fn close(mut self) -> Result<(), DeviceError> {
        self.shutdown()
    }

    fn shutdown(&mut self) -> Result<(), DeviceError> {
        if self.closed {
            return Ok(());
        }
        let stopped = self.stop();
        self.closed = true;
        if matches!(self.end, Some(StreamEnd::Disconnected(_))) {
            return stopped;
        }
        // The factory trims back, so the next program to open the camera reads them.
        let factory = self.factory.clone();
        let restored = if factory.is_empty() {
            Ok(())
        } else {
            self.write_biases(&factory, true)
        };
        stopped.and(restored).and(self.run(registers::ISSD_DESTROY))
    }

    fn check_live(&self) -> Result<(), DeviceError> {
        match &self.end {
            Some(StreamEnd::Disconnected(reason)) => Err(DeviceError::Disconnected {
                device: self.info.name.clone(),
                reason: reason.clone(),
            }),
            _ if self.closed => Err(DeviceError::InvalidState {
                device: self.info.name.clone(),
                action: "use the camera",
                state: "closed",
            }),
            _ => Ok(()),
        }
    }

    fn check_chip(&mut self) -> Result<(), DeviceError> {
        let id = self.read(addr::CHIP_ID)?;
        let variant = self.read(addr::SENSOR_VARIANT)?;
        if id != registers::IMX636_CHIP_ID || variant & 3 != 0 {
            return Err(DeviceError::Unsupported {
                device: self.info.name.clone(),
                what: format!(
                    "a sensor with id 0x{id:08X} (0xF128 = 0x{variant:X}); the IMX636 has \
                     0x{:08X} with 0xF128 & 3 = 0",
                    registers::IMX636_CHIP_ID
                ),
            });
        }
        Ok(())
    }

    fn check_roi(&self, roi: Option<Roi>) -> Result<(), DeviceError> {
        let Some(r) = roi else { return Ok(()) };
        let g = self.info.geometry;
        if r.x0 > r.x1 || r.y0 > r.y1 || r.x1 >= g.width || r.y1 >= g.height {
            return Err(DeviceError::invalid_setting(
                &self.info.name,
                "roi",
                r,
                format!(
                    "expected X0,Y0,X1,Y1 with X0 ≤ X1 < {} and Y0 ≤ Y1 < {} (inclusive bounds)",
                    g.width, g.height
                ),
            ));
        }
        Ok(())
    }

    fn check_channel(&self, channel: u8) -> Result<(), DeviceError> {
        if self.channels.iter().any(|c| c.id == channel) {
            return Ok(());
        }
        let known: Vec<String> = self
            .channels
            .iter()
            .map(|c| format!("{} ({})", c.id, c.name))
            .collect();
        Err(DeviceError::invalid_setting(
            &self.info.name,
            "trigger channel",
            channel,
            format!("this camera has channel {}", known.join(", ")),
        ))
    }

    /// Checks `settings` without writing; returns the ERC events per period.
    fn check_settings(&self, settings: &EventSettings) -> Result<Option<u32>, DeviceError> {
        let t = &settings.transfer;
        t.check_positive(&self.info.name)?;
        if t.buffer_bytes > u32::MAX as usize / 2 {
            return Err(DeviceError::invalid_setting(
                &self.info.name,
                "transfer.buffer_bytes",
                t.buffer_bytes,
                "a transfer is at most 2 GiB",
            ));
        }
        t.check_unchanged_while_running(&self.info.name, &self.settings.transfer, self.running)?;
        biases::check_offsets(&settings.biases, settings.bias_range_check_bypass).map_err(
            |(name, offset, e)| {
                DeviceError::invalid_setting(
                    &self.info.name,
                    format!("bias {name}"),
                    offset,
                    e.to_string(),
                )
            },
        )?;
        match settings.event_rate_limit {
            None => Ok(None),
            Some(rate) => registers::erc_events_per_period(rate)
                .map(Some)
                .ok_or_else(|| {
                    let r = registers::erc_rate_range();
                    DeviceError::invalid_setting(
                        &self.info.name,
                        "event_rate_limit",
                        rate,
                        format!(
                            "the event-rate controller limits to {}..={} events/s (steps of {})",
                            r.start(),
                            r.end(),
                            r.start()
                        ),
                    )
                }),
        }
    }

    /// The byte of every adjustable bias for the offsets of `settings` (absent names: offset 0).
    fn bias_bytes(&self, settings: &EventSettings) -> Result<Vec<u8>, DeviceError> {
        let bypass = settings.bias_range_check_bypass;
        let by_name: BTreeMap<&str, i32> = settings
            .biases
            .iter()
            .filter_map(|(n, &o)| biases::find(n).map(|b| (b.name, o)))
            .collect();
        biases::adjustable()
            .zip(&self.factory)
            .map(|(b, &factory): (&BiasSpec, &u8)| {
                let offset = by_name.get(b.name).copied().unwrap_or(0);
                biases::apply_offset(b, factory, offset, bypass).map_err(|e| {
                    DeviceError::invalid_setting(
                        &self.info.name,
                        format!("bias {}", b.name),
                        offset,
                        e.to_string(),
                    )
                })
            })
            .collect()
    }

    /// Writes the biases whose byte changed (all of them with `all`).
    fn write_biases(&mut self, bytes: &[u8], all: bool) -> Result<(), DeviceError> {
        let writes: Vec<(u32, u8)> = biases::adjustable()
            .enumerate()
            .filter(|&(i, _)| all || self.written.get(i) != Some(&bytes[i]))
            .map(|(i, b)| (b.register, bytes[i]))
            .collect();
        self.run(&registers::bias_writes(&writes))?;
        self.written = bytes.to_vec();
        Ok(())
    }

    fn read(&mut self, register: u32) -> Result<u32, DeviceError> {
        Tz::new(&mut *self.transport)
            .read_register(register)
            .map_err(|e| command_error(&self.info.name, e))
    }

    /// Runs a register sequence; a field write reads the register first.
    fn run(&mut self, steps: &[Step]) -> Result<(), DeviceError> {
        for &step in steps {
            match step {
                Step::Write { addr, value } => self.write(addr, value)?,
                Step::Modify { addr, .. } => {
                    let old = self.read(addr)?;
                    let value = step.merged(old).expect("a field write has a value");
                    self.write(addr, value)?;
                }
                Step::Wait { .. } => self.transport.wait(step.duration()),
            }
        }
        Ok(())
    }

    fn write(&mut self, register: u32, value: u32) -> Result<(), DeviceError> {
        Tz::new(&mut *self.transport)
            .write_register(register, value)
            .map_err(|e| command_error(&self.info.name, e))
    }

    /// Reads and drops what the data endpoint still holds from before (§3 open order, step 9).
    fn drain(&mut self) -> Result<(), DeviceError> {
        for _ in 0..DRAIN_MAX_READS {
            match self
                .transport
                .bulk_in(EP_DATA_IN, DRAIN_READ_BYTES, DRAIN_TIMEOUT)
            {
                Ok(bytes) if bytes.is_empty() => return Ok(()),
                Ok(bytes) => self.stale_bytes += bytes.len() as u64,
                Err(UsbError::Timeout) => return Ok(()),
                Err(e) => return Err(usb_error(&self.info.name, "draining stale data", e)),
            }
        }
        Ok(())
    }

    fn overflow(&mut self, loss: Loss) -> DeviceError {
        self.stats
            .overflow(&self.info.name, loss.packets, loss.bytes)
    }

    fn end_error(&self, end: &StreamEnd) -> DeviceError {
        let device = self.info.name.clone();
        match end {
            StreamEnd::Stopped => DeviceError::InvalidState {
                device,
                action: "read packets",
                state: "stopped",
            },
            StreamEnd::RecordingOver => DeviceError::EndOfStream { device },
            StreamEnd::Disconnected(reason) => DeviceError::Disconnected {
                device,
                reason: reason.clone(),
            },
            StreamEnd::Failed(m) => io_error(&self.info.name, std::io::ErrorKind::Other, m.clone()),
        }
    }

    fn deliver(&mut self, packet: RawPacket) -> RawPacket {
        self.stats.count_packet(packet.host_ns, packet.data.len());
        packet
    }
}

/// Settings as they are kept: bias names in their short form.
fn normalised(s: &EventSettings) -> EventSettings {
    let mut s = s.clone();
    s.biases = s
        .biases
        .iter()
        .map(|(n, &o)| {
            (
                biases::find(n).map_or(n.as_str(), |b| b.name).to_string(),
                o,
            )
        })
        .collect();
    s
}

fn ring_config(t: &TransferSettings) -> RingConfig {
    RingConfig {
        in_flight: t.in_flight,
        ring_buffers: t.ring_buffers,
        buffer_bytes: t.buffer_bytes,
    }
}

impl Acquisition for PropheseeCamera {
    fn start(&mut self) -> Result<(), DeviceError> {
        self.check_live()?;
        if self.running {
            return Ok(());
        }
        // A new stream: what an earlier one left unread is dropped with its ring.
        self.ring = None;
        self.pending = None;
        self.end = None;
        let queue = self
            .transport
            .bulk_in_queue(EP_DATA_IN)
            .map_err(|e| usb_error(&self.info.name, "opening the data endpoint 0x81", e))?;
        let ring = Ring::start(queue, ring_config(&self.settings.transfer)).map_err(|e| {
            usb_error(
                &self.info.name,
                "starting the transfers (clear-halt, submit) on 0x81",
                e,
            )
        })?;
        self.ring = Some(ring);
        if let Err(e) = self.run(&registers::issd_start(self.clock)) {
            if let Some(r) = &mut self.ring {
                r.shutdown();
            }
            return Err(e);
        }
        self.running = true;
        Ok(())
    }

    fn stop(&mut self) -> Result<(), DeviceError> {
        if !self.running {
            return Ok(());
        }
        self.running = false;
        let result = if matches!(self.end, Some(StreamEnd::Disconnected(_))) {
            Ok(())
        } else {
            self.run(&registers::issd_stop())
        };
        if let Some(r) = &mut self.ring {
            r.shutdown();
        }
        result
    }

    fn is_running(&self) -> bool {
        self.running
    }
}

impl EventCamera for PropheseeCamera {
    fn info(&self) -> &EventCameraInfo {
        &self.info
    }

    fn configure(&mut self, settings: &EventSettings) -> Result<(), DeviceError> {
        self.check_live()?;
        let erc = self.check_settings(settings)?;
        let bytes = self.bias_bytes(settings)?;
        self.write_biases(&bytes, false)?;
        if erc != self.erc {
            self.run(&registers::erc_rate(erc))?;
            self.erc = erc;
        }
        self.settings = normalised(settings);
        Ok(())
    }

    fn settings(&self) -> &EventSettings {
        &self.settings
    }

    fn next_packet(&mut self, timeout: Duration) -> Result<RawPacket, DeviceError> {
        if let Some(p) = self.pending.take() {
            return Ok(self.deliver(p));
        }
        if let Some(end) = &self.end {
            return Err(self.end_error(end));
        }
        let Some(ring) = &self.ring else {
            return Err(DeviceError::InvalidState {
                device: self.info.name.clone(),
                action: "read packets",
                state: if self.closed { "closed" } else { "stopped" },
            });
        };
        match ring.recv(timeout) {
            Ok(RingItem::Packet {
                index,
                host_ns,
                data,
                lost_before,
            }) => {
                let packet = RawPacket {
                    index,
                    host_ns,
                    data,
                };
                match lost_before {
                    Some(loss) => {
                        self.pending = Some(packet);
                        Err(self.overflow(loss))
                    }
                    None => Ok(self.deliver(packet)),
                }
            }
            Ok(RingItem::End { lost_before, error }) => {
                let end = match error {
                    None => StreamEnd::Stopped,
                    Some(UsbError::EndOfStream) => StreamEnd::RecordingOver,
                    Some(UsbError::Disconnected) => {
                        self.running = false;
                        StreamEnd::Disconnected("the data transfer reported a disconnect".into())
                    }
                    Some(e) => StreamEnd::Failed(format!("data endpoint 0x81: {e}")),
                };
                self.end = Some(end.clone());
                match lost_before {
                    Some(loss) => Err(self.overflow(loss)),
                    None => Err(self.end_error(&end)),
                }
            }
            Err(RecvTimeoutError::Timeout) => {
                self.stats.timeouts += 1;
                Err(DeviceError::timeout(&self.info.name, timeout))
            }
            Err(RecvTimeoutError::Disconnected) => {
                let end = StreamEnd::Failed("the transfer thread ended without a reason".into());
                self.end = Some(end.clone());
                Err(self.end_error(&end))
            }
        }
    }

    fn stats(&self) -> PacketStats {
        self.stats
    }

    fn trigger_input(&mut self) -> Option<&mut dyn TriggerInput> {
        Some(self)
    }
}

impl TriggerInput for PropheseeCamera {
    fn channels(&self) -> &[TriggerChannel] {
        &self.channels
    }

    fn set_enabled(&mut self, channel: u8, enabled: bool) -> Result<(), DeviceError> {
        self.check_channel(channel)?;
        self.check_live()?;
        self.run(&registers::trigger_in(enabled))?;
        self.trigger_enabled = enabled;
        Ok(())
    }

    fn is_enabled(&self, channel: u8) -> bool {
        channel == 0 && self.trigger_enabled
    }
}

impl Drop for PropheseeCamera {
    fn drop(&mut self) {
        let _ = self.shutdown();
    }
}

/// A TZ command error as a device error: disconnects stay disconnects; silence is a timed-out
/// I/O error naming the command.
pub(crate) fn command_error(device: &str, e: CommandError) -> DeviceError {
    if e.is_disconnect() {
        return DeviceError::Disconnected {
            device: device.to_string(),
            reason: e.to_string(),
        };
    }
    let kind = match e.kind {
        CommandErrorKind::NoAnswer(_) => std::io::ErrorKind::TimedOut,
        CommandErrorKind::Malformed(_) => std::io::ErrorKind::InvalidData,
        _ => std::io::ErrorKind::Other,
    };
    io_error(device, kind, e.to_string())
}

pub(crate) fn usb_error(device: &str, doing: &str, e: UsbError) -> DeviceError {
    let kind = match e {
        UsbError::Disconnected => {
            return DeviceError::Disconnected {
                device: device.to_string(),
                reason: format!("{doing}: {e}"),
            }
        }
        UsbError::EndOfStream => {
            return DeviceError::EndOfStream {
                device: device.to_string(),
            }
        }
        UsbError::Timeout => std::io::ErrorKind::TimedOut,
        UsbError::PermissionDenied => std::io::ErrorKind::PermissionDenied,
        UsbError::NotFound(_) => std::io::ErrorKind::NotFound,
        _ => std::io::ErrorKind::Other,
    };
    io_error(device, kind, format!("{doing}: {e}"))
}

fn io_error(device: &str, kind: std::io::ErrorKind, message: String) -> DeviceError {
    DeviceError::Io {
        device: device.to_string(),
        error: std::io::Error::new(kind, message),
    }
}
