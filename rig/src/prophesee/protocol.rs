//! Treuzell ("TZ") command framing (reference notes §2): every command after the system-ID
//! request is one bulk OUT frame on 0x02 answered by exactly one bulk IN frame on 0x82.
//!
//! Frames are `u32 property | u32 payload_size | payload`, little-endian. The answer echoes the
//! property, or sets [`TZ_FAILURE_FLAG`] on failure (a bare `0x80000000` means "unknown
//! command"). Both the driver ([`Tz`]) and the emulated camera (which parses commands and
//! builds answers with the same functions) use this module, so the two cannot drift apart on
//! the byte layout, and the tests check the layout against the notes' literal bytes.
use std::time::Duration;

use super::ids::{EP_ANSWER_IN, EP_COMMAND_OUT};
use super::transport::{UsbError, UsbTransport};

/// OR-ed into a property to write it.
pub const TZ_WRITE_FLAG: u32 = 0x4000_0000;
/// Set in an answer's property when the command failed.
pub const TZ_FAILURE_FLAG: u32 = 0x8000_0000;
/// The longest answer a device sends (`TZ_MAX_ANSWER_SIZE`).
pub const TZ_MAX_ANSWER_SIZE: usize = 1024;

/// TZ properties (§2 table).
pub mod prop {
    pub const FPGA_STATE: u32 = 0x71;
    pub const SERIAL: u32 = 0x72;
    pub const RELEASE_VERSION: u32 = 0x79;
    pub const BUILD_DATE: u32 = 0x7A;
    pub const DEVICES: u32 = 0x10000;
    pub const DEVICE_NAME: u32 = 0x10001;
    pub const DEVICE_IF_FREQ: u32 = 0x10002;
    pub const DEVICE_COMPATIBLE: u32 = 0x10003;
    pub const DEVICE_ENABLE: u32 = 0x10010;
    pub const DEVICE_REG32: u32 = 0x10102;
    pub const DEVICE_STREAM: u32 = 0x10200;
    pub const DEVICE_OUTPUT_FORMAT: u32 = 0x10201;
}

/// OpenEB's OUT timeout; the answer timeout is neuromorphic-drivers' 1 s (OpenEB waits 10 s,
/// which only delays the error when a device stops answering).
pub const COMMAND_TIMEOUT: Duration = Duration::from_millis(1000);
pub const ANSWER_TIMEOUT: Duration = Duration::from_millis(1000);

/// The sensor's device index in REG32 frames (one sensor per board).
pub const SENSOR_DEVICE: u32 = 0;

/// A decoded frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Frame<'a> {
    pub property: u32,
    pub payload: &'a [u8],
}

/// `property | payload_size | payload`.
pub fn encode(property: u32, payload: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(8 + payload.len());
    out.extend_from_slice(&property.to_le_bytes());
    out.extend_from_slice(&(payload.len() as u32).to_le_bytes());
    out.extend_from_slice(payload);
    out
}

/// `encode` with a payload of u32 words.
pub fn encode_words(property: u32, words: &[u32]) -> Vec<u8> {
    let payload: Vec<u8> = words.iter().flat_map(|w| w.to_le_bytes()).collect();
    encode(property, &payload)
}

/// A register write (§2 "Register write"): REG32 | WRITE, `{device, addr, values…}`; several
/// values write consecutive registers.
pub fn register_write(addr: u32, values: &[u32]) -> Vec<u8> {
    let mut words = vec![SENSOR_DEVICE, addr];
    words.extend_from_slice(values);
    encode_words(prop::DEVICE_REG32 | TZ_WRITE_FLAG, &words)
}

/// A register read of `count` consecutive registers (§2 "Register read").
pub fn register_read(addr: u32, count: u32) -> Vec<u8> {
    encode_words(prop::DEVICE_REG32, &[SENSOR_DEVICE, addr, count])
}

/// Why a frame does not parse.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    #[error("{0} bytes is shorter than a frame header (8)")]
    Short(usize),
    #[error("payload_size {size} does not match the {len} bytes received (expected len − 8)")]
    SizeMismatch { size: u32, len: usize },
}

/// Parses one frame; the payload size must equal the frame length − 8.
pub fn parse(bytes: &[u8]) -> Result<Frame<'_>, FrameError> {
    if bytes.len() < 8 {
        return Err(FrameError::Short(bytes.len()));
    }
    let property = le32(bytes, 0);
    let size = le32(bytes, 4);
    if size as usize != bytes.len() - 8 {
        return Err(FrameError::SizeMismatch {
            size,
            len: bytes.len(),
        });
    }
    Ok(Frame {
        property,
        payload: &bytes[8..],
    })
}

/// The u32 at byte `at` (LE); the caller checked the length.
pub fn le32(bytes: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]])
}

/// The u32 words of a payload (a trailing partial word is ignored).
pub fn words(payload: &[u8]) -> Vec<u32> {
    payload.chunks_exact(4).map(|c| le32(c, 0)).collect()
}

/// Why a command failed, with the command it was.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{command}: {kind}")]
pub struct CommandError {
    /// What was sent, e.g. "register write 0x9028 = 0x00000002".
    pub command: String,
    pub kind: CommandErrorKind,
}

#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum CommandErrorKind {
    #[error("sending failed: {0}")]
    Send(UsbError),
    #[error("no answer within {} ms (the device did not acknowledge)", .0.as_millis())]
    NoAnswer(Duration),
    #[error("reading the answer failed: {0}")]
    Receive(UsbError),
    #[error("the device does not know this command (answer 0x80000000)")]
    Unknown,
    #[error("the device refused it (answer property 0x{0:08X})")]
    Refused(u32),
    #[error("malformed answer: {0}")]
    Malformed(String),
}

impl CommandError {
    /// The device is gone (so the caller reports a disconnect, not a protocol error).
    pub fn is_disconnect(&self) -> bool {
        matches!(
            self.kind,
            CommandErrorKind::Send(UsbError::Disconnected)
                | CommandErrorKind::Receive(UsbError::Disconnected)
        )
    }
}

/// The TZ client: one OUT frame, then its one answer. Owning `&mut` of the transport keeps
/// every OUT/IN pair together (OpenEB needs a mutex for the same reason).
pub struct Tz<'a> {
    transport: &'a mut dyn UsbTransport,
}

impl<'a> Tz<'a> {
    pub fn new(transport: &'a mut dyn UsbTransport) -> Self {
        Self { transport }
    }

    /// Sends `property` with `payload` and returns the answer's payload, checked: it echoes
    /// the property and its size is consistent.
    pub fn request(
        &mut self,
        property: u32,
        payload: &[u8],
        command: impl Fn() -> String,
    ) -> Result<Vec<u8>, CommandError> {
        let frame = encode(property, payload);
        self.exchange(&frame, property, command)
    }

    fn exchange(
        &mut self,
        frame: &[u8],
        property: u32,
        command: impl Fn() -> String,
    ) -> Result<Vec<u8>, CommandError> {
        let fail = |kind| CommandError {
            command: command(),
            kind,
        };
        self.transport
            .bulk_out(EP_COMMAND_OUT, frame, COMMAND_TIMEOUT)
            .map_err(|e| fail(CommandErrorKind::Send(e)))?;
        let answer = match self
            .transport
            .bulk_in(EP_ANSWER_IN, TZ_MAX_ANSWER_SIZE, ANSWER_TIMEOUT)
        {
            Ok(a) => a,
            Err(UsbError::Timeout) => return Err(fail(CommandErrorKind::NoAnswer(ANSWER_TIMEOUT))),
            Err(e) => return Err(fail(CommandErrorKind::Receive(e))),
        };
        let parsed =
            parse(&answer).map_err(|e| fail(CommandErrorKind::Malformed(e.to_string())))?;
        if parsed.property == TZ_FAILURE_FLAG {
            return Err(fail(CommandErrorKind::Unknown));
        }
        if parsed.property == property | TZ_FAILURE_FLAG {
            return Err(fail(CommandErrorKind::Refused(parsed.property)));
        }
        if parsed.property != property {
            return Err(fail(CommandErrorKind::Malformed(format!(
                "answer property 0x{:08X} does not echo 0x{property:08X}",
                parsed.property
            ))));
        }
        Ok(parsed.payload.to_vec())
    }

    /// Writes one register; the answer must echo the device and the address.
    pub fn write_register(&mut self, addr: u32, value: u32) -> Result<(), CommandError> {
        let frame = register_write(addr, &[value]);
        let property = prop::DEVICE_REG32 | TZ_WRITE_FLAG;
        let describe = || format!("register write 0x{addr:04X} = 0x{value:08X}");
        let payload = self.exchange(&frame, property, describe)?;
        check_echo(&payload, addr).map_err(|m| CommandError {
            command: describe(),
            kind: CommandErrorKind::Malformed(m),
        })
    }

    /// Reads one register.
    pub fn read_register(&mut self, addr: u32) -> Result<u32, CommandError> {
        let frame = register_read(addr, 1);
        let describe = || format!("register read 0x{addr:04X}");
        let payload = self.exchange(&frame, prop::DEVICE_REG32, describe)?;
        let malformed = |m: String| CommandError {
            command: describe(),
            kind: CommandErrorKind::Malformed(m),
        };
        check_echo(&payload, addr).map_err(malformed)?;
        if payload.len() < 12 {
            return Err(malformed(format!(
                "{} payload bytes, expected 12 (device, address, value)",
                payload.len()
            )));
        }
        Ok(le32(&payload, 8))
    }

    /// The serial (§1 "Serial"): TZ property 0x72 with no payload. As OpenEB reads it
    /// (`TzLibUSBBoardCommand::get_serial`): a 64-bit LE value where the answer carries 8
    /// bytes, else the 32-bit one of older firmware (the notes quote only bytes 8..11).
    pub fn serial(&mut self) -> Result<u64, CommandError> {
        let payload = self.request(prop::SERIAL, &[], || "serial number (0x72)".into())?;
        match payload.len() {
            n if n >= 8 => Ok(u64::from(le32(&payload, 0)) | u64::from(le32(&payload, 4)) << 32),
            n if n >= 4 => Ok(u64::from(le32(&payload, 0))),
            n => Err(CommandError {
                command: "serial number (0x72)".into(),
                kind: CommandErrorKind::Malformed(format!("{n} payload bytes")),
            }),
        }
    }

    /// A property whose answer is one u32 (release version, build date, device count).
    pub fn read_u32(
        &mut self,
        property: u32,
        payload: &[u8],
        what: &str,
    ) -> Result<u32, CommandError> {
        let answer = self.request(property, payload, || what.to_string())?;
        if answer.len() < 4 {
            return Err(CommandError {
                command: what.to_string(),
                kind: CommandErrorKind::Malformed(format!("{} payload bytes", answer.len())),
            });
        }
        Ok(le32(&answer, 0))
    }

    /// A property of device 0 whose answer is NUL-separated strings (name, compatible).
    pub fn read_strings(&mut self, property: u32, what: &str) -> Result<Vec<String>, CommandError> {
        let answer = self.request(property, &SENSOR_DEVICE.to_le_bytes(), || what.to_string())?;
        Ok(answer
            .split(|&b| b == 0)
            .filter(|s| !s.is_empty())
            .map(|s| String::from_utf8_lossy(s).into_owned())
            .collect())
    }
}

/// A REG32 answer starts with `{device, addr}`.
fn check_echo(payload: &[u8], addr: u32) -> Result<(), String> {
    if payload.len() < 8 {
        return Err(format!(
            "{} payload bytes, expected at least 8",
            payload.len()
        ));
    }
    let (dev, echoed) = (le32(payload, 0), le32(payload, 4));
    if dev != SENSOR_DEVICE || echoed != addr {
        return Err(format!(
            "the answer names device {dev} register 0x{echoed:04X}, not device {SENSOR_DEVICE} register 0x{addr:04X}"
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_match_the_notes_bytes() {
        // §2: `02 01 01 40 | 0C 00 00 00 | 00 00 00 00 | addr | value`.
        assert_eq!(
            register_write(0x9028, &[2]),
            [0x02, 0x01, 0x01, 0x40, 0x0C, 0, 0, 0, 0, 0, 0, 0, 0x28, 0x90, 0, 0, 2, 0, 0, 0]
        );
        // `02 01 01 00 | 0C 00 00 00 | 00 00 00 00 | addr | 01 00 00 00`.
        assert_eq!(
            register_read(0x0014, 1),
            [0x02, 0x01, 0x01, 0x00, 0x0C, 0, 0, 0, 0, 0, 0, 0, 0x14, 0, 0, 0, 1, 0, 0, 0]
        );
        // §1 "Serial": `72 00 00 00 00 00 00 00`.
        assert_eq!(encode(prop::SERIAL, &[]), [0x72, 0, 0, 0, 0, 0, 0, 0]);
        // §2 "Info frames": devices `00 00 01 00`, size 0.
        assert_eq!(encode(prop::DEVICES, &[]), [0, 0, 1, 0, 0, 0, 0, 0]);
    }

    #[test]
    fn parse_checks_the_size() {
        let f = encode(0x79, &[1, 2, 3, 4]);
        assert_eq!(
            parse(&f).unwrap(),
            Frame {
                property: 0x79,
                payload: &[1, 2, 3, 4]
            }
        );
        assert_eq!(parse(&f[..5]), Err(FrameError::Short(5)));
        assert_eq!(
            parse(&f[..10]),
            Err(FrameError::SizeMismatch { size: 4, len: 10 })
        );
        assert_eq!(words(&[1, 0, 0, 0, 2, 0, 0, 0, 9]), vec![1, 2]);
    }
}
