//! Recorded V4L2 buffers as a [`BufferSource`]: the bytes and metadata a driver delivered,
//! replayed through the same camera code as a live device.
use std::collections::VecDeque;
use std::path::Path;
use std::time::Duration;

use super::source::{BufferMeta, BufferSource, NegotiatedFormat};
use crate::device::DeviceError;
use crate::formats::FormatError;

/// Buffers recorded from a V4L2 device, in order.
pub struct RecordedBuffers {
    name: String,
    format: NegotiatedFormat,
    exposure_us: f64,
    frame_rate_hz: f64,
    buffers: VecDeque<(BufferMeta, Vec<u8>)>,
    running: bool,
}

impl RecordedBuffers {
    /// An empty recording of `format`, made with `exposure_us` at `frame_rate_hz` (what
    /// [`BufferSource::configure`] reports: a recording cannot change them).
    pub fn new(name: &str, format: NegotiatedFormat, exposure_us: f64, frame_rate_hz: f64) -> Self {
        Self {
            name: name.to_string(),
            format,
            exposure_us,
            frame_rate_hz,
            buffers: VecDeque::new(),
            running: false,
        }
    }

    pub fn push(&mut self, meta: BufferMeta, bytes: Vec<u8>) {
        self.buffers.push_back((meta, bytes));
    }

    /// Reads a raw dump (the buffers back to back, as `v4l2-ctl --stream-mmap --stream-to=`
    /// writes them) and its index: one `sequence,timestamp_us,flags,bytes` line per buffer
    /// (`flags` in hex with `0x`, or decimal; `#` starts a comment).
    pub fn load(
        dump: &Path,
        index: &Path,
        format: NegotiatedFormat,
        exposure_us: f64,
        frame_rate_hz: f64,
    ) -> Result<Self, FormatError> {
        let data = std::fs::read(dump).map_err(|e| FormatError::io(dump, e))?;
        let text = std::fs::read_to_string(index).map_err(|e| FormatError::io(index, e))?;
        let mut out = Self::new(
            &dump.display().to_string(),
            format,
            exposure_us,
            frame_rate_hz,
        );
        let mut at = 0usize;
        let mut offset = 0u64;
        for (n, line) in text.split_inclusive('\n').enumerate() {
            let line_offset = offset;
            offset += line.len() as u64;
            let content = line.split('#').next().unwrap_or("").trim();
            if content.is_empty() || content.starts_with("sequence") {
                continue;
            }
            let bad = |field: &str, value: &str| {
                FormatError::invalid(
                    index,
                    line_offset,
                    format!("line {} {field}", n + 1),
                    value,
                    "expected `sequence,timestamp_us,flags,bytes` (integers)",
                )
            };
            let f: Vec<&str> = content.split(',').map(str::trim).collect();
            let field = |i: usize, name: &str| f.get(i).copied().ok_or_else(|| bad(name, ""));
            let sequence = field(0, "sequence")?;
            let sequence: u32 = sequence.parse().map_err(|_| bad("sequence", sequence))?;
            let ts = field(1, "timestamp_us")?;
            let timestamp_us: i64 = ts.parse().map_err(|_| bad("timestamp_us", ts))?;
            let fl = field(2, "flags")?;
            let flags = match fl.strip_prefix("0x") {
                Some(hex) => u32::from_str_radix(hex, 16),
                None => fl.parse(),
            }
            .map_err(|_| bad("flags", fl))?;
            let len = field(3, "bytes")?;
            let len: usize = len.parse().map_err(|_| bad("bytes", len))?;
            let Some(bytes) = data.get(at..at + len) else {
                return Err(FormatError::invalid(
                    dump,
                    at as u64,
                    format!("buffer of index line {}", n + 1),
                    len,
                    format!(
                        "the dump has only {} bytes left",
                        data.len() - at.min(data.len())
                    ),
                ));
            };
            out.push(
                BufferMeta {
                    sequence,
                    timestamp_us,
                    flags,
                },
                bytes.to_vec(),
            );
            at += len;
        }
        if at != data.len() {
            return Err(FormatError::invalid(
                dump,
                at as u64,
                "dump length",
                data.len(),
                format!("the index accounts for {at} bytes"),
            ));
        }
        Ok(out)
    }

    pub fn remaining(&self) -> usize {
        self.buffers.len()
    }
}

impl BufferSource for RecordedBuffers {
    fn name(&self) -> &str {
        &self.name
    }

    fn format(&self) -> NegotiatedFormat {
        self.format
    }

    fn configure(&mut self, _: f64, _: f64) -> Result<(f64, f64), DeviceError> {
        Ok((self.exposure_us, self.frame_rate_hz))
    }

    fn start(&mut self) -> Result<(), DeviceError> {
        self.running = true;
        Ok(())
    }

    fn stop(&mut self) -> Result<(), DeviceError> {
        self.running = false;
        Ok(())
    }

    fn next_buffer(
        &mut self,
        _: Duration,
        consume: &mut dyn FnMut(&BufferMeta, &[u8]),
    ) -> Result<(), DeviceError> {
        let Some((meta, bytes)) = self.buffers.pop_front() else {
            return Err(DeviceError::EndOfStream {
                device: self.name.clone(),
            });
        };
        consume(&meta, &bytes);
        Ok(())
    }
}
