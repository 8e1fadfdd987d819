//! Property: any time-sorted stream survives encode → decode unchanged in every EVT format, for
//! every way the bytes are split (1 byte, odd sizes, 16 KiB USB-like chunks).
use evshutter_rig::formats::evt2::{Evt2Decoder, Evt2Encoder};
use evshutter_rig::formats::evt21::{Evt21Decoder, Evt21Encoder};
use evshutter_rig::formats::evt3::{Evt3Decoder, Evt3Encoder};
use evshutter_rig::formats::{StreamDecoder, StreamEncoder, TimePolicy};
use evshutter_rig::{EventBuffer, Geometry, TriggerEvent};
use proptest::prelude::*;

const GEOMETRY: Geometry = Geometry::new(1280, 720);

/// One piece of a synthetic stream.
#[derive(Clone, Debug)]
enum Piece {
    /// Time advances by `gap` µs (gaps up to 2^36 cross EVT3 and EVT2 clock wraps).
    Gap(i64),
    /// A single event.
    Single {
        x: u16,
        y: u16,
        on: bool,
    },
    /// A run at one time and row with increasing x (what vectors encode), `step` apart.
    Run {
        x0: u16,
        y: u16,
        on: bool,
        len: u16,
        step: u16,
    },
    Trigger {
        channel: u8,
        rising: bool,
    },
}

fn piece() -> impl Strategy<Value = Piece> {
    prop_oneof![
        3 => (0i64..64).prop_map(Piece::Gap),
        1 => (0i64..(1 << 14)).prop_map(Piece::Gap),
        1 => (0i64..(1 << 26)).prop_map(Piece::Gap),
        1 => prop_oneof![Just((1i64 << 34) - 3), Just(1i64 << 24), (0i64..(1 << 36))].prop_map(Piece::Gap),
        6 => (0u16..1280, 0u16..720, any::<bool>()).prop_map(|(x, y, on)| Piece::Single { x, y, on }),
        4 => (0u16..1200, 0u16..720, any::<bool>(), 1u16..80, 1u16..4)
            .prop_map(|(x0, y, on, len, step)| Piece::Run { x0, y, on, len, step }),
        1 => (0u8..16, any::<bool>()).prop_map(|(channel, rising)| Piece::Trigger { channel, rising }),
    ]
}

fn build(start: i64, pieces: &[Piece]) -> (EventBuffer, Vec<TriggerEvent>) {
    let mut events = EventBuffer::new();
    let mut triggers = Vec::new();
    let mut t = start;
    for p in pieces {
        match *p {
            Piece::Gap(g) => t += g,
            Piece::Single { x, y, on } => events.push(x, y, t, on),
            Piece::Run {
                x0,
                y,
                on,
                len,
                step,
            } => {
                let mut x = x0;
                for _ in 0..len {
                    if x >= GEOMETRY.width {
                        break;
                    }
                    events.push(x, y, t, on);
                    x += step;
                }
            }
            Piece::Trigger { channel, rising } => {
                triggers.push(TriggerEvent { t, channel, rising })
            }
        }
    }
    (events, triggers)
}

#[derive(Clone, Copy, Debug)]
enum Codec {
    Evt3,
    Evt2,
    Evt21 { legacy: bool },
}

/// The stream and its time base (what a file's `% evshutter_time_base_us` header carries).
fn encode(codec: Codec, events: &EventBuffer, triggers: &[TriggerEvent]) -> (Vec<u8>, i64) {
    let mut out = Vec::new();
    let (result, base) = match codec {
        Codec::Evt3 => {
            let mut e = Evt3Encoder::new();
            (
                e.encode(events.as_slice(), triggers, &mut out),
                e.time_base_us(),
            )
        }
        Codec::Evt2 => {
            let mut e = Evt2Encoder::new();
            (
                e.encode(events.as_slice(), triggers, &mut out),
                e.time_base_us(),
            )
        }
        Codec::Evt21 { legacy } => {
            let mut e = Evt21Encoder::new(legacy);
            (
                e.encode(events.as_slice(), triggers, &mut out),
                e.time_base_us(),
            )
        }
    };
    result.expect("sorted input encodes");
    (out, base.unwrap_or(0))
}

fn decoder(codec: Codec, base: i64) -> Box<dyn StreamDecoder> {
    let g = Some(GEOMETRY);
    let p = TimePolicy::Monotonic;
    match codec {
        Codec::Evt3 => Box::new(Evt3Decoder::new(g, p).with_time_base(base)),
        Codec::Evt2 => Box::new(Evt2Decoder::new(g, p).with_time_base(base)),
        Codec::Evt21 { legacy } => Box::new(Evt21Decoder::new(g, p, legacy).with_time_base(base)),
    }
}

/// Decodes `bytes` (time base `base`) fed in pieces of the sizes `sizes` yields (cycled).
fn decode_split(
    codec: Codec,
    (bytes, base): &(Vec<u8>, i64),
    sizes: &[usize],
) -> (EventBuffer, Vec<TriggerEvent>) {
    let mut d = decoder(codec, *base);
    let mut events = EventBuffer::new();
    let mut triggers = Vec::new();
    let mut pos = 0;
    let mut k = 0;
    while pos < bytes.len() {
        let n = sizes[k % sizes.len()].max(1).min(bytes.len() - pos);
        d.decode(&bytes[pos..pos + n], &mut events, &mut triggers);
        pos += n;
        k += 1;
    }
    d.finish();
    let s = d.stats();
    assert!(
        !s.lost_data(),
        "{codec:?}: decoder reported lost data: {:?}",
        s.anomalies()
    );
    assert_eq!(s.time_regressions, 0, "{codec:?}");
    assert_eq!(s.cd_events as usize, events.len());
    (events, triggers)
}

const CODECS: [Codec; 4] = [
    Codec::Evt3,
    Codec::Evt2,
    Codec::Evt21 { legacy: true },
    Codec::Evt21 { legacy: false },
];

proptest! {
    #![proptest_config(ProptestConfig::with_cases(crate::common::proptest_cases(48)))]

    #[test]
    fn encode_decode_is_identity_for_every_split(
        start in prop_oneof![Just(0i64), 0i64..(1 << 24), 0i64..(1i64 << 40)],
        pieces in prop::collection::vec(piece(), 1..400),
        odd in prop::collection::vec(1usize..97, 1..8),
    ) {
        let (events, triggers) = build(start, &pieces);
        for codec in CODECS {
            let bytes = encode(codec, &events, &triggers);
            for sizes in [vec![bytes.0.len().max(1)], vec![1], odd.clone(), vec![16 * 1024]] {
                let (ev, tr) = decode_split(codec, &bytes, &sizes);
                prop_assert_eq!(&ev, &events, "{:?} split {:?}", codec, &sizes[..sizes.len().min(4)]);
                prop_assert_eq!(&tr, &triggers, "{:?}", codec);
            }
        }
    }
}

#[test]
fn evt3_vectors_pay_off_on_dense_runs() {
    let mut events = EventBuffer::new();
    for x in 0..1200u16 {
        events.push(x, 5, 1000, true);
    }
    let bytes = encode(Codec::Evt3, &events, &[]);
    // 1200 events in 100 runs of 12 bits: ~2 words per 12 events instead of 1 word per event.
    assert!(bytes.0.len() / 2 < 1200 / 4, "{} words", bytes.0.len() / 2);
    let (ev, _) = decode_split(Codec::Evt3, &bytes, &[7]);
    assert_eq!(ev, events);
}

#[test]
fn huge_time_offsets_survive_in_every_format() {
    let mut events = EventBuffer::new();
    let base = (1i64 << 40) + 12_345;
    events.push(1, 2, base, true);
    events.push(3, 4, base + (1 << 35), false);
    let triggers = vec![TriggerEvent {
        t: base + 5,
        channel: 3,
        rising: true,
    }];
    for codec in CODECS {
        let bytes = encode(codec, &events, &triggers);
        let (ev, tr) = decode_split(codec, &bytes, &[16 * 1024]);
        assert_eq!(ev, events, "{codec:?}");
        assert_eq!(tr, triggers, "{codec:?}");
        // The stream starts at its first event: the 2⁴⁰ µs offset costs nothing (bridged from 0
        // it took 512 KiB in EVT 3.0), the 2³⁵ µs gap 2048 wraps of 4 words (16 KiB) at most.
        assert!(
            bytes.0.len() < 20 << 10,
            "{codec:?}: {} bytes",
            bytes.0.len()
        );
        assert!(
            bytes.1 > 0 && bytes.1 <= base,
            "{codec:?}: time base {}",
            bytes.1
        );
    }
}

#[test]
fn encoders_refuse_unsorted_negative_and_oversized_input() {
    let mut events = EventBuffer::new();
    events.push(1, 1, 10, true);
    events.push(1, 1, 9, true);
    for codec in CODECS {
        let mut out = Vec::new();
        let err = match codec {
            Codec::Evt3 => Evt3Encoder::new().encode(events.as_slice(), &[], &mut out),
            Codec::Evt2 => Evt2Encoder::new().encode(events.as_slice(), &[], &mut out),
            Codec::Evt21 { legacy } => {
                Evt21Encoder::new(legacy).encode(events.as_slice(), &[], &mut out)
            }
        }
        .unwrap_err();
        assert!(err.to_string().contains("event 1"), "{err}");
    }
    let mut neg = EventBuffer::new();
    neg.push(0, 0, -1, false);
    assert!(Evt3Encoder::new()
        .encode(neg.as_slice(), &[], &mut Vec::new())
        .is_err());
    let mut wide = EventBuffer::new();
    wide.push(4000, 0, 0, false);
    let err = Evt2Encoder::new()
        .encode(wide.as_slice(), &[], &mut Vec::new())
        .unwrap_err();
    assert!(err.to_string().contains("x = 4000"), "{err}");
    let trig = [TriggerEvent {
        t: 0,
        channel: 16,
        rising: true,
    }];
    let err = Evt3Encoder::new()
        .encode(EventBuffer::new().as_slice(), &trig, &mut Vec::new())
        .unwrap_err();
    assert!(err.to_string().contains("trigger channel = 16"), "{err}");
}
