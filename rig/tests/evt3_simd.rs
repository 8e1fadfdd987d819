//! The block decoders (AVX-512, SSE2) must agree bit for bit with the per-word decoder (which
//! defines the semantics) on every input: real files, realistic sparse streams and garbage. On a
//! CPU without one of them its runs take the next slower path (`Evt3Decoder::with_path`).
use evshutter_rig::formats::evt3::{Evt3Decoder, Evt3Path};
use evshutter_rig::formats::raw_header::RawHeader;
use evshutter_rig::formats::{StreamDecoder, TimePolicy};
use evshutter_rig::{EventBuffer, Geometry, TriggerEvent};

use crate::common::{shared_file, Rng, EVT3_EVK4};

/// A stream shaped like a sparse EVK4 recording (TIME_LOW, ADDR_Y, ADDR_X; repeated TIME_HIGH;
/// OTHERS + CONTINUED; now and then vectors, triggers, wraps, small backward steps and words
/// outside the geometry).
fn sparse_stream(rng: &mut Rng, words: usize) -> Vec<u8> {
    let mut out = Vec::with_capacity(words * 2);
    let mut push = |w: u16| out.extend_from_slice(&w.to_le_bytes());
    let mut high: u16 = rng.below(4096) as u16;
    let mut low: u16 = 0;
    push(0x8000 | high);
    for _ in 0..words {
        match rng.below(100) {
            0..=29 => {
                low = (low + rng.below(40) as u16).min(4095);
                push(0x6000 | low);
            }
            30..=54 => push(rng.below(760) as u16), // ADDR_Y (some outside 720)
            55..=79 => {
                push(0x2000 | rng.below(4096) as u16 & 0xFFF | (rng.below(1300) as u16).min(0x7FF))
            }
            80..=88 => push(0x8000 | high), // repeated TIME_HIGH
            89..=91 => {
                high = (high + 1) & 0xFFF; // advance, wrapping every 4096 highs
                low = 0;
                push(0x8000 | high);
            }
            92 => push(0x6000 | low.saturating_sub(rng.below(12) as u16)), // small step back
            93 => {
                push(0xE014);
                push(0xF000 | rng.below(4096) as u16);
                push(0xF000 | rng.below(4096) as u16);
                push(0x7000 | rng.below(16) as u16);
            }
            94 => push(0xE0FF),
            95 => {
                push(0x3000 | rng.below(1280) as u16 | (rng.below(2) as u16) << 11);
                push(0x4000 | rng.below(4096) as u16);
                push(0x5000 | rng.below(256) as u16);
            }
            96 => push(0xA000 | (rng.below(16) as u16) << 8 | rng.below(2) as u16),
            97 => push(0x8000 | rng.below(4096) as u16), // arbitrary jump (maybe a wrap)
            98 => push(rng.next() as u16),               // garbage
            _ => push(0x1000 | rng.below(4096) as u16),  // unused type
        }
    }
    out
}

/// A stream in which the block decoder does most of the work: events under repeated TIME_HIGH
/// words, with a rare anomaly (`anomaly_per_mille` of the steps) of every kind the block
/// decoder hands to the general one, and runs of 8–24 OTHERS/CONTINUED words between the time
/// and row words (so the scans' 16-lane steps and their skipping are exercised, including a
/// TIME_LOW step back exactly 16 lanes after the previous TIME_LOW).
fn mostly_clean_stream(rng: &mut Rng, words: usize, anomaly_per_mille: u64) -> Vec<u8> {
    let mut out = Vec::with_capacity(words * 2 + 64);
    let mut push = |w: u16| out.extend_from_slice(&w.to_le_bytes());
    let mut high: u16 = rng.below(4096) as u16;
    let mut low: u16 = 0;
    push(0x8000 | high);
    push(0x6000);
    push(rng.below(720) as u16);
    for _ in 0..words {
        if rng.below(1000) < anomaly_per_mille {
            match rng.below(8) {
                0 => push(0x6000 | low.saturating_sub(1 + rng.below(12) as u16)),
                1 => push(720 + rng.below(100) as u16),
                2 => push(0x2000 | (1280 + rng.below(700) as u16)),
                3 => {
                    push(0x3000 | rng.below(1280) as u16);
                    push(0x4000 | rng.below(4096) as u16);
                }
                4 => push(0xA000 | (rng.below(16) as u16) << 8 | rng.below(2) as u16),
                5 => push(0x1000 | rng.below(4096) as u16),
                6 => {
                    high = (high + 1) & 0xFFF;
                    low = 0;
                    push(0x8000 | high);
                }
                _ => {
                    // A TIME_LOW, 15 other words, then a TIME_LOW below it: 16 lanes apart.
                    push(0x6000 | low);
                    for _ in 0..15 {
                        push(0xF000 | rng.below(4096) as u16);
                    }
                    push(0x6000 | low.saturating_sub(1));
                }
            }
            continue;
        }
        match rng.below(100) {
            0..=24 => {
                low = (low + rng.below(3) as u16).min(4095);
                push(0x6000 | low);
            }
            25..=49 => push(rng.below(720) as u16),
            50..=79 => push(0x2000 | (rng.below(2) as u16) << 11 | rng.below(1280) as u16),
            80..=93 => push(0x8000 | high),
            94..=97 => push(0xE000 | rng.below(4096) as u16),
            _ => {
                for _ in 0..8 + rng.below(17) {
                    push(if rng.below(2) == 0 { 0x7000 } else { 0xF000 } | rng.below(4096) as u16);
                }
            }
        }
    }
    out
}

/// The block paths checked against the per-word decoder.
const FAST_PATHS: [Evt3Path; 2] = [Evt3Path::Avx512, Evt3Path::Sse2];

fn decode(
    bytes: &[u8],
    path: Evt3Path,
    policy: TimePolicy,
    chunk: usize,
) -> (EventBuffer, Vec<TriggerEvent>, String) {
    let mut d = Evt3Decoder::new(Some(Geometry::new(1280, 720)), policy).with_path(path);
    let mut events = EventBuffer::new();
    let mut triggers = Vec::new();
    for piece in bytes.chunks(chunk) {
        d.decode(piece, &mut events, &mut triggers);
    }
    d.finish();
    (events, triggers, format!("{:?}", d.stats()))
}

/// Decodes `bytes` with every block path, in pieces of up to `max_chunk` bytes, under both time
/// policies, and checks each against the per-word decoder reading the stream whole. Returns the
/// number of events (monotonic policy).
fn assert_block_paths_match(bytes: &[u8], rng: &mut Rng, max_chunk: u64, case: usize) -> usize {
    let mut events = 0;
    for policy in [TimePolicy::Monotonic, TimePolicy::Raw] {
        let scalar = decode(bytes, Evt3Path::PerWord, policy, bytes.len().max(1));
        events = events.max(scalar.0.len());
        for path in FAST_PATHS {
            let chunk = 1 + rng.below(max_chunk) as usize;
            let fast = decode(bytes, path, policy, chunk);
            assert_eq!(
                fast.0, scalar.0,
                "case {case} {path:?} {policy:?} chunk {chunk}"
            );
            assert_eq!(fast.1, scalar.1, "case {case} {path:?}");
            assert_eq!(fast.2, scalar.2, "case {case} {path:?}");
        }
    }
    events
}

#[test]
fn block_paths_match_per_word_on_sparse_streams_and_garbage() {
    let mut rng = Rng(0x5eed_1234_abcd_0001);
    for case in 0..200 {
        let bytes = if case % 10 == 9 {
            (0..4000).map(|_| rng.next() as u8).collect()
        } else {
            sparse_stream(&mut rng, 2000 + case * 10)
        };
        assert_block_paths_match(&bytes, &mut rng, 5000, case);
    }
}

#[test]
fn block_paths_match_per_word_on_mostly_clean_streams() {
    let mut rng = Rng(0x0c1e_a115_7eed_0002);
    for case in 0..120 {
        let anomaly = [0, 1, 3, 10][case % 4];
        let bytes = mostly_clean_stream(&mut rng, 20_000, anomaly);
        let events = assert_block_paths_match(&bytes, &mut rng, 9000, case);
        assert!(events > 4000, "case {case}: too few events to test");
    }
}

#[test]
fn block_paths_match_per_word_on_the_evk4_file() {
    let Some(path) = shared_file(EVT3_EVK4) else {
        return;
    };
    let bytes = std::fs::read(&path).unwrap();
    let data = &bytes[RawHeader::parse(&bytes).len..];
    let scalar = decode(data, Evt3Path::PerWord, TimePolicy::Monotonic, data.len());
    assert_eq!(scalar.0.len(), 1_218_618);
    for path in FAST_PATHS {
        let fast = decode(data, path, TimePolicy::Monotonic, 16 * 1024);
        assert!(fast == scalar, "{path:?} differs from the per-word decoder");
    }
}
