//! EVT 3.0: 16-bit words with vectorised CD events and a 24-bit sensor clock
//! (`../shared/reference/event-formats.md` §3).
mod decoder;
mod encoder;
mod run;
mod simd;
mod sse2;

pub use decoder::{Evt3Decoder, Evt3Path};
pub use encoder::{Evt3Encoder, MAX_GAP_US};

/// Word types (bits 15..12).
pub(crate) mod word {
    pub const ADDR_Y: u16 = 0x0;
    pub const ADDR_X: u16 = 0x2;
    pub const VECT_BASE_X: u16 = 0x3;
    pub const VECT_12: u16 = 0x4;
    pub const VECT_8: u16 = 0x5;
    pub const TIME_LOW: u16 = 0x6;
    pub const CONTINUED_4: u16 = 0x7;
    pub const TIME_HIGH: u16 = 0x8;
    pub const EXT_TRIGGER: u16 = 0xA;
    pub const OTHERS: u16 = 0xE;
    pub const CONTINUED_12: u16 = 0xF;
}

/// A backward TIME_HIGH step of at least this many units (of 4096 µs) is a 24-bit wrap (OpenEB).
pub(crate) const WRAP_THRESHOLD_HIGH: u32 = 2048;
/// Period of the 24-bit sensor clock.
pub(crate) const TIME_LOOP_US: i64 = 1 << 24;
