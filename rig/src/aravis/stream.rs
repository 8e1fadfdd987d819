//! The Aravis stream and its buffer pool: a fixed set of buffers the stream fills and the
//! camera pushes back after converting each frame, with Aravis's own loss counters.
use aravis::prelude::*;
use aravis::{Buffer, Camera, Stream};

use crate::device::DeviceError;

/// Aravis's stream counters (GigE-only ones stay 0 on USB3 Vision and Fake streams).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct StreamStats {
    pub completed_buffers: u64,
    /// Buffers that ended in an error (missing packets, size mismatch, …).
    pub failures: u64,
    /// Frames that arrived while no buffer was free.
    pub underruns: u64,
    pub timeouts: u64,
    pub aborted: u64,
    /// Frames the camera sent that never reached a buffer (GigE block-id gaps).
    pub missing_frames: u64,
    pub size_mismatch_errors: u64,
    pub received_packets: u64,
    pub missing_packets: u64,
    pub error_packets: u64,
    pub resend_requests: u64,
    pub resent_packets: u64,
    pub transferred_bytes: u64,
}

pub(crate) struct AravisStream {
    stream: Stream,
    /// Names of the counters this stream type has.
    infos: Vec<String>,
}

impl AravisStream {
    /// A stream with `buffers` buffers of `payload` bytes pushed to it.
    pub fn new(
        cam: &Camera,
        name: &str,
        buffers: usize,
        payload: usize,
    ) -> Result<Self, DeviceError> {
        let stream = cam.create_stream().map_err(|e| DeviceError::Unsupported {
            device: name.to_string(),
            what: format!("a stream: {}", e.message()),
        })?;
        for _ in 0..buffers.max(2) {
            stream.push_buffer(Buffer::new_allocate(payload));
        }
        let infos = (0..stream.n_infos())
            .filter_map(|i| stream.info_name(i).map(|s| s.to_string()))
            .collect();
        Ok(Self { stream, infos })
    }

    pub fn pop(&self, timeout_us: u64) -> Option<Buffer> {
        self.stream.timeout_pop_buffer(timeout_us)
    }

    pub fn push(&self, buffer: Buffer) {
        self.stream.push_buffer(buffer);
    }

    fn info(&self, name: &str) -> u64 {
        if self.infos.iter().any(|i| i == name) {
            self.stream.info_uint64_by_name(name)
        } else {
            0
        }
    }

    pub fn underruns(&self) -> u64 {
        self.info("n_underruns")
    }

    pub fn stats(&self) -> StreamStats {
        StreamStats {
            completed_buffers: self.info("n_completed_buffers"),
            failures: self.info("n_failures"),
            underruns: self.info("n_underruns"),
            timeouts: self.info("n_timeouts"),
            aborted: self.info("n_aborted"),
            missing_frames: self.info("n_missing_frames"),
            size_mismatch_errors: self.info("n_size_mismatch_errors"),
            received_packets: self.info("n_received_packets"),
            missing_packets: self.info("n_missing_packets"),
            error_packets: self.info("n_error_packets"),
            resend_requests: self.info("n_resend_requests"),
            resent_packets: self.info("n_resent_packets"),
            transferred_bytes: self.info("n_transferred_bytes"),
        }
    }
}
