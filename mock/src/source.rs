//! Where a mock event camera's packets come from: a raw EVT stream with its recorded USB packet
//! sizes and arrival times, or the `events.raw` of a sequence.
use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use evshutter_rig::events::{EventBuffer, Geometry};
use evshutter_rig::formats::evt3::Evt3Decoder;
use evshutter_rig::formats::raw_header::RawHeader;
use evshutter_rig::formats::{FormatError, StreamDecoder, TimePolicy};
use evshutter_rig::sequence::SequenceReader;

/// One packet as recorded.
pub(crate) struct SourcePacket {
    pub bytes: Vec<u8>,
    /// Recorded host arrival time, ns.
    pub host_ns: i64,
    /// When it is due, ns after the replay's origin.
    pub due_ns: u64,
}

pub(crate) trait PacketSource: Send {
    fn next_packet(&mut self) -> Result<Option<SourcePacket>, FormatError>;
}

/// A raw EVT byte stream with the sizes and host arrival times of the USB packets it came in.
#[derive(Clone, Debug)]
pub struct ChunkedStream {
    path: PathBuf,
    bytes: Vec<u8>,
    /// (host arrival ns, byte count) per packet.
    chunks: Vec<(i64, usize)>,
    /// The `.raw` header the stream had, if any (its length was skipped).
    header: Option<RawHeader>,
}

impl ChunkedStream {
    /// Reads `stream` (a headerless EVT stream, or a `.raw` file whose `%` header is skipped)
    /// and `chunks`: one line per packet, `host_time_ns byte_count`; `#` starts a comment. The
    /// byte counts must add up to the stream's length.
    pub fn load(stream: &Path, chunks: &Path) -> Result<Self, FormatError> {
        let mut bytes = std::fs::read(stream).map_err(|e| FormatError::io(stream, e))?;
        let header = RawHeader::parse(&bytes);
        let header = (header.len > 0).then(|| {
            bytes.drain(..header.len);
            header
        });
        let text = std::fs::read_to_string(chunks).map_err(|e| FormatError::io(chunks, e))?;
        let mut list = Vec::new();
        let mut offset = 0u64;
        for (n, line) in text.split_inclusive('\n').enumerate() {
            let at = offset;
            offset += line.len() as u64;
            let content = line.split('#').next().unwrap_or("").trim();
            if content.is_empty() {
                continue;
            }
            let mut fields = content.split_whitespace();
            let mut field = |name: &str| {
                let v = fields.next().unwrap_or("");
                v.parse::<i64>()
                    .ok()
                    .filter(|&x| name != "byte_count" || x >= 0)
                    .ok_or_else(|| {
                        FormatError::invalid(
                            chunks,
                            at,
                            format!("line {} {name}", n + 1),
                            v,
                            "expected `host_time_ns byte_count` (integers)",
                        )
                    })
            };
            let host_ns = field("host_time_ns")?;
            let len = field("byte_count")? as usize;
            list.push((host_ns, len));
        }
        Self::from_parts(stream, bytes, list, header, chunks)
    }

    /// Cuts `bytes` into packets of `packet_bytes` (for a stream without recorded packets),
    /// all stamped `host_ns`.
    pub fn fixed_size(path: &Path, bytes: Vec<u8>, packet_bytes: usize, host_ns: i64) -> Self {
        let n = packet_bytes.max(1);
        let chunks = (0..bytes.len().div_ceil(n))
            .map(|i| (host_ns, n.min(bytes.len() - i * n)))
            .collect();
        Self {
            path: path.to_path_buf(),
            bytes,
            chunks,
            header: None,
        }
    }

    fn from_parts(
        path: &Path,
        bytes: Vec<u8>,
        chunks: Vec<(i64, usize)>,
        header: Option<RawHeader>,
        chunks_path: &Path,
    ) -> Result<Self, FormatError> {
        let total: u128 = chunks.iter().map(|c| c.1 as u128).sum();
        if total != bytes.len() as u128 {
            return Err(FormatError::invalid(
                chunks_path,
                0,
                "sum of byte counts",
                total,
                format!("the stream {} has {} bytes", path.display(), bytes.len()),
            ));
        }
        Ok(Self {
            path: path.to_path_buf(),
            bytes,
            chunks,
            header,
        })
    }

    pub fn packets(&self) -> usize {
        self.chunks.len()
    }

    /// (host ns, byte count) of each recorded packet.
    pub fn chunks(&self) -> &[(i64, usize)] {
        &self.chunks
    }

    pub fn bytes(&self) -> &[u8] {
        &self.bytes
    }

    pub fn header(&self) -> Option<&RawHeader> {
        self.header.as_ref()
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    pub(crate) fn into_source(self) -> ChunkSource {
        ChunkSource {
            stream: self,
            next: 0,
            pos: 0,
        }
    }
}

pub(crate) struct ChunkSource {
    stream: ChunkedStream,
    next: usize,
    pos: usize,
}

impl PacketSource for ChunkSource {
    fn next_packet(&mut self) -> Result<Option<SourcePacket>, FormatError> {
        let Some(&(host_ns, len)) = self.stream.chunks.get(self.next) else {
            return Ok(None);
        };
        let origin = self.stream.chunks[0].0;
        let bytes = self.stream.bytes[self.pos..self.pos + len].to_vec();
        self.next += 1;
        self.pos += len;
        Ok(Some(SourcePacket {
            bytes,
            host_ns,
            due_ns: host_ns.saturating_sub(origin).max(0) as u64,
        }))
    }
}

/// The `events.raw` of a sequence, cut at its index entries and at most every `packet_bytes`,
/// each packet due at the time of its last event (decoded on the way).
pub(crate) struct SequenceSource {
    path: PathBuf,
    file: File,
    pos: u64,
    end: u64,
    cuts: Vec<u64>,
    packet_bytes: u64,
    decoder: Evt3Decoder,
    scratch: EventBuffer,
    scratch_triggers: Vec<evshutter_rig::events::TriggerEvent>,
    last_t: i64,
    origin_us: i64,
    host_origin_ns: i64,
}

impl SequenceSource {
    pub fn new(
        reader: &SequenceReader,
        packet_bytes: usize,
        origin_us: i64,
        host_origin_ns: i64,
    ) -> Result<Self, FormatError> {
        let path = reader.events_path();
        let range = reader.stream_range();
        let mut file = File::open(&path).map_err(|e| FormatError::io(&path, e))?;
        file.seek(SeekFrom::Start(range.start))
            .map_err(|e| FormatError::io(&path, e))?;
        let geometry: Geometry = reader.geometry();
        Ok(Self {
            path,
            file,
            pos: range.start,
            end: range.end,
            cuts: reader.index().iter().map(|e| e.offset).collect(),
            // Whole words only.
            packet_bytes: (packet_bytes.max(2) & !1) as u64,
            decoder: Evt3Decoder::new(Some(geometry), TimePolicy::Monotonic)
                .with_time_base(reader.time_base_us()),
            scratch: EventBuffer::new(),
            scratch_triggers: Vec::new(),
            last_t: origin_us,
            origin_us,
            host_origin_ns,
        })
    }
}

impl PacketSource for SequenceSource {
    fn next_packet(&mut self) -> Result<Option<SourcePacket>, FormatError> {
        if self.pos >= self.end {
            return Ok(None);
        }
        let next_cut = self.cuts[self.cuts.partition_point(|&c| c <= self.pos)..]
            .first()
            .copied()
            .unwrap_or(u64::MAX);
        let stop = (self.pos + self.packet_bytes).min(next_cut).min(self.end);
        let mut bytes = vec![0u8; (stop - self.pos) as usize];
        self.file
            .read_exact(&mut bytes)
            .map_err(|e| FormatError::io(&self.path, e))?;
        self.pos = stop;
        self.scratch.clear();
        self.scratch_triggers.clear();
        self.decoder
            .decode(&bytes, &mut self.scratch, &mut self.scratch_triggers);
        let t = [
            self.scratch.t.last().copied(),
            self.scratch_triggers.last().map(|t| t.t),
        ]
        .into_iter()
        .flatten()
        .max();
        if let Some(t) = t {
            self.last_t = self.last_t.max(t);
        }
        let due_ns =
            (self.last_t.saturating_sub(self.origin_us).max(0) as u64).saturating_mul(1000);
        Ok(Some(SourcePacket {
            bytes,
            host_ns: self.host_origin_ns.saturating_add(due_ns as i64),
            due_ns,
        }))
    }
}
