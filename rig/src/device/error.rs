//! The one error type of every device: what a recorder must tell apart to keep going or stop.
use std::time::Duration;

use crate::formats::FormatError;

/// Why a device call failed.
///
/// [`DeviceError::Timeout`] and [`DeviceError::Overflow`] are part of normal streaming (see
/// [`DeviceError::is_recoverable`]): the stream goes on after them. Every variant names the
/// device, so a message from a rig with two cameras says which one failed.
#[derive(Debug, thiserror::Error)]
pub enum DeviceError {
    /// Nothing arrived within the time the caller was willing to wait.
    #[error("{device}: nothing arrived within {} ms", waited.as_millis())]
    Timeout { device: String, waited: Duration },
    /// The device is gone (unplugged, USB reset, cable fault). Every later call fails too.
    #[error("{device}: disconnected: {reason}")]
    Disconnected { device: String, reason: String },
    /// Data was lost between the previous packet and the next one: the transfer ring was full,
    /// transfers failed, or a transfer ended short. Returned once, in stream order, where the
    /// loss happened; the bytes after it do not continue the bytes before it, so a decoder must
    /// forget its state ([`crate::formats::StreamDecoder::reset_state`]).
    #[error("{device}: overflow: {lost_packets} packet(s) and {} lost before the next packet", fmt_bytes(*lost_bytes))]
    Overflow {
        device: String,
        lost_packets: u64,
        /// Bytes lost, where the transport knows it.
        lost_bytes: Option<u64>,
    },
    /// The source has no more data. Only replays end; a live camera never returns this.
    #[error("{device}: end of stream")]
    EndOfStream { device: String },
    /// A setting was refused: names the setting and the value.
    #[error("{device}: setting `{field}` = {value}: {reason}")]
    InvalidSetting {
        device: String,
        field: String,
        value: String,
        reason: String,
    },
    /// The call does not fit the device's state (e.g. configure while streaming).
    #[error("{device}: cannot {action} while {state}")]
    InvalidState {
        device: String,
        action: &'static str,
        state: &'static str,
    },
    /// The device lacks a feature the call needs.
    #[error("{device}: {what} is not supported")]
    Unsupported { device: String, what: String },
    /// The operating system refused an operation on the device.
    #[error("{device}: {error}")]
    Io {
        device: String,
        /// Part of the message, deliberately not a `source()` (a printed chain would repeat it).
        error: std::io::Error,
    },
    /// The data a replayed device reads is broken (the error names file, offset, field, value).
    #[error("{device}: {error}")]
    Data {
        device: String,
        /// Part of the message, deliberately not a `source()`.
        error: Box<FormatError>,
    },
}

fn fmt_bytes(bytes: Option<u64>) -> String {
    bytes.map_or_else(
        || "an unknown number of bytes".to_string(),
        |b| format!("{b} bytes"),
    )
}

impl DeviceError {
    /// The stream goes on after this error: wait again (timeout) or count the loss and reset
    /// the decoder (overflow).
    pub fn is_recoverable(&self) -> bool {
        matches!(self, Self::Timeout { .. } | Self::Overflow { .. })
    }

    /// The device the error is about.
    pub fn device(&self) -> &str {
        match self {
            Self::Timeout { device, .. }
            | Self::Disconnected { device, .. }
            | Self::Overflow { device, .. }
            | Self::EndOfStream { device }
            | Self::InvalidSetting { device, .. }
            | Self::InvalidState { device, .. }
            | Self::Unsupported { device, .. }
            | Self::Io { device, .. }
            | Self::Data { device, .. } => device,
        }
    }

    /// Shorthand for [`DeviceError::Timeout`].
    pub fn timeout(device: &str, waited: Duration) -> Self {
        Self::Timeout {
            device: device.to_string(),
            waited,
        }
    }

    /// Shorthand for [`DeviceError::Data`].
    pub fn data(device: &str, source: FormatError) -> Self {
        Self::Data {
            device: device.to_string(),
            error: Box::new(source),
        }
    }

    /// Shorthand for [`DeviceError::InvalidSetting`].
    pub fn invalid_setting(
        device: &str,
        field: impl Into<String>,
        value: impl ToString,
        reason: impl Into<String>,
    ) -> Self {
        Self::InvalidSetting {
            device: device.to_string(),
            field: field.into(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_device_and_value() {
        let e = DeviceError::invalid_setting("cam0", "exposure_us", -3, "must be positive");
        assert_eq!(
            e.to_string(),
            "cam0: setting `exposure_us` = -3: must be positive"
        );
        assert!(!e.is_recoverable());
        let e = DeviceError::Overflow {
            device: "evk4".into(),
            lost_packets: 2,
            lost_bytes: Some(100),
        };
        assert!(e.is_recoverable());
        assert!(e.to_string().contains("2 packet(s) and 100 bytes"), "{e}");
        assert_eq!(e.device(), "evk4");
    }
}
