use sha3::{Digest, Sha3_224};

use super::EventSlice;

/// Per-field SHA3-224 digests over CD events in stream order, in faery's test-suite convention
/// (`../shared/data/README.md`): `t` as u64 LE µs, `x`/`y` as u16 LE, `on` as one byte (1 = ON).
///
/// Two files hold the same events exactly when all four digests agree, whatever their format.
/// The hashers are incremental, so a file of any size is digested while it streams.
#[derive(Clone, Default)]
pub struct FieldDigests {
    t: Sha3_224,
    x: Sha3_224,
    y: Sha3_224,
    on: Sha3_224,
    scratch: Vec<u8>,
}

/// The four finished digests as lowercase hex.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DigestHex {
    pub t: String,
    pub x: String,
    pub y: String,
    pub on: String,
}

impl FieldDigests {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn update(&mut self, events: EventSlice<'_>) {
        let s = &mut self.scratch;
        s.clear();
        s.reserve(events.len() * 8);
        for &t in events.t {
            s.extend_from_slice(&(t as u64).to_le_bytes());
        }
        self.t.update(&s[..]);
        s.clear();
        for &x in events.x {
            s.extend_from_slice(&x.to_le_bytes());
        }
        self.x.update(&s[..]);
        s.clear();
        for &y in events.y {
            s.extend_from_slice(&y.to_le_bytes());
        }
        self.y.update(&s[..]);
        s.clear();
        s.extend(events.on.iter().map(|&on| on as u8));
        self.on.update(&s[..]);
    }

    pub fn finish(self) -> DigestHex {
        DigestHex {
            t: hex(&self.t.finalize()),
            x: hex(&self.x.finalize()),
            y: hex(&self.y.finalize()),
            on: hex(&self.on.finalize()),
        }
    }
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::events::EventBuffer;

    #[test]
    fn empty_digest_is_sha3_224_of_nothing() {
        let d = FieldDigests::new().finish();
        assert_eq!(
            d.t,
            "6b4e03423667dbb73b6e15454f0eb1abd4597f9a1b078e3f5b5a6bc7"
        );
    }

    #[test]
    fn split_updates_equal_one_update() {
        let mut b = EventBuffer::new();
        for i in 0..100u16 {
            b.push(i, i / 3, i as i64 * 7, i % 3 == 0);
        }
        let mut whole = FieldDigests::new();
        whole.update(b.as_slice());
        let mut parts = FieldDigests::new();
        parts.update(b.as_slice().range(0, 33));
        parts.update(b.as_slice().range(33, 100));
        assert_eq!(whole.finish(), parts.finish());
    }
}
