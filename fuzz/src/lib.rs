//! The properties every fuzz target asserts, shared by `fuzz_targets/*.rs`.
//!
//! Input layout: byte 0 picks the geometry (bits 0..=2) and, for EVT 2.1, the byte order
//! (bit 3); bytes 0 and 1 seed the random split points; the rest is the stream. For every input:
//! - decoding the stream whole, in 1-byte pieces and in pieces cut at pseudo-random points gives
//!   identical events, triggers and counters;
//! - `cd_events` / `trigger_events` match what was returned, every whole word and every trailing
//!   byte is counted;
//! - times never decrease under `TimePolicy::Monotonic`;
//! - `TimePolicy::Raw` returns the same pixels, triggers and counters, with times at or below the
//!   monotonic ones (identical when no regression was counted);
//! - every event lies inside the geometry (the 2048 × 2048 address space without one);
//! - EVT 3.0: the block decoders (AVX-512 where the CPU has it, SSE2) and the per-word decoder
//!   (`with_path(Evt3Path::PerWord)`) agree exactly.
use evshutter_rig::formats::evt2::Evt2Decoder;
use evshutter_rig::formats::evt21::Evt21Decoder;
use evshutter_rig::formats::evt3::{Evt3Decoder, Evt3Path};
use evshutter_rig::formats::{DecodeStats, StreamDecoder, TimePolicy};
use evshutter_rig::rng::SplitMix64;
use evshutter_rig::{EventBuffer, Geometry, TriggerEvent};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Codec {
    Evt3,
    Evt2,
    /// Byte order from the input's first byte.
    Evt21,
}

const GEOMETRIES: [Option<Geometry>; 8] = [
    None,
    Some(Geometry::new(1280, 720)),
    Some(Geometry::new(640, 480)),
    Some(Geometry::new(320, 320)),
    Some(Geometry::new(1, 1)),
    Some(Geometry::new(2048, 2048)),
    Some(Geometry::new(17, 5)),
    Some(Geometry::new(100, 2000)),
];

#[derive(Debug, PartialEq, Eq)]
struct Decoded {
    events: EventBuffer,
    triggers: Vec<TriggerEvent>,
    stats: DecodeStats,
}

struct Setup {
    codec: Codec,
    legacy: bool,
    geometry: Option<Geometry>,
    policy: TimePolicy,
}

impl Setup {
    fn decoder(&self) -> Box<dyn StreamDecoder> {
        match self.codec {
            Codec::Evt3 => Box::new(Evt3Decoder::new(self.geometry, self.policy)),
            Codec::Evt2 => Box::new(Evt2Decoder::new(self.geometry, self.policy)),
            Codec::Evt21 => Box::new(Evt21Decoder::new(self.geometry, self.policy, self.legacy)),
        }
    }

    fn word_bytes(&self) -> usize {
        match self.codec {
            Codec::Evt3 => 2,
            Codec::Evt2 => 4,
            Codec::Evt21 => 8,
        }
    }

    /// Decodes `stream` in the pieces `pieces` yields (sizes; 0 = an empty piece).
    fn decode(&self, stream: &[u8], mut pieces: impl FnMut() -> usize) -> Decoded {
        let mut decoder = self.decoder();
        let mut events = EventBuffer::new();
        let mut triggers = Vec::new();
        let mut rest = stream;
        while !rest.is_empty() {
            let n = pieces().min(rest.len());
            let (piece, tail) = rest.split_at(n);
            decoder.decode(piece, &mut events, &mut triggers);
            rest = tail;
        }
        decoder.finish();
        Decoded {
            events,
            triggers,
            stats: decoder.stats().clone(),
        }
    }
}

fn check_one(setup: &Setup, stream: &[u8], d: &Decoded) {
    let s = &d.stats;
    assert_eq!(s.cd_events, d.events.len() as u64);
    assert_eq!(s.trigger_events, d.triggers.len() as u64);
    let word = setup.word_bytes();
    assert_eq!(s.words, (stream.len() / word) as u64);
    assert_eq!(s.trailing_bytes, (stream.len() % word) as u64);
    d.events.check_consistent().unwrap();
    let g = setup.geometry.unwrap_or(Geometry::new(2048, 2048));
    for i in 0..d.events.len() {
        assert!(
            g.contains(d.events.x[i], d.events.y[i]),
            "event {i} at ({}, {}) outside {g}",
            d.events.x[i],
            d.events.y[i]
        );
    }
}

/// Asserts every property on one fuzz input.
pub fn check(codec: Codec, data: &[u8]) {
    let (control, stream) = data.split_at(data.len().min(2));
    let c0 = control.first().copied().unwrap_or(0);
    let c1 = control.get(1).copied().unwrap_or(0);
    let mut setup = Setup {
        codec,
        legacy: c0 & 0x08 != 0,
        geometry: GEOMETRIES[(c0 & 0x07) as usize],
        policy: TimePolicy::Monotonic,
    };

    let whole = setup.decode(stream, || usize::MAX);
    check_one(&setup, stream, &whole);
    assert_eq!(
        whole.events.as_slice().first_unsorted(),
        None,
        "time went back"
    );
    assert!(whole.triggers.windows(2).all(|w| w[0].t <= w[1].t));

    let bytewise = setup.decode(stream, || 1);
    assert!(bytewise == whole, "1-byte pieces decode differently");
    // Deterministic split points from the input's control bytes.
    let mut rng = SplitMix64::new((c0 as u64) << 8 | c1 as u64);
    let max_piece = 1 + (c1 as usize % 64);
    let split = setup.decode(stream, || rng.below(max_piece as u64 + 1) as usize);
    assert!(split == whole, "random pieces decode differently");

    if codec == Codec::Evt3 {
        // The block decoders (AVX-512 where the CPU has it, SSE2) and the per-word decoder
        // agree exactly.
        for path in [Evt3Path::PerWord, Evt3Path::Sse2] {
            let mut decoder =
                Evt3Decoder::new(setup.geometry, TimePolicy::Monotonic).with_path(path);
            let mut events = EventBuffer::new();
            let mut triggers = Vec::new();
            decoder.decode(stream, &mut events, &mut triggers);
            decoder.finish();
            let other = Decoded {
                events,
                triggers,
                stats: decoder.stats().clone(),
            };
            assert!(other == whole, "the {path:?} decoder differs");
        }
    }

    setup.policy = TimePolicy::Raw;
    let raw = setup.decode(stream, || usize::MAX);
    check_one(&setup, stream, &raw);
    assert_eq!(raw.stats, whole.stats, "counters depend on the time policy");
    assert_eq!(raw.events.x, whole.events.x);
    assert_eq!(raw.events.y, whole.events.y);
    assert_eq!(raw.events.on, whole.events.on);
    assert!(raw
        .events
        .t
        .iter()
        .zip(&whole.events.t)
        .all(|(r, m)| r <= m));
    assert_eq!(raw.triggers.len(), whole.triggers.len());
    if whole.stats.time_regressions == 0 {
        assert_eq!(raw.events.t, whole.events.t);
        assert_eq!(raw.triggers, whole.triggers);
    }
    let mut rng = SplitMix64::new(0xD1B5_4A32_D192_ED03 ^ (c1 as u64) << 3);
    let raw_split = setup.decode(stream, || rng.below(17) as usize);
    assert!(raw_split == raw, "Raw: random pieces decode differently");
}
