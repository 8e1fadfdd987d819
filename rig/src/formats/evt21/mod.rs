//! EVT 2.1: 64-bit words; a CD word is a 32-pixel vector (`../shared/reference/event-formats.md`
//! §2). Each 64-bit word is a header half (type, ts6, x, y — laid out like an EVT 2.0 word) and a
//! 32-bit valid mask. The byte order of the two halves depends on the sensor: "little" (GenX320:
//! mask first) or "legacy" (IMX636/EVK4: header first).
mod decoder;
mod encoder;

pub use decoder::Evt21Decoder;
pub use encoder::Evt21Encoder;

/// Splits a 64-bit word from the stream into (header half, mask half).
#[inline(always)]
pub(crate) fn halves(bytes: [u8; 8], legacy: bool) -> (u32, u32) {
    let first = u32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]);
    let second = u32::from_le_bytes([bytes[4], bytes[5], bytes[6], bytes[7]]);
    if legacy {
        (first, second)
    } else {
        (second, first)
    }
}

/// Lays out (header half, mask half) as the 8 stream bytes.
#[inline(always)]
pub(crate) fn to_bytes(header: u32, mask: u32, legacy: bool) -> [u8; 8] {
    let (first, second) = if legacy {
        (header, mask)
    } else {
        (mask, header)
    };
    let mut out = [0; 8];
    out[..4].copy_from_slice(&first.to_le_bytes());
    out[4..].copy_from_slice(&second.to_le_bytes());
    out
}
