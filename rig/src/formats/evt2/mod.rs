//! EVT 2.0: 32-bit words, one CD event per word, 34-bit time (`TIME_HIGH << 6 | ts6`)
//! (`../shared/reference/event-formats.md` §1).
mod clock;
mod decoder;
mod encoder;

pub(crate) use clock::Evt2Clock;
pub use decoder::Evt2Decoder;
pub use encoder::Evt2Encoder;
pub(crate) use encoder::Evt2TimeEncoder;

/// Word types (bits 31..28), shared with EVT 2.1.
pub(crate) mod word {
    pub const CD_OFF: u32 = 0x0;
    pub const CD_ON: u32 = 0x1;
    pub const TIME_HIGH: u32 = 0x8;
    pub const EXT_TRIGGER: u32 = 0xA;
    pub const IMU: u32 = 0xD;
    pub const OTHERS: u32 = 0xE;
    pub const CONTINUED: u32 = 0xF;
}

/// Largest time a TIME_HIGH can express: `((1 << 28) − 1) << 6` µs.
pub(crate) const MAX_TIMESTAMP_US: i64 = ((1 << 28) - 1) << 6;
/// Period of the 34-bit clock.
pub(crate) const TIME_LOOP_US: i64 = MAX_TIMESTAMP_US + 64;
/// A backward TIME_HIGH step within this many µs of a full period is a wrap (OpenEB).
pub(crate) const LOOP_THRESHOLD_US: i64 = 10_000;
