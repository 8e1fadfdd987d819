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
    pub const OTHERS: u32 = 0xE;
    pub const CONTINUED: u32 = 0xF;
}

/// Handles the EVT 2.x words other than CD and TIME_HIGH (the same in EVT 2.0 and the header
/// half of EVT 2.1): triggers are decoded, the rest skipped and counted.
#[inline(always)]
pub(crate) fn other_word(
    kind: u32,
    head: u32,
    clock: &mut Evt2Clock,
    stats: &mut crate::formats::common::DecodeStats,
    triggers: &mut Vec<crate::events::TriggerEvent>,
) {
    match kind {
        word::EXT_TRIGGER => {
            let t = clock.event_time((head >> 22) & 0x3F, stats);
            triggers.push(crate::events::TriggerEvent {
                t,
                channel: ((head >> 8) & 0x1F) as u8,
                rising: head & 1 != 0,
            });
            stats.trigger_events += 1;
        }
        word::OTHERS => stats.others_words += 1,
        word::CONTINUED => stats.continued_words += 1,
        // IMU and the types the format leaves unused.
        _ => stats.unused_type_words += 1,
    }
}

/// Largest time a TIME_HIGH can express: `((1 << 28) − 1) << 6` µs.
pub(crate) const MAX_TIMESTAMP_US: i64 = ((1 << 28) - 1) << 6;
/// Period of the 34-bit clock.
pub(crate) const TIME_LOOP_US: i64 = MAX_TIMESTAMP_US + 64;
/// A backward TIME_HIGH step within this many µs of a full period is a wrap (OpenEB).
pub(crate) const LOOP_THRESHOLD_US: i64 = 10_000;
