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

/// What the EVT 2.0 and 2.1 decoders share: the geometry events must fit, the clock, the
/// counters, and the carried bytes of a word split between calls (`N`-byte words).
pub(crate) struct Evt2State<const N: usize> {
    pub width: u32,
    pub height: u32,
    pub clock: Evt2Clock,
    /// A TIME_HIGH has arrived since the start or the last reset.
    pub time_known: bool,
    pub stats: crate::formats::common::DecodeStats,
    pub carry: crate::formats::carry::WordCarry<N>,
}

impl<const N: usize> Evt2State<N> {
    /// Without a geometry, events are bounded by the 11-bit addresses only.
    pub fn new(
        geometry: Option<crate::events::Geometry>,
        policy: crate::formats::common::TimePolicy,
    ) -> Self {
        let (width, height) = geometry.map_or((2048, 2048), |g| (g.width as u32, g.height as u32));
        Self {
            width,
            height,
            clock: Evt2Clock::new(policy),
            time_known: false,
            stats: Default::default(),
            carry: Default::default(),
        }
    }

    /// The time part of a word of `kind` (`head`: its 32-bit head): a TIME_HIGH sets the clock;
    /// before the first one, the word (and the `cd_events()` CD events it holds) is counted and
    /// skipped. Returns whether the word is still to be decoded.
    #[inline(always)]
    pub fn timed(&mut self, kind: u32, head: u32, cd_events: impl FnOnce() -> u64) -> bool {
        if kind == word::TIME_HIGH {
            self.clock.time_high(head & 0x0FFF_FFFF, &mut self.stats);
            self.time_known = true;
            return false;
        }
        if !self.time_known {
            self.stats.words_before_time += 1;
            if kind <= word::CD_ON {
                self.stats.events_before_time += cd_events();
            }
            return false;
        }
        true
    }

    /// `StreamDecoder::finish`.
    pub fn finish(&mut self) {
        self.carry.finish(&mut self.stats);
    }

    /// `StreamDecoder::reset_state`: words before the next TIME_HIGH have no time.
    pub fn reset(&mut self) {
        self.time_known = false;
        self.carry.clear();
    }
}

/// The [`StreamDecoder`](crate::formats::StreamDecoder) methods an EVT 2.x decoder leaves to
/// its [`Evt2State`] in `s`.
macro_rules! delegate_to_evt2_state {
    () => {
        fn finish(&mut self) {
            self.s.finish();
        }

        fn stats(&self) -> &DecodeStats {
            &self.s.stats
        }

        fn reset_state(&mut self) {
            self.s.reset();
        }
    };
}
pub(crate) use delegate_to_evt2_state;

/// Largest time a TIME_HIGH can express: `((1 << 28) − 1) << 6` µs.
pub(crate) const MAX_TIMESTAMP_US: i64 = ((1 << 28) - 1) << 6;
/// Period of the 34-bit clock.
pub(crate) const TIME_LOOP_US: i64 = MAX_TIMESTAMP_US + 64;
/// A backward TIME_HIGH step within this many µs of a full period is a wrap (OpenEB).
pub(crate) const LOOP_THRESHOLD_US: i64 = 10_000;
