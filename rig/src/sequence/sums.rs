//! `events.sums`: CRC-32 of every block of `events.raw`, written when a recording finishes.
//!
//! The seek index says where to resume decoding, but nothing in EVT 3.0 says whether the words
//! are the ones that were written: one flipped TIME_HIGH bit moves every later event by seconds
//! and decodes without a complaint. The sums let a reader prove a complete sequence's stream is
//! byte for byte what the recorder wrote (`info --verify`, `replay` and `correct` check them).
//!
//! Text, one value per line (so `diff` shows which block changed):
//!
//! ```text
//! evshutter-sums 1
//! block_bytes 1048576
//! file_bytes 27095580
//! 3a1f09c2        CRC-32 of bytes 0..1048576 (the header included)
//! …               one line per block; the last block is the file's remainder
//! ```
//!
//! The file is written after `events.raw` is closed (the stream is read back once: a sequential
//! read of a file that is in the page cache), before the completion marker. A recording that
//! stopped has no sums: its last checkpoint is what a reader can trust.
use std::fs::File;
use std::io::Read;
use std::path::Path;

use super::durable::{write_atomic, Durability};
use crate::formats::FormatError;

/// File name, beside `events.raw`.
pub const SUMS_FILE: &str = "events.sums";
/// Bytes per checksummed block.
pub const BLOCK_BYTES: u64 = 1 << 20;
const MAGIC: &str = "evshutter-sums 1";

/// The checksums of one `events.raw`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BlockSums {
    pub block_bytes: u64,
    pub file_bytes: u64,
    pub crcs: Vec<u32>,
}

/// A block whose bytes differ from what was written.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BadBlock {
    pub index: u64,
    pub start: u64,
    pub end: u64,
}

/// What checking `events.raw` against its sums found.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SumsCheck {
    pub blocks: u64,
    /// `events.raw`'s size now, when it differs from the recorded one.
    pub size_mismatch: Option<(u64, u64)>,
    pub bad: Vec<BadBlock>,
}

impl SumsCheck {
    pub fn ok(&self) -> bool {
        self.size_mismatch.is_none() && self.bad.is_empty()
    }

    /// One sentence per problem, naming byte ranges.
    pub fn problems(&self) -> Vec<String> {
        let mut out = Vec::new();
        if let Some((recorded, found)) = self.size_mismatch {
            out.push(format!(
                "events.raw has {found} bytes, events.sums records {recorded}"
            ));
        }
        for b in self.bad.iter().take(8) {
            out.push(format!(
                "events.raw bytes {}..{} (block {}) fail their CRC-32 in events.sums: the stream was changed after it was written",
                b.start, b.end, b.index
            ));
        }
        if self.bad.len() > 8 {
            out.push(format!("… {} more blocks fail", self.bad.len() - 8));
        }
        out
    }
}

/// Computes the sums of the file at `path`.
pub fn compute(path: &Path) -> Result<BlockSums, FormatError> {
    let mut file = File::open(path).map_err(|e| FormatError::io(path, e))?;
    let mut buf = vec![0u8; BLOCK_BYTES as usize];
    let mut crcs = Vec::new();
    let mut file_bytes = 0u64;
    loop {
        let n = read_block(&mut file, &mut buf).map_err(|e| FormatError::io(path, e))?;
        if n == 0 {
            break;
        }
        crcs.push(crc32fast::hash(&buf[..n]));
        file_bytes += n as u64;
        if n < buf.len() {
            break;
        }
    }
    Ok(BlockSums {
        block_bytes: BLOCK_BYTES,
        file_bytes,
        crcs,
    })
}

/// Reads up to `buf.len()` bytes (fewer only at the end of the file).
fn read_block(file: &mut File, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match file.read(&mut buf[n..])? {
            0 => break,
            k => n += k,
        }
    }
    Ok(n)
}

/// Computes the sums of `dir/events.raw` and stores them in `dir/events.sums`.
pub fn write_for(dir: &Path, durability: Durability) -> Result<BlockSums, FormatError> {
    let sums = compute(&dir.join(super::EVENTS_FILE))?;
    let mut text = format!(
        "{MAGIC}\nblock_bytes {}\nfile_bytes {}\n",
        sums.block_bytes, sums.file_bytes
    );
    for c in &sums.crcs {
        text.push_str(&format!("{c:08x}\n"));
    }
    write_atomic(&dir.join(SUMS_FILE), text.as_bytes(), durability)?;
    Ok(sums)
}

/// Reads `dir/events.sums`; `Ok(None)` when there is none (a recording that stopped, or one
/// written before the sums existed).
pub fn load(dir: &Path) -> Result<Option<BlockSums>, FormatError> {
    let path = dir.join(SUMS_FILE);
    let text = match std::fs::read(&path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(FormatError::io(&path, e)),
    };
    let text = String::from_utf8(text)
        .map_err(|_| FormatError::unusable(&path, "not UTF-8 text: not a checksum file"))?;
    parse(&text, &path).map(Some)
}

fn parse(text: &str, path: &Path) -> Result<BlockSums, FormatError> {
    let lines: Vec<&str> = text.lines().collect();
    // Byte offset of each line, for errors.
    let offsets: Vec<u64> = lines
        .iter()
        .scan(0u64, |at, l| {
            let here = *at;
            *at += l.len() as u64 + 1;
            Some(here)
        })
        .collect();
    if lines.first() != Some(&MAGIC) {
        return Err(FormatError::invalid(
            path,
            0,
            "first line",
            lines.first().copied().unwrap_or(""),
            format!("expected `{MAGIC}`"),
        ));
    }
    let number = |i: usize, key: &str| -> Result<u64, FormatError> {
        let line = lines.get(i).copied().unwrap_or("");
        line.strip_prefix(key)
            .and_then(|v| v.trim().parse::<u64>().ok())
            .ok_or_else(|| {
                FormatError::invalid(
                    path,
                    offsets.get(i).copied().unwrap_or(text.len() as u64),
                    key,
                    line,
                    "expected `KEY N`, N ≥ 0",
                )
            })
    };
    let block_bytes = number(1, "block_bytes")?;
    let file_bytes = number(2, "file_bytes")?;
    if block_bytes == 0 {
        return Err(FormatError::invalid(
            path,
            offsets[1],
            "block_bytes",
            0,
            "must be positive",
        ));
    }
    let expected = file_bytes.div_ceil(block_bytes);
    let mut crcs = Vec::new();
    for (i, line) in lines.iter().enumerate().skip(3) {
        let crc = u32::from_str_radix(line.trim(), 16).map_err(|_| {
            FormatError::invalid(
                path,
                offsets[i],
                format!("line {} (CRC-32 of block {})", i + 1, i - 3),
                *line,
                "expected 8 hex digits",
            )
        })?;
        crcs.push(crc);
    }
    if crcs.len() as u64 != expected {
        return Err(FormatError::invalid(
            path,
            0,
            "block lines",
            crcs.len(),
            format!("{file_bytes} bytes in blocks of {block_bytes} make {expected}"),
        ));
    }
    Ok(BlockSums {
        block_bytes,
        file_bytes,
        crcs,
    })
}

/// Checks `events_path` against `sums`, block by block (reads the whole file once).
pub fn check(events_path: &Path, sums: &BlockSums) -> Result<SumsCheck, FormatError> {
    let found = std::fs::metadata(events_path)
        .map_err(|e| FormatError::io(events_path, e))?
        .len();
    let mut out = SumsCheck {
        blocks: sums.crcs.len() as u64,
        size_mismatch: (found != sums.file_bytes).then_some((sums.file_bytes, found)),
        bad: Vec::new(),
    };
    let mut file = File::open(events_path).map_err(|e| FormatError::io(events_path, e))?;
    let mut buf = vec![0u8; sums.block_bytes.min(64 << 20) as usize];
    for (i, &crc) in sums.crcs.iter().enumerate() {
        let start = i as u64 * sums.block_bytes;
        let want = (sums.file_bytes - start).min(sums.block_bytes) as usize;
        let mut hasher = crc32fast::Hasher::new();
        let mut left = want;
        let mut short = false;
        while left > 0 {
            let k = left.min(buf.len());
            let n = read_block(&mut file, &mut buf[..k])
                .map_err(|e| FormatError::io(events_path, e))?;
            hasher.update(&buf[..n]);
            left -= n;
            if n < k {
                short = true;
                break;
            }
        }
        if short || hasher.finalize() != crc {
            out.bad.push(BadBlock {
                index: i as u64,
                start,
                end: start + want as u64,
            });
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sums_round_trip_and_find_the_changed_block() {
        let dir = tempfile::tempdir().unwrap();
        let raw = dir.path().join(super::super::EVENTS_FILE);
        let mut bytes: Vec<u8> = (0..(BLOCK_BYTES as usize * 2 + 1000))
            .map(|i| (i * 7) as u8)
            .collect();
        std::fs::write(&raw, &bytes).unwrap();
        let written = write_for(dir.path(), Durability::Flush).unwrap();
        assert_eq!(written.crcs.len(), 3);
        let loaded = load(dir.path()).unwrap().unwrap();
        assert_eq!(loaded, written);
        assert!(check(&raw, &loaded).unwrap().ok());

        bytes[BLOCK_BYTES as usize + 5] ^= 0x10;
        std::fs::write(&raw, &bytes).unwrap();
        let c = check(&raw, &loaded).unwrap();
        assert_eq!(c.bad.len(), 1);
        assert_eq!(c.bad[0].start, BLOCK_BYTES);
        assert!(c.problems()[0].contains("block 1"));

        bytes.truncate(100);
        std::fs::write(&raw, &bytes).unwrap();
        let c = check(&raw, &loaded).unwrap();
        assert_eq!(c.size_mismatch, Some((written.file_bytes, 100)));
        assert_eq!(c.bad.len(), 3);
    }

    #[test]
    fn a_broken_sums_file_is_an_error_naming_it() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(
            dir.path().join(SUMS_FILE),
            "evshutter-sums 1\nblock_bytes 4\nfile_bytes 9\n0000000g\n",
        )
        .unwrap();
        let e = load(dir.path()).unwrap_err().to_string();
        assert!(e.contains("events.sums") && e.contains("0000000g"), "{e}");
        assert_eq!(load(tempfile::tempdir().unwrap().path()).unwrap(), None);
    }
}
