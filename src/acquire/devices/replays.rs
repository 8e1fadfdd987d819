//! Devices that replay recorded data: a whole sequence through the mock cameras, a raw stream
//! at its recorded packet boundaries, and the file an emulated EVK4 streams.
use std::path::{Path, PathBuf};
use std::sync::Arc;

use evshutter_mock::prophesee::{EmulatedCamera, EmulatedConfig};
use evshutter_mock::{ChunkedStream, MockEventCamera, MockRig, Pacing, ReplayClock, ReplayOptions};
use evshutter_rig::device::{FrameCamera, TriggerChannel};
use evshutter_rig::Geometry;

use super::{Devices, DevicesError, ReplayOpenError};

/// The mock rig replaying the sequence at `dir` (for `record --mock`, `replay`, `preview
/// --mock` and the recorder benchmark).
pub fn mock_rig(dir: &Path, replay: &ReplayOptions) -> Result<MockRig, ReplayOpenError> {
    MockRig::from_sequence(dir, replay).map_err(|source| ReplayOpenError {
        dir: dir.to_path_buf(),
        source: Box::new(source),
    })
}

/// The mock event and frame cameras replaying the sequence at `dir`.
pub(super) fn open_sequence(dir: &Path, replay: &ReplayOptions) -> Result<Devices, DevicesError> {
    let rig = mock_rig(dir, replay)?;
    Ok(Devices {
        events: Box::new(rig.events),
        frames: rig.frames.map(|f| Box::new(f) as Box<dyn FrameCamera>),
        recorded: Some(rig.reader.manifest().clone()),
        source: format!("mock replay of {}", dir.display()),
    })
}

/// The packet list beside an emulated camera's file: `NAME.chunks.txt` for `NAME.evt3`.
pub fn chunks_beside(file: &Path) -> Option<PathBuf> {
    let c = file.with_extension("chunks.txt");
    (c != file && c.is_file()).then_some(c)
}

/// The mock event camera of a raw stream; every EVT 3.0 trigger channel (0..=15) is an input,
/// since a stream does not say which ones its camera had.
pub fn open_stream(
    stream: &Path,
    chunks: &Path,
    geometry: Option<Geometry>,
    pacing: Pacing,
    faults: evshutter_mock::EventFaults,
) -> Result<MockEventCamera, DevicesError> {
    let source = ChunkedStream::load(stream, chunks)?;
    let channels = (0..16)
        .map(|id| TriggerChannel {
            id,
            name: format!("channel {id}"),
        })
        .collect();
    let clock = Arc::new(ReplayClock::new(pacing));
    Ok(MockEventCamera::from_chunks(
        source, geometry, channels, clock, faults,
    )?)
}

/// The emulated camera streaming `file` (cut at the packet sizes of `chunks`).
pub(super) fn open_emulated(
    file: &Path,
    chunks: Option<&Path>,
    config: &EmulatedConfig,
) -> Result<EmulatedCamera, DevicesError> {
    EmulatedCamera::from_file(file, chunks, config.clone()).map_err(|source| {
        DevicesError::Emulated {
            file: file.to_path_buf(),
            source: Box::new(source),
        }
    })
}
