use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::events::{EventSlice, Geometry, TriggerEvent};
use crate::formats::common::EventFormat;
use crate::formats::csv::CsvWriter;
use crate::formats::dat::{trigger_path_for, DatKind, DatWriter};
use crate::formats::error::FormatError;
use crate::formats::raw_header::{RawHeader, TIME_BASE_KEY};
use crate::formats::{stream_encoder, StreamEncoder};

/// Writes events and triggers in any supported format, chunk by chunk.
///
/// EVT formats are written as Prophesee `.raw` files (header + stream) that Metavision, OpenEB
/// and faery open; `.dat` writes `<name>` for CD events and `<name>_trigger.dat` (from
/// `<name>_td.dat`) for triggers; CSV writes `<name>.csv` and `<name>_triggers.csv`.
/// Input must be time-sorted across calls; events outside the geometry are refused.
pub struct EventWriter {
    path: PathBuf,
    geometry: Option<Geometry>,
    sink: Sink,
    events_written: u64,
}

enum Sink {
    Raw {
        file: BufWriter<File>,
        encoder: Box<dyn StreamEncoder>,
        buf: Vec<u8>,
        /// The header, until the first time has set the stream's time base (then it is
        /// written, with the base, before the first encoded bytes).
        pending_header: Option<RawHeader>,
    },
    Dat {
        cd: DatWriter,
        triggers: Option<DatWriter>,
    },
    Csv(CsvWriter),
    #[cfg(feature = "hdf5")]
    Hdf5(crate::formats::hdf5::Hdf5Writer),
}

/// Writes `header` with the stream's time base (only where it is not 0, so most files carry no
/// key of ours).
fn write_header(
    file: &mut BufWriter<File>,
    mut header: RawHeader,
    time_base: i64,
    path: &Path,
) -> Result<(), FormatError> {
    if time_base != 0 {
        header.set(TIME_BASE_KEY, time_base.to_string());
    }
    file.write_all(&header.to_bytes())
        .map_err(|e| FormatError::io(path, e))
}

impl EventWriter {
    /// `base_header`: the header of the file being converted, kept as provenance in `.raw`.
    pub fn create(
        path: &Path,
        format: EventFormat,
        geometry: Option<Geometry>,
        base_header: Option<&RawHeader>,
    ) -> Result<Self, FormatError> {
        let sink = match format {
            EventFormat::Dat => Sink::Dat {
                cd: DatWriter::create(path, DatKind::Cd, geometry)?,
                triggers: None,
            },
            EventFormat::Csv => Sink::Csv(CsvWriter::create(path)?),
            #[cfg(feature = "hdf5")]
            EventFormat::Hdf5 => {
                Sink::Hdf5(crate::formats::hdf5::Hdf5Writer::create(path, geometry)?)
            }
            #[cfg(not(feature = "hdf5"))]
            EventFormat::Hdf5 => {
                return Err(FormatError::unusable(path, super::reader::HDF5_MISSING))
            }
            EventFormat::Evt2 | EventFormat::Evt21 { .. } | EventFormat::Evt3 => {
                let encoder = stream_encoder(format).ok_or_else(|| {
                    FormatError::unusable(path, format!("no stream encoder for {format}"))
                })?;
                let geometry = geometry.ok_or_else(|| {
                    FormatError::unusable(
                        path,
                        "a .raw file needs the sensor geometry: pass --geometry WxH",
                    )
                })?;
                let header = RawHeader::for_stream(format, geometry, base_header);
                let file = BufWriter::with_capacity(
                    1 << 20,
                    File::create(path).map_err(|e| FormatError::io(path, e))?,
                );
                Sink::Raw {
                    file,
                    encoder,
                    buf: Vec::new(),
                    pending_header: Some(header),
                }
            }
        };
        Ok(Self {
            path: path.to_path_buf(),
            geometry,
            sink,
            events_written: 0,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn write(
        &mut self,
        events: EventSlice<'_>,
        triggers: &[TriggerEvent],
    ) -> Result<(), FormatError> {
        self.check_geometry(events)?;
        match &mut self.sink {
            Sink::Raw {
                file,
                encoder,
                buf,
                pending_header,
            } => {
                buf.clear();
                encoder
                    .encode(events, triggers, buf)
                    .map_err(|e| FormatError::encode(&self.path, e))?;
                if let Some(base) = encoder.time_base_us() {
                    if let Some(header) = pending_header.take() {
                        write_header(file, header, base, &self.path)?;
                    }
                }
                file.write_all(buf)
                    .map_err(|e| FormatError::io(&self.path, e))?;
            }
            Sink::Dat { cd, triggers: tw } => {
                cd.write_events(events)?;
                if !triggers.is_empty() {
                    if tw.is_none() {
                        let trigger_path = trigger_path_for(&self.path);
                        *tw = Some(DatWriter::create(
                            &trigger_path,
                            DatKind::Trigger,
                            self.geometry,
                        )?);
                    }
                    if let Some(tw) = tw {
                        tw.write_triggers(triggers)?;
                    }
                }
            }
            Sink::Csv(w) => {
                w.write_events(events)?;
                w.write_triggers(triggers)?;
            }
            #[cfg(feature = "hdf5")]
            Sink::Hdf5(w) => w.write(events, triggers)?,
        }
        self.events_written += events.len() as u64;
        Ok(())
    }

    fn check_geometry(&self, events: EventSlice<'_>) -> Result<(), FormatError> {
        let Some(g) = self.geometry else {
            return Ok(());
        };
        if let Some(i) = (0..events.len()).find(|&i| !g.contains(events.x[i], events.y[i])) {
            return Err(FormatError::unusable(
                &self.path,
                format!(
                    "event {}: (x, y) = ({}, {}) lies outside the geometry {g}",
                    self.events_written + i as u64,
                    events.x[i],
                    events.y[i]
                ),
            ));
        }
        Ok(())
    }

    /// Flushes and syncs everything to disk.
    pub fn finish(self) -> Result<(), FormatError> {
        match self.sink {
            Sink::Raw {
                mut file,
                pending_header,
                ..
            } => {
                if let Some(header) = pending_header {
                    write_header(&mut file, header, 0, &self.path)?;
                }
                let file = file
                    .into_inner()
                    .map_err(|e| FormatError::io(&self.path, e.into_error()))?;
                file.sync_all().map_err(|e| FormatError::io(&self.path, e))
            }
            Sink::Dat { cd, triggers } => {
                cd.finish()?;
                triggers.map_or(Ok(()), DatWriter::finish)
            }
            Sink::Csv(w) => w.finish(),
            #[cfg(feature = "hdf5")]
            Sink::Hdf5(w) => w.finish(),
        }
    }
}
