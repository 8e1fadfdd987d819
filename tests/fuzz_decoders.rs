//! Bounded, deterministic fuzzing of every stream decoder and file reader (runs in CI).
//!
//! Each decoder gets thousands of inputs: random bytes, random words of the format's types, and
//! mutations (bit flips, word rewrites, insertions, deletions, truncation, duplication, splicing)
//! of valid streams that the encoders made from random events. For every input:
//! - nothing panics;
//! - decoding the input whole and split at random boundaries (including 1-byte pieces and empty
//!   pieces) gives identical events, triggers and counters, even for garbage;
//! - `stats.cd_events == events.len()` and `stats.trigger_events == triggers.len()`; every whole
//!   word and every trailing byte is counted;
//! - times never decrease under [`TimePolicy::Monotonic`]; [`TimePolicy::Raw`] gives the same
//!   events, triggers and counters with times at or below the monotonic ones (identical when no
//!   regression was counted);
//! - all coordinates lie inside the geometry (or the 2048 × 2048 address space without one);
//! - EVT 3.0: the SIMD block decoder (used where the CPU has AVX-512; long "sparse" streams of
//!   the words it takes are generated for it) and the per-word decoder agree exactly;
//! - what a small reference model of each format (written from the bit layouts in
//!   `shared/reference/event-formats.md`) says about every word holds: the same pixels and
//!   polarities in the same order, and every dropped or skipped word in its counter.
//!
//! A failure prints the seed and case; replay it with
//! `EVSHUTTER_FUZZ_SEED=<seed> EVSHUTTER_FUZZ_CASE=<case> cargo test --test main
//! fuzz_decoders::<test>`.
//! `EVSHUTTER_FUZZ_CASES=<n>` runs more (or fewer) cases per decoder.
use std::path::Path;

use evshutter::rig::formats::csv::{CsvReader, CsvWriter};
use evshutter::rig::formats::dat::{DatKind, DatReader, DatWriter};
use evshutter::rig::formats::evt2::{Evt2Decoder, Evt2Encoder};
use evshutter::rig::formats::evt21::{Evt21Decoder, Evt21Encoder};
use evshutter::rig::formats::evt3::{Evt3Decoder, Evt3Encoder, Evt3Path};
use evshutter::rig::formats::file::{EventReader, OpenOptions};
use evshutter::rig::formats::{DecodeStats, StreamDecoder, StreamEncoder, TimePolicy};
use evshutter::rig::rng::SplitMix64;
use evshutter::rig::{EventBuffer, Geometry, TriggerEvent};

const DEFAULT_SEED: u64 = 0xE75_F022_2024;
const DEFAULT_CASES_PER_DECODER: u64 = 8000;
const DEFAULT_FILE_CASES: u64 = 400;

// ---------------------------------------------------------------------------------------------
// Deterministic randomness and replay.

/// The workspace's SplitMix64: tiny, fast and good enough to drive a fuzz loop.
struct Rng(SplitMix64);

impl Rng {
    fn for_case(seed: u64, salt: u64, case: u64) -> Self {
        let mut r = Rng(SplitMix64::new(
            seed ^ salt.wrapping_mul(0xA076_1D64_78BD_642F)
                ^ case.wrapping_mul(0xE703_7ED1_A0B4_28DB),
        ));
        r.next();
        r
    }
    fn next(&mut self) -> u64 {
        self.0.next_u64()
    }
    /// Uniform in `0..n` (`n > 0`).
    fn below(&mut self, n: u64) -> u64 {
        self.0.below(n)
    }
    fn index(&mut self, n: usize) -> usize {
        self.below(n as u64) as usize
    }
    fn chance(&mut self, percent: u64) -> bool {
        self.below(100) < percent
    }
    fn bytes(&mut self, n: usize) -> Vec<u8> {
        (0..n).map(|_| self.next() as u8).collect()
    }
    /// A length: mostly short, sometimes a few KiB.
    fn length(&mut self) -> usize {
        match self.below(8) {
            0 => self.index(4),
            1..=3 => self.index(64),
            4..=6 => self.index(1024),
            _ => self.index(6000),
        }
    }
}

fn env_u64(name: &str) -> Option<u64> {
    let value = std::env::var(name).ok()?;
    let value = value.trim();
    let parsed = match value.strip_prefix("0x") {
        Some(hex) => u64::from_str_radix(hex, 16),
        None => value.parse(),
    };
    Some(parsed.unwrap_or_else(|_| panic!("{name}={value:?} is not a number")))
}

/// The cases to run: `EVSHUTTER_FUZZ_CASE` alone, or `0..EVSHUTTER_FUZZ_CASES`.
fn case_range(default: u64) -> std::ops::Range<u64> {
    match env_u64("EVSHUTTER_FUZZ_CASE") {
        Some(case) => case..case + 1,
        None => 0..env_u64("EVSHUTTER_FUZZ_CASES").unwrap_or(default),
    }
}

fn seed() -> u64 {
    env_u64("EVSHUTTER_FUZZ_SEED").unwrap_or(DEFAULT_SEED)
}

/// Printed (with the input saved to a file) if the case panics, so any failure can be replayed.
struct Replay<'a> {
    test: &'static str,
    target: &'static str,
    seed: u64,
    case: u64,
    source: String,
    input: &'a [u8],
}

impl Drop for Replay<'_> {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            return;
        }
        let saved = std::env::temp_dir().join(format!(
            "evshutter-fuzz-{}-{:#x}-{}.bin",
            self.target, self.seed, self.case
        ));
        let saved = match std::fs::write(&saved, self.input) {
            Ok(()) => saved.display().to_string(),
            Err(e) => format!("(not saved: {e})"),
        };
        eprintln!(
            "\nfuzz failure: {}, seed {:#x}, case {}: {} ({} bytes), saved to {saved}\n\
             replay: EVSHUTTER_FUZZ_SEED={:#x} EVSHUTTER_FUZZ_CASE={} \
             cargo test --test main fuzz_decoders::{}\n",
            self.target,
            self.seed,
            self.case,
            self.source,
            self.input.len(),
            self.seed,
            self.case,
            self.test,
        );
    }
}

// ---------------------------------------------------------------------------------------------
// The decoders.

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Evt3,
    Evt2,
    Evt21 { legacy: bool },
}

impl Kind {
    fn name(self) -> &'static str {
        match self {
            Kind::Evt3 => "evt3",
            Kind::Evt2 => "evt2",
            Kind::Evt21 { legacy: true } => "evt21-legacy",
            Kind::Evt21 { legacy: false } => "evt21-little",
        }
    }
    fn salt(self) -> u64 {
        match self {
            Kind::Evt3 => 3,
            Kind::Evt2 => 2,
            Kind::Evt21 { legacy: true } => 21,
            Kind::Evt21 { legacy: false } => 22,
        }
    }
    fn word_bytes(self) -> usize {
        match self {
            Kind::Evt3 => 2,
            Kind::Evt2 => 4,
            Kind::Evt21 { .. } => 8,
        }
    }
    fn decoder(self, geometry: Option<Geometry>, policy: TimePolicy) -> Box<dyn StreamDecoder> {
        match self {
            Kind::Evt3 => Box::new(Evt3Decoder::new(geometry, policy)),
            Kind::Evt2 => Box::new(Evt2Decoder::new(geometry, policy)),
            Kind::Evt21 { legacy } => Box::new(Evt21Decoder::new(geometry, policy, legacy)),
        }
    }
    fn encode(self, events: &EventBuffer, triggers: &[TriggerEvent]) -> Vec<u8> {
        let mut out = Vec::new();
        let result = match self {
            Kind::Evt3 => Evt3Encoder::new().encode(events.as_slice(), triggers, &mut out),
            Kind::Evt2 => Evt2Encoder::new().encode(events.as_slice(), triggers, &mut out),
            Kind::Evt21 { legacy } => {
                Evt21Encoder::new(legacy).encode(events.as_slice(), triggers, &mut out)
            }
        };
        result.expect("generated events are sorted and fit the format");
        out
    }
    fn max_channel(self) -> u64 {
        match self {
            Kind::Evt3 => 15,
            _ => 31,
        }
    }
    /// Byte index (within a word) that holds the 4-bit word type in its high nibble.
    fn type_byte(self) -> usize {
        match self {
            Kind::Evt3 => 1,
            Kind::Evt2 => 3,
            Kind::Evt21 { legacy: true } => 3,
            Kind::Evt21 { legacy: false } => 7,
        }
    }
}

const KINDS: [Kind; 4] = [
    Kind::Evt3,
    Kind::Evt2,
    Kind::Evt21 { legacy: true },
    Kind::Evt21 { legacy: false },
];

#[derive(Debug, PartialEq, Eq)]
struct Decoded {
    events: EventBuffer,
    triggers: Vec<TriggerEvent>,
    stats: DecodeStats,
}

/// Decodes `input` fed in pieces ending at the sorted offsets `cuts` (duplicates give empty
/// pieces), then the rest.
fn decode(
    kind: Kind,
    geometry: Option<Geometry>,
    policy: TimePolicy,
    input: &[u8],
    cuts: &[usize],
) -> Decoded {
    decode_with(kind.decoder(geometry, policy), input, cuts)
}

fn decode_with(mut decoder: Box<dyn StreamDecoder>, input: &[u8], cuts: &[usize]) -> Decoded {
    let mut events = EventBuffer::new();
    let mut triggers = Vec::new();
    let mut start = 0;
    for &cut in cuts {
        decoder.decode(&input[start..cut], &mut events, &mut triggers);
        start = cut;
    }
    decoder.decode(&input[start..], &mut events, &mut triggers);
    decoder.finish();
    Decoded {
        events,
        triggers,
        stats: decoder.stats().clone(),
    }
}

fn decode_bytewise(
    kind: Kind,
    geometry: Option<Geometry>,
    policy: TimePolicy,
    input: &[u8],
) -> Decoded {
    let mut decoder = kind.decoder(geometry, policy);
    let mut events = EventBuffer::new();
    let mut triggers = Vec::new();
    for byte in input.chunks(1) {
        decoder.decode(byte, &mut events, &mut triggers);
    }
    decoder.finish();
    Decoded {
        events,
        triggers,
        stats: decoder.stats().clone(),
    }
}

fn random_cuts(rng: &mut Rng, len: usize, word: usize) -> Vec<usize> {
    let n = rng.index(12);
    let mut cuts: Vec<usize> = (0..n)
        .map(|_| match rng.below(3) {
            // Near a word boundary: one byte either side, or on it.
            0 => {
                let boundary = rng.index(len / word + 1) * word;
                (boundary + rng.index(3)).saturating_sub(1).min(len)
            }
            _ => rng.index(len + 1),
        })
        .collect();
    if rng.chance(20) {
        // Empty pieces.
        cuts.extend_from_within(..cuts.len().min(2));
    }
    cuts.sort_unstable();
    cuts
}

// ---------------------------------------------------------------------------------------------
// Inputs.

/// Random time-sorted events and triggers that `kind` can encode.
fn random_events(rng: &mut Rng, kind: Kind) -> (EventBuffer, Vec<TriggerEvent>) {
    let (w, h): (u64, u64) = if rng.chance(70) {
        (1280, 720)
    } else {
        (2048, 2048)
    };
    let mut t: i64 = match rng.below(6) {
        0 => 0,
        1 => rng.below(1 << 12) as i64,
        2 => (1 << 24) - rng.below(5_000) as i64,
        3 => rng.below(1 << 26) as i64,
        4 if kind == Kind::Evt3 => rng.below(1 << 27) as i64,
        4 => (1 << 34) - rng.below(1 << 12) as i64,
        _ => rng.below(1 << 20) as i64,
    };
    let mut events = EventBuffer::new();
    let mut triggers = Vec::new();
    for _ in 0..rng.below(120) {
        match rng.below(16) {
            0..=4 => t += rng.below(64) as i64,
            5 => t += rng.below(1 << 14) as i64,
            6 => {
                t += match rng.below(4) {
                    0 => rng.below(1 << 26) as i64,
                    1 => (1 << 24) - rng.below(100) as i64,
                    2 => (1i64 << 34) - rng.below(100) as i64,
                    _ => rng.below(1 << 22) as i64,
                }
            }
            7..=11 => events.push(rng.below(w) as u16, rng.below(h) as u16, t, rng.chance(50)),
            12..=14 => {
                let (y, on, step) = (rng.below(h) as u16, rng.chance(50), 1 + rng.below(3));
                let mut x = rng.below(w);
                for _ in 0..1 + rng.below(40) {
                    if x >= w {
                        break;
                    }
                    events.push(x as u16, y, t, on);
                    x += step;
                }
            }
            _ => triggers.push(TriggerEvent {
                t,
                channel: rng.below(kind.max_channel() + 1) as u8,
                rising: rng.chance(50),
            }),
        }
    }
    (events, triggers)
}

fn valid_stream(rng: &mut Rng, kind: Kind) -> Vec<u8> {
    let (events, triggers) = random_events(rng, kind);
    kind.encode(&events, &triggers)
}

/// Random words whose type nibble is one the format uses, often TIME_HIGH and row/base words,
/// and TIME_HIGH values near the wrap points, so the decoders' state machines go deeper than pure
/// noise takes them.
fn random_words(rng: &mut Rng, kind: Kind) -> Vec<u8> {
    let word = kind.word_bytes();
    let n = rng.length() / word;
    let mut out = Vec::with_capacity(n * word);
    for _ in 0..n {
        let r = rng.next();
        match kind {
            Kind::Evt3 => {
                const TYPES: [u16; 14] = [0, 2, 2, 3, 4, 5, 6, 8, 8, 0xA, 0xE, 0xF, 7, 1];
                const HIGHS: [u16; 9] = [0, 1, 2, 3, 2047, 2048, 2049, 4094, 4095];
                let ty = TYPES[rng.index(TYPES.len())];
                let payload = if ty == 8 && rng.chance(70) {
                    HIGHS[rng.index(HIGHS.len())]
                } else {
                    r as u16 & 0xFFF
                };
                out.extend_from_slice(&(ty << 12 | payload).to_le_bytes());
            }
            Kind::Evt2 | Kind::Evt21 { .. } => {
                const TYPES: [u32; 9] = [0, 1, 1, 8, 8, 0xA, 0xE, 0xF, 0xD];
                const HIGHS: [u32; 9] = [
                    0,
                    1,
                    2,
                    50,
                    1 << 27,
                    0x0FFF_FFFF - 200,
                    0x0FFF_FFFF - 100,
                    0x0FFF_FFFE,
                    0x0FFF_FFFF,
                ];
                let ty = TYPES[rng.index(TYPES.len())];
                let payload = if ty == 8 && rng.chance(70) {
                    HIGHS[rng.index(HIGHS.len())]
                } else {
                    r as u32 & 0x0FFF_FFFF
                };
                let head = ty << 28 | payload;
                match kind {
                    Kind::Evt21 { legacy } => {
                        let mask = match rng.below(3) {
                            0 => 1 << rng.below(32),
                            1 => (r >> 32) as u32,
                            _ => (r >> 32) as u32 & (r >> 40) as u32,
                        };
                        let (a, b) = if legacy { (head, mask) } else { (mask, head) };
                        out.extend_from_slice(&a.to_le_bytes());
                        out.extend_from_slice(&b.to_le_bytes());
                    }
                    _ => out.extend_from_slice(&head.to_le_bytes()),
                }
            }
        }
    }
    out
}

/// A long EVT 3.0 stream of the words of sparse real recordings (EVT_ADDR_X, EVT_ADDR_Y,
/// TIME_LOW, TIME_HIGH, some OTHERS / CONTINUED / unused words) with time mostly moving forward
/// and rare glitches (a small step back, a random word). Most 32-word blocks of it are what the
/// SIMD block decoder takes, so its fast path and its hand-overs to the per-word decoder get
/// exercised, including wraps of the 24-bit clock.
fn sparse_evt3_words(rng: &mut Rng) -> Vec<u8> {
    let n = 64 + rng.index(3000);
    let mut high = rng.below(4096) as u16;
    let mut low = rng.below(4096) as u16;
    let mut words = vec![0x8000 | high, 0x6000 | low, rng.below(720) as u16];
    let x_limit = if rng.chance(50) { 1280 } else { 2048 };
    while words.len() < n {
        let w = match rng.below(400) {
            0..=219 => 0x2000 | (rng.below(2) as u16) << 11 | rng.below(x_limit) as u16,
            220..=279 => {
                let rows = if rng.chance(95) { 720 } else { 2048 };
                rng.below(rows) as u16
            }
            280..=349 => {
                low += rng.below(40) as u16;
                if low >= 4096 {
                    low -= 4096;
                    high = (high + 1) % 4096;
                    words.push(0x8000 | high);
                }
                0x6000 | low
            }
            350..=369 => {
                if rng.chance(50) {
                    high = (high + 1) % 4096;
                    low = 0;
                }
                0x8000 | high
            }
            370..=395 => {
                const OTHER: [u16; 8] = [0x1, 0x7, 0x9, 0xB, 0xC, 0xD, 0xE, 0xF];
                OTHER[rng.index(OTHER.len())] << 12 | rng.below(4096) as u16
            }
            396 | 397 => 0x6000 | low.saturating_sub(1 + rng.below(11) as u16),
            _ => rng.next() as u16,
        };
        words.push(w);
    }
    words.iter().flat_map(|w| w.to_le_bytes()).collect()
}

/// Applies 1 to 4 random mutations; returns their names.
fn mutate(rng: &mut Rng, kind: Kind, bytes: &mut Vec<u8>, other: &[u8]) -> Vec<&'static str> {
    let word = kind.word_bytes();
    let mut names = Vec::new();
    for _ in 0..1 + rng.below(4) {
        let len = bytes.len();
        let name = match rng.below(9) {
            0 if len > 0 => {
                let i = rng.index(len);
                bytes[i] ^= 1 << rng.below(8);
                "bit flip"
            }
            1 if len >= word => {
                let at = rng.index(len / word) * word;
                let fresh = rng.bytes(word);
                bytes[at..at + word].copy_from_slice(&fresh);
                "random word"
            }
            2 if len >= word => {
                let at = rng.index(len / word) * word + kind.type_byte();
                bytes[at] = (bytes[at] & 0x0F) | (rng.below(16) as u8) << 4;
                "word type"
            }
            3 => {
                let at = rng.index(len + 1);
                let n = 1 + rng.index(8);
                let fresh = rng.bytes(n);
                bytes.splice(at..at, fresh);
                "insertion"
            }
            4 if len > 0 => {
                let at = rng.index(len);
                let end = (at + 1 + rng.index(16)).min(len);
                bytes.drain(at..end);
                "deletion"
            }
            5 => {
                bytes.truncate(rng.index(len + 1));
                "truncation"
            }
            6 => {
                let at = rng.index(len + 1);
                let from = rng.index(other.len() + 1);
                bytes.truncate(at);
                bytes.extend_from_slice(&other[from..]);
                "splice"
            }
            7 if len > 0 => {
                let a = rng.index(len);
                let b = (a + 1 + rng.index(64)).min(len);
                let at = rng.index(len + 1);
                let copy = bytes[a..b].to_vec();
                bytes.splice(at..at, copy);
                "duplication"
            }
            _ => {
                // Swap two aligned words (reorders time and address words).
                if len >= 2 * word {
                    let a = rng.index(len / word) * word;
                    let b = rng.index(len / word) * word;
                    for k in 0..word {
                        bytes.swap(a + k, b + k);
                    }
                }
                "word swap"
            }
        };
        names.push(name);
    }
    names
}

fn random_geometry(rng: &mut Rng) -> Option<Geometry> {
    match rng.below(5) {
        0 => None,
        1 => Some(Geometry::new(1280, 720)),
        2 => Some(Geometry::new(640, 480)),
        3 => Some(Geometry::new(2048, 2048)),
        _ => Some(Geometry::new(
            1 + rng.below(2048) as u16,
            1 + rng.below(2048) as u16,
        )),
    }
}

// ---------------------------------------------------------------------------------------------
// Reference models: what each word must do to the counters and the pixel sequence.

#[derive(Debug, Default, PartialEq, Eq)]
struct Expected {
    /// (x, y, on) of every event, in order.
    pixels: Vec<(u16, u16, bool)>,
    /// (channel, rising) of every trigger, in order.
    triggers: Vec<(u8, bool)>,
    time_high_words: u64,
    words_before_time: u64,
    events_before_time: u64,
    events_missing_y: u64,
    events_missing_base: u64,
    out_of_bounds_events: u64,
    others_words: u64,
    continued_words: u64,
    unused_type_words: u64,
}

impl Expected {
    fn observed(d: &Decoded) -> Self {
        let e = &d.events;
        let s = &d.stats;
        Self {
            pixels: (0..e.len()).map(|i| (e.x[i], e.y[i], e.on[i])).collect(),
            triggers: d.triggers.iter().map(|t| (t.channel, t.rising)).collect(),
            time_high_words: s.time_high_words,
            words_before_time: s.words_before_time,
            events_before_time: s.events_before_time,
            events_missing_y: s.events_missing_y,
            events_missing_base: s.events_missing_base,
            out_of_bounds_events: s.out_of_bounds_events,
            others_words: s.others_words,
            continued_words: s.continued_words,
            unused_type_words: s.unused_type_words,
        }
    }
}

fn bounds(geometry: Option<Geometry>) -> (u32, u32) {
    geometry.map_or((2048, 2048), |g| (g.width as u32, g.height as u32))
}

fn reference_evt3(input: &[u8], geometry: Option<Geometry>) -> Expected {
    let (width, height) = bounds(geometry);
    let mut x = Expected::default();
    let (mut started, mut y, mut base) = (false, None::<u32>, None::<(u32, bool)>);
    for pair in input.chunks_exact(2) {
        let w = u16::from_le_bytes([pair[0], pair[1]]) as u32;
        let kind = w >> 12;
        if !started && kind != 0x8 {
            x.words_before_time += 1;
            x.events_before_time += match kind {
                0x2 => 1,
                0x4 => (w & 0xFFF).count_ones() as u64,
                0x5 => (w & 0xFF).count_ones() as u64,
                _ => 0,
            };
            continue;
        }
        match kind {
            0x8 => {
                started = true;
                x.time_high_words += 1;
            }
            0x0 => y = Some(w & 0x7FF),
            0x2 => match y {
                None => x.events_missing_y += 1,
                Some(row) if (w & 0x7FF) >= width || row >= height => x.out_of_bounds_events += 1,
                Some(row) => x
                    .pixels
                    .push(((w & 0x7FF) as u16, row as u16, w & 0x800 != 0)),
            },
            0x3 => base = Some((w & 0x7FF, w & 0x800 != 0)),
            0x4 | 0x5 => {
                let span = if kind == 0x4 { 12 } else { 8 };
                let Some((b, on)) = base else {
                    x.events_missing_base += (w & ((1 << span) - 1)).count_ones() as u64;
                    continue;
                };
                for i in 0..span {
                    if w >> i & 1 == 0 {
                        continue;
                    }
                    match y {
                        None => x.events_missing_y += 1,
                        Some(row) if row >= height || b + i >= width => x.out_of_bounds_events += 1,
                        Some(row) => x.pixels.push(((b + i) as u16, row as u16, on)),
                    }
                }
                base = Some((b + span, on));
            }
            0x6 => {}
            0xA => x.triggers.push((((w >> 8) & 0xF) as u8, w & 1 != 0)),
            0xE => x.others_words += 1,
            0x7 | 0xF => x.continued_words += 1,
            _ => x.unused_type_words += 1,
        }
    }
    x
}

/// EVT 2.0 (`vector = false`, one pixel per word) and EVT 2.1 (a 32-pixel mask per word).
fn reference_evt2x(input: &[u8], geometry: Option<Geometry>, kind: Kind) -> Expected {
    let (width, height) = bounds(geometry);
    let mut x = Expected::default();
    let mut started = false;
    for word in input.chunks_exact(kind.word_bytes()) {
        let first = u32::from_le_bytes([word[0], word[1], word[2], word[3]]);
        let (head, mask) = match kind {
            Kind::Evt2 => (first, 1u32),
            Kind::Evt21 { legacy } => {
                let second = u32::from_le_bytes([word[4], word[5], word[6], word[7]]);
                if legacy {
                    (first, second)
                } else {
                    (second, first)
                }
            }
            Kind::Evt3 => unreachable!(),
        };
        let ty = head >> 28;
        if ty == 0x8 {
            started = true;
            x.time_high_words += 1;
            continue;
        }
        if !started {
            x.words_before_time += 1;
            if ty <= 1 {
                x.events_before_time += mask.count_ones() as u64;
            }
            continue;
        }
        match ty {
            0x0 | 0x1 => {
                let (x0, row) = ((head >> 11) & 0x7FF, head & 0x7FF);
                for i in 0..32 {
                    if mask >> i & 1 == 0 {
                        continue;
                    }
                    if x0 + i >= width || row >= height {
                        x.out_of_bounds_events += 1;
                    } else {
                        x.pixels.push(((x0 + i) as u16, row as u16, ty == 1));
                    }
                }
            }
            0xA => x.triggers.push((((head >> 8) & 0x1F) as u8, head & 1 != 0)),
            0xE => x.others_words += 1,
            0xF => x.continued_words += 1,
            _ => x.unused_type_words += 1,
        }
    }
    x
}

fn reference(kind: Kind, input: &[u8], geometry: Option<Geometry>) -> Expected {
    match kind {
        Kind::Evt3 => reference_evt3(input, geometry),
        _ => reference_evt2x(input, geometry, kind),
    }
}

// ---------------------------------------------------------------------------------------------
// The properties.

fn check_basic(kind: Kind, input: &[u8], geometry: Option<Geometry>, d: &Decoded) {
    let s = &d.stats;
    d.events.check_consistent().unwrap();
    assert_eq!(s.cd_events, d.events.len() as u64, "cd_events");
    assert_eq!(s.trigger_events, d.triggers.len() as u64, "trigger_events");
    let word = kind.word_bytes();
    assert_eq!(s.words, (input.len() / word) as u64, "words");
    assert_eq!(
        s.trailing_bytes,
        (input.len() % word) as u64,
        "trailing_bytes"
    );
    assert!(
        s.time_wraps <= s.time_high_words,
        "more wraps than TIME_HIGH words"
    );
    assert!(s.max_time_regression_us >= 0);
    assert_eq!(s.time_regressions == 0, s.max_time_regression_us == 0);
    let g = geometry.unwrap_or(Geometry::new(2048, 2048));
    if let Some(i) = (0..d.events.len()).find(|&i| !g.contains(d.events.x[i], d.events.y[i])) {
        panic!(
            "event {i} at ({}, {}) lies outside {g}",
            d.events.x[i], d.events.y[i]
        );
    }
    assert!(d.events.t.iter().all(|&t| t >= 0), "negative time");
}

/// Index of the first difference of two sequences (or the shorter length).
fn first_difference<T: PartialEq>(a: &[T], b: &[T]) -> usize {
    a.iter()
        .zip(b)
        .position(|(x, y)| x != y)
        .unwrap_or(a.len().min(b.len()))
}

/// The decoder's pixels, triggers and counters against the reference model's, reported without
/// dumping thousands of pixels.
fn compare_with_reference(mut observed: Expected, mut expected: Expected) {
    let i = first_difference(&observed.pixels, &expected.pixels);
    assert!(
        observed.pixels == expected.pixels,
        "pixel {i}: decoder {:?}, reference {:?} ({} vs {} pixels)",
        observed.pixels.get(i),
        expected.pixels.get(i),
        observed.pixels.len(),
        expected.pixels.len()
    );
    let i = first_difference(&observed.triggers, &expected.triggers);
    assert!(
        observed.triggers == expected.triggers,
        "trigger {i}: decoder {:?}, reference {:?}",
        observed.triggers.get(i),
        expected.triggers.get(i)
    );
    observed.pixels.clear();
    expected.pixels.clear();
    observed.triggers.clear();
    expected.triggers.clear();
    assert_eq!(
        observed, expected,
        "counters: decoder (left) vs reference model (right)"
    );
}

/// Split invariance: `split` must equal `whole` exactly; a failure says where they part.
fn assert_same(split: &Decoded, whole: &Decoded, how: &str) {
    if split == whole {
        return;
    }
    let (a, b) = (&split.events, &whole.events);
    let i = first_difference(&a.t, &b.t)
        .min(first_difference(&a.x, &b.x))
        .min(first_difference(&a.y, &b.y))
        .min(first_difference(&a.on, &b.on));
    let at = |e: &EventBuffer| (i < e.len()).then(|| (e.x[i], e.y[i], e.t[i], e.on[i]));
    let j = first_difference(&split.triggers, &whole.triggers);
    panic!(
        "{how}: decoding differs from decoding the whole input:\n  events {} vs {}, first difference at {i}: {:?} vs {:?}\n  triggers {} vs {}, first difference at {j}\n  stats {:?}\n  vs    {:?}",
        a.len(),
        b.len(),
        at(a),
        at(b),
        split.triggers.len(),
        whole.triggers.len(),
        split.stats,
        whole.stats
    );
}

fn check_input(kind: Kind, rng: &mut Rng, input: &[u8]) {
    let geometry = random_geometry(rng);
    let mono = decode(kind, geometry, TimePolicy::Monotonic, input, &[]);
    check_basic(kind, input, geometry, &mono);
    if let Some(i) = mono.events.as_slice().first_unsorted() {
        panic!(
            "Monotonic: event {i} at t = {} after t = {}",
            mono.events.t[i],
            mono.events.t[i - 1]
        );
    }
    assert!(
        mono.triggers.windows(2).all(|w| w[0].t <= w[1].t),
        "Monotonic: triggers go back in time"
    );
    compare_with_reference(Expected::observed(&mono), reference(kind, input, geometry));
    // Split invariance, for garbage too.
    let bytewise = decode_bytewise(kind, geometry, TimePolicy::Monotonic, input);
    assert_same(&bytewise, &mono, "1-byte pieces");
    for _ in 0..2 {
        let cuts = random_cuts(rng, input.len(), kind.word_bytes());
        let split = decode(kind, geometry, TimePolicy::Monotonic, input, &cuts);
        assert_same(&split, &mono, &format!("split at {cuts:?}"));
    }

    // EVT 3.0 has block decoders (AVX-512 where the CPU has it, which `mono` used, and SSE2);
    // they must match the per-word decoder exactly. (The 1-byte pieces above never reach them,
    // so they check this too.)
    if kind == Kind::Evt3 {
        for path in [Evt3Path::PerWord, Evt3Path::Sse2] {
            let other = Evt3Decoder::new(geometry, TimePolicy::Monotonic).with_path(path);
            let other = decode_with(Box::new(other), input, &[]);
            assert_same(&other, &mono, &format!("the {path:?} decoder"));
        }
    }

    // Raw: the same events and counters; times at or below the monotonic ones.
    let raw = decode(kind, geometry, TimePolicy::Raw, input, &[]);
    check_basic(kind, input, geometry, &raw);
    let cuts = random_cuts(rng, input.len(), kind.word_bytes());
    let raw_split = decode(kind, geometry, TimePolicy::Raw, input, &cuts);
    assert_same(&raw_split, &raw, &format!("Raw, split at {cuts:?}"));
    assert_eq!(raw.stats, mono.stats, "counters depend on the time policy");
    assert_eq!(
        (&raw.events.x, &raw.events.y),
        (&mono.events.x, &mono.events.y)
    );
    assert_eq!(raw.events.on, mono.events.on);
    assert_eq!(raw.triggers.len(), mono.triggers.len());
    for (r, m) in raw.triggers.iter().zip(&mono.triggers) {
        assert_eq!((r.channel, r.rising), (m.channel, m.rising));
        assert!(r.t <= m.t, "Raw trigger time above the monotonic one");
    }
    for (i, (r, m)) in raw.events.t.iter().zip(&mono.events.t).enumerate() {
        assert!(r <= m, "event {i}: Raw time {r} above the monotonic {m}");
    }
    if mono.stats.time_regressions == 0 {
        assert_eq!(raw.events.t, mono.events.t);
    }
}

fn fuzz_decoder(kind: Kind, test: &'static str) {
    let seed = seed();
    if kind == Kind::Evt3 {
        let path = Evt3Decoder::new(None, TimePolicy::Monotonic).path();
        eprintln!("EVT 3.0 decoder path by default: {path:?}");
    }
    for case in case_range(DEFAULT_CASES_PER_DECODER) {
        let mut rng = Rng::for_case(seed, kind.salt(), case);
        let (input, source) = match rng.below(10) {
            0 if kind == Kind::Evt3 => {
                let mut bytes = sparse_evt3_words(&mut rng);
                if rng.chance(50) {
                    (bytes, "sparse stream".to_string())
                } else {
                    let other = sparse_evt3_words(&mut rng);
                    let names = mutate(&mut rng, kind, &mut bytes, &other);
                    (
                        bytes,
                        format!("mutated sparse stream ({})", names.join(", ")),
                    )
                }
            }
            0 | 1 => {
                let n = rng.length();
                (rng.bytes(n), "random bytes".to_string())
            }
            2 | 3 => (random_words(&mut rng, kind), "random words".to_string()),
            4 => (valid_stream(&mut rng, kind), "valid stream".to_string()),
            _ => {
                let mut bytes = valid_stream(&mut rng, kind);
                let other = if rng.chance(50) {
                    valid_stream(&mut rng, kind)
                } else {
                    random_words(&mut rng, kind)
                };
                let names = mutate(&mut rng, kind, &mut bytes, &other);
                (bytes, format!("mutated stream ({})", names.join(", ")))
            }
        };
        let _replay = Replay {
            test,
            target: kind.name(),
            seed,
            case,
            source,
            input: &input,
        };
        check_input(kind, &mut rng, &input);
    }
}

#[test]
fn fuzz_evt3() {
    fuzz_decoder(Kind::Evt3, "fuzz_evt3");
}

#[test]
fn fuzz_evt2() {
    fuzz_decoder(Kind::Evt2, "fuzz_evt2");
}

#[test]
fn fuzz_evt21_legacy() {
    fuzz_decoder(Kind::Evt21 { legacy: true }, "fuzz_evt21_legacy");
}

#[test]
fn fuzz_evt21_little() {
    fuzz_decoder(Kind::Evt21 { legacy: false }, "fuzz_evt21_little");
}

/// Valid streams survive the fuzz harness itself: it decodes what the encoders wrote exactly.
#[test]
fn harness_decodes_valid_streams_exactly() {
    let seed = seed();
    for kind in KINDS {
        for case in 0..200 {
            let mut rng = Rng::for_case(seed, kind.salt() + 100, case);
            let (events, triggers) = random_events(&mut rng, kind);
            let bytes = kind.encode(&events, &triggers);
            let _replay = Replay {
                test: "harness_decodes_valid_streams_exactly",
                target: kind.name(),
                seed,
                case,
                source: "valid stream".into(),
                input: &bytes,
            };
            let cuts = random_cuts(&mut rng, bytes.len(), kind.word_bytes());
            let mut d = decode(kind, None, TimePolicy::Monotonic, &bytes, &cuts);
            // A bare stream counts from its time base (the loop of the sensor clock its first
            // time lies in), which a file's header carries.
            let first = [events.t.first(), triggers.first().map(|t| &t.t)]
                .into_iter()
                .flatten()
                .min()
                .copied()
                .unwrap_or(0);
            let period = if matches!(kind, Kind::Evt3) {
                1 << 24
            } else {
                1 << 34
            };
            let base = first - first % period;
            d.events.t.iter_mut().for_each(|t| *t += base);
            d.triggers.iter_mut().for_each(|t| t.t += base);
            assert_eq!(d.events, events);
            assert_eq!(d.triggers, triggers);
            assert!(d.stats.anomalies().is_empty(), "{:?}", d.stats.anomalies());
        }
    }
}

// ---------------------------------------------------------------------------------------------
// File readers: `.dat`, CSV and `.raw` (header + stream) on random and mutated files.

#[derive(Clone, Copy, Debug)]
enum FileKind {
    DatCd,
    DatTrigger,
    CsvEvents,
    CsvTriggers,
}

fn valid_file(rng: &mut Rng, kind: FileKind, dir: &Path) -> Vec<u8> {
    let (events, triggers) = random_events(rng, Kind::Evt2);
    let path = dir.join("valid.tmp");
    match kind {
        FileKind::DatCd | FileKind::DatTrigger => {
            let geometry = rng.chance(50).then_some(Geometry::new(2048, 2048));
            let dat_kind = match kind {
                FileKind::DatCd => DatKind::Cd,
                _ => DatKind::Trigger,
            };
            let mut w = DatWriter::create(&path, dat_kind, geometry).unwrap();
            // A time step the format cannot hold (> 2^31 µs) ends the file early: the records
            // before it are written and the file stays valid.
            let _ = match dat_kind {
                DatKind::Cd => w.write_events(events.as_slice()),
                DatKind::Trigger => w.write_triggers(&triggers),
            };
            w.finish().unwrap();
            std::fs::read(&path).unwrap()
        }
        FileKind::CsvEvents | FileKind::CsvTriggers => {
            let mut w = CsvWriter::create(&path).unwrap();
            w.write_events(events.as_slice()).unwrap();
            w.write_triggers(&triggers).unwrap();
            let trigger_path = w.trigger_path().to_path_buf();
            w.finish().unwrap();
            let bytes = match kind {
                FileKind::CsvEvents => std::fs::read(&path).unwrap(),
                _ => std::fs::read(&trigger_path).unwrap_or_else(|_| b"t,channel,rising\n".into()),
            };
            let _ = std::fs::remove_file(trigger_path);
            bytes
        }
    }
}

/// Checks the chunk protocol of a record reader: `n <= max`, `Ok(0)` repeats at the end, an
/// error repeats (as an error) after the first one, and every error names the file.
fn drain_records(
    path: &Path,
    rng: &mut Rng,
    mut read: impl FnMut(usize, &mut EventBuffer, &mut Vec<TriggerEvent>) -> Result<usize, String>,
) -> (EventBuffer, Vec<TriggerEvent>, Option<String>) {
    let mut events = EventBuffer::new();
    let mut triggers = Vec::new();
    let name = path.to_string_lossy().into_owned();
    loop {
        let max = 1 + rng.index(100);
        match read(max, &mut events, &mut triggers) {
            Ok(0) => {
                assert_eq!(read(max, &mut events, &mut triggers), Ok(0));
                return (events, triggers, None);
            }
            Ok(n) => assert!(n <= max, "{n} records for a chunk of {max}"),
            Err(e) => {
                assert!(e.contains(&name), "error names no file: {e}");
                let again = read(max, &mut events, &mut triggers);
                assert!(again.is_err(), "reading goes on after an error: {again:?}");
                return (events, triggers, Some(e));
            }
        }
    }
}

#[test]
fn dat_and_csv_readers_never_panic_on_random_or_mutated_input() {
    let seed = seed();
    let dir = tempfile::tempdir().unwrap();
    for case in case_range(DEFAULT_FILE_CASES) {
        let mut rng = Rng::for_case(seed, 1000, case);
        let kind = [
            FileKind::DatCd,
            FileKind::DatTrigger,
            FileKind::CsvEvents,
            FileKind::CsvTriggers,
        ][rng.index(4)];
        let (input, source) = match rng.below(4) {
            0 => {
                let mut bytes = match kind {
                    FileKind::DatCd | FileKind::DatTrigger if rng.chance(50) => {
                        b"% Version 2\n% Width 640\n% Height 480\n".to_vec()
                    }
                    FileKind::CsvEvents if rng.chance(50) => b"t,x,y,p\n".to_vec(),
                    FileKind::CsvTriggers if rng.chance(50) => b"t,channel,rising\n".to_vec(),
                    _ => Vec::new(),
                };
                let n = rng.length();
                bytes.extend(rng.bytes(n));
                (bytes, "random bytes".to_string())
            }
            _ => {
                let mut bytes = valid_file(&mut rng, kind, dir.path());
                let other = valid_file(&mut rng, kind, dir.path());
                // Record-sized "words" for .dat, bytes for CSV.
                let as_kind = match kind {
                    FileKind::DatCd | FileKind::DatTrigger => Kind::Evt21 { legacy: true },
                    _ => Kind::Evt3,
                };
                let names = mutate(&mut rng, as_kind, &mut bytes, &other);
                if matches!(kind, FileKind::CsvEvents | FileKind::CsvTriggers) && rng.chance(50) {
                    // Text-level damage: a digit, comma or newline in a random place.
                    let at = rng.index(bytes.len() + 1);
                    let c = b"0123456789,\n\r- x"[rng.index(16)];
                    bytes.insert(at, c);
                }
                (bytes, format!("mutated {kind:?} ({})", names.join(", ")))
            }
        };
        let ext = match kind {
            FileKind::DatCd | FileKind::DatTrigger => "dat",
            _ => "csv",
        };
        let path = dir.path().join(format!("case{case}.{ext}"));
        std::fs::write(&path, &input).unwrap();
        let _replay = Replay {
            test: "dat_and_csv_readers_never_panic_on_random_or_mutated_input",
            target: ext,
            seed,
            case,
            source,
            input: &input,
        };
        match kind {
            FileKind::DatCd | FileKind::DatTrigger => match DatReader::open(&path) {
                Err(e) => assert!(e.to_string().contains(&*path.to_string_lossy()), "{e}"),
                Ok(mut reader) => {
                    let geometry = reader.geometry();
                    let dat_kind = reader.kind();
                    let (events, triggers, _) = drain_records(&path, &mut rng, |n, e, t| {
                        reader.read_chunk(n, e, t).map_err(|e| e.to_string())
                    });
                    let stats = reader.stats();
                    assert_eq!(stats.cd_events, events.len() as u64);
                    assert_eq!(stats.trigger_events, triggers.len() as u64);
                    match dat_kind {
                        DatKind::Cd => assert!(triggers.is_empty()),
                        DatKind::Trigger => assert!(events.is_empty()),
                    }
                    if let Some(g) = geometry {
                        assert!((0..events.len()).all(|i| g.contains(events.x[i], events.y[i])));
                    }
                }
            },
            FileKind::CsvEvents | FileKind::CsvTriggers => {
                let opened = match kind {
                    FileKind::CsvEvents => CsvReader::open(&path),
                    _ => CsvReader::open_triggers(&path),
                };
                match opened {
                    Err(e) => assert!(e.to_string().contains(&*path.to_string_lossy()), "{e}"),
                    Ok(mut reader) => {
                        let (events, triggers, _) = drain_records(&path, &mut rng, |n, e, t| {
                            reader.read_chunk(n, e, t).map_err(|e| e.to_string())
                        });
                        assert_eq!(
                            reader.records_read(),
                            (events.len() + triggers.len()) as u64
                        );
                        match kind {
                            FileKind::CsvEvents => assert!(triggers.is_empty()),
                            _ => assert!(events.is_empty()),
                        }
                    }
                }
            }
        }
        std::fs::remove_file(&path).unwrap();
    }
}

#[test]
fn raw_files_with_damaged_headers_never_panic() {
    let headers: [(Kind, &[u8]); 4] = [
        (
            Kind::Evt3,
            b"% camera_integrator_name Prophesee\n% date 2024-01-02 03:04:05\n% evt 3.0\n% format EVT3;height=720;width=1280\n% geometry 1280x720\n% system_ID 49\n% end\n",
        ),
        (
            Kind::Evt2,
            b"% date 2020-09-25 10:00:00\n% evt 2.0\n% integrator_name Prophesee\n% system_ID 21\n",
        ),
        (
            Kind::Evt21 { legacy: true },
            b"% format EVT21;height=720;width=1280;endianness=legacy\n% end\n",
        ),
        (
            Kind::Evt21 { legacy: false },
            b"% format EVT21;height=320;width=320\n% endianness little\n% end\n",
        ),
    ];
    let seed = seed();
    let dir = tempfile::tempdir().unwrap();
    for case in case_range(DEFAULT_FILE_CASES) {
        let mut rng = Rng::for_case(seed, 2000, case);
        let (kind, header) = headers[rng.index(headers.len())];
        let mut input = header.to_vec();
        input.extend(valid_stream(&mut rng, kind));
        let other = valid_stream(&mut rng, kind);
        // Damage concentrated on the header half the time.
        let names = if rng.chance(50) {
            let mut head = input[..header.len()].to_vec();
            let names = mutate(&mut rng, Kind::Evt3, &mut head, b"% width 9999\n% format\n");
            input.splice(..header.len(), head);
            names
        } else {
            mutate(&mut rng, kind, &mut input, &other)
        };
        let path = dir.path().join(format!("case{case}.raw"));
        std::fs::write(&path, &input).unwrap();
        let _replay = Replay {
            test: "raw_files_with_damaged_headers_never_panic",
            target: "raw",
            seed,
            case,
            source: format!("{} file ({})", kind.name(), names.join(", ")),
            input: &input,
        };
        let options = OpenOptions {
            geometry: rng.chance(30).then_some(Geometry::new(1280, 720)),
            ..OpenOptions::default()
        };
        match EventReader::open(&path, &options) {
            Err(e) => assert!(e.to_string().contains(&*path.to_string_lossy()), "{e}"),
            Ok(mut reader) => {
                let (events, triggers) = reader.read_all().expect("EVT streams always decode");
                let stats = reader.decode_stats().expect("EVT streams have counters");
                assert_eq!(stats.cd_events, events.len() as u64);
                assert_eq!(stats.trigger_events, triggers.len() as u64);
                assert_eq!(events.as_slice().first_unsorted(), None);
                let g = reader.geometry().unwrap_or(Geometry::new(2048, 2048));
                assert!((0..events.len()).all(|i| g.contains(events.x[i], events.y[i])));
            }
        }
        std::fs::remove_file(&path).unwrap();
    }
}
