//! How Prophesee cameras identify themselves on USB (reference notes §1).
use std::fmt;

/// Command answers (bulk IN), §1 "USB interface".
pub const EP_ANSWER_IN: u8 = 0x82;
/// Commands (bulk OUT).
pub const EP_COMMAND_OUT: u8 = 0x02;
/// Event data (bulk IN).
pub const EP_DATA_IN: u8 = 0x81;
/// The vendor interface: class 0xFF, subclass 0x19, protocol 0.
pub const INTERFACE_CLASS: u8 = 0xFF;
pub const INTERFACE_SUBCLASS: u8 = 0x19;
/// OpenEB skips `set_alt_setting(0)` on firmware older than this `bcdDevice`.
pub const ALT_SETTING_MIN_BCD: u16 = 0x0307;
/// OpenEB refuses EVK3/EVK4 firmware with an older release version (TZ property 0x79).
pub const MIN_RELEASE_VERSION: u32 = 0x30800;

/// `CMD_READ_SYSTEM_ID`: the vendor control request whose first answer byte names the system.
pub const CMD_READ_SYSTEM_ID: u8 = 0x72;

/// What the system-ID byte says (§1 "System-ID query").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SystemId {
    /// `0x31` SYSTEM_EVK3_IMX636: EVK4 (and its clones).
    Evk4Imx636,
    /// `0x30` SYSTEM_EVK3_GEN41: EVK3 HD.
    Evk3HdGen41,
    /// `0x35` SYSTEM_EVK3_IMX646: SilkyEvCam HD Lite / Bothview.
    Imx646,
    Unknown(u8),
}

impl SystemId {
    pub fn from_byte(b: u8) -> Self {
        match b {
            0x31 => Self::Evk4Imx636,
            0x30 => Self::Evk3HdGen41,
            0x35 => Self::Imx646,
            other => Self::Unknown(other),
        }
    }

    pub fn byte(self) -> u8 {
        match self {
            Self::Evk4Imx636 => 0x31,
            Self::Evk3HdGen41 => 0x30,
            Self::Imx646 => 0x35,
            Self::Unknown(b) => b,
        }
    }

    /// The camera model for messages and manifests.
    pub fn model(self) -> &'static str {
        match self {
            Self::Evk4Imx636 => "Prophesee EVK4 (IMX636)",
            Self::Evk3HdGen41 => "Prophesee EVK3 HD (Gen4.1)",
            Self::Imx646 => "IMX646 camera (SilkyEvCam HD Lite)",
            Self::Unknown(_) => "unknown Prophesee system",
        }
    }
}

impl fmt::Display for SystemId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} (system id 0x{:02X})", self.model(), self.byte())
    }
}

/// A VID:PID this driver recognises (§1 table; the bootloader and flasher ids are left out:
/// they are not cameras).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct KnownId {
    pub vendor_id: u16,
    pub product_id: u16,
    pub name: &'static str,
    /// Whether this driver can stream from it (the IMX636 family); others are listed only.
    pub supported: bool,
}

pub const KNOWN_IDS: &[KnownId] = &[
    KnownId {
        vendor_id: 0x04B4,
        product_id: 0x00F5,
        name: "Prophesee EVK4",
        supported: true,
    },
    KnownId {
        vendor_id: 0x04B4,
        product_id: 0x00F4,
        name: "Prophesee EVK3 / EVK3 HD",
        supported: true,
    },
    KnownId {
        vendor_id: 0x31F7,
        product_id: 0x0003,
        name: "CenturyArks SilkyEvCam HD",
        supported: true,
    },
    KnownId {
        vendor_id: 0x31F7,
        product_id: 0x0004,
        name: "CenturyArks SilkyEvCam HD Lite / Bothview",
        supported: false,
    },
    KnownId {
        vendor_id: 0x31F7,
        product_id: 0x0002,
        name: "CenturyArks SilkyEvCam Gen3.1 VGA",
        supported: false,
    },
    KnownId {
        vendor_id: 0x1409,
        product_id: 0x8E00,
        name: "IDS uEye XCP-E UE-39B0XCP",
        supported: true,
    },
];

/// The entry for a VID:PID, if it is a camera we know.
pub fn known_id(vendor_id: u16, product_id: u16) -> Option<&'static KnownId> {
    KNOWN_IDS
        .iter()
        .find(|k| k.vendor_id == vendor_id && k.product_id == product_id)
}

/// The serial as hex, at least 8 digits (OpenEB: `setw(8)` hex of the 64-bit value, so a
/// serial above 32 bits prints all its digits; lookups ignore case).
pub fn format_serial(serial: u64) -> String {
    format!("{serial:08X}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_round_trip_and_name_the_evk4() {
        for b in [0x30, 0x31, 0x35, 0x07] {
            assert_eq!(SystemId::from_byte(b).byte(), b);
        }
        assert_eq!(SystemId::from_byte(0x31), SystemId::Evk4Imx636);
        assert_eq!(known_id(0x04B4, 0x00F5).unwrap().name, "Prophesee EVK4");
        assert!(
            known_id(0x04B4, 0x00F3).is_none(),
            "the bootloader is no camera"
        );
        assert_eq!(format_serial(0xAB12), "0000AB12");
    }
}
