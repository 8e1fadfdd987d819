//! Simulated events as an EVT 3.0 `.raw` file, through the rig's encoder.
use std::path::Path;

use evshutter_rig::formats::file::EventWriter;
use evshutter_rig::formats::{EventFormat, FormatError};
use evshutter_rig::{EventBuffer, Geometry, TriggerEvent};

/// Writes `events` (time-sorted, as the simulator produces them) and optional `triggers` to an
/// EVT 3.0 `.raw` file with a header for `geometry`. Times must be non-negative (EVT clocks
/// start at 0); the writer refuses events outside the geometry.
pub fn write_evt3(
    path: &Path,
    geometry: Geometry,
    events: &EventBuffer,
    triggers: &[TriggerEvent],
) -> Result<(), FormatError> {
    let mut writer = EventWriter::create(path, EventFormat::Evt3, Some(geometry), None)?;
    writer.write(events.as_slice(), triggers)?;
    writer.finish()
}
