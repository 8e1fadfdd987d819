//! The one place a stream format becomes its decoder (files, cameras, the recorder and the
//! benchmarks all ask here, so a new stream format is one more arm in one match).
use super::evt2::Evt2Decoder;
use super::evt21::Evt21Decoder;
use super::evt3::Evt3Decoder;
use super::{EventFormat, StreamDecoder, TimePolicy};
use crate::events::Geometry;

/// The streaming decoder of `format`, its times counted from `time_base_us` (a stream's
/// `% evshutter_time_base_us`, 0 for most), dropping and counting events outside `geometry`;
/// `None` for the record formats (DAT, CSV, HDF5), which are read whole, not streamed.
pub fn stream_decoder(
    format: EventFormat,
    geometry: Option<Geometry>,
    policy: TimePolicy,
    time_base_us: i64,
) -> Option<Box<dyn StreamDecoder>> {
    Some(match format {
        EventFormat::Evt3 => {
            Box::new(Evt3Decoder::new(geometry, policy).with_time_base(time_base_us))
        }
        EventFormat::Evt2 => {
            Box::new(Evt2Decoder::new(geometry, policy).with_time_base(time_base_us))
        }
        EventFormat::Evt21 { legacy } => {
            Box::new(Evt21Decoder::new(geometry, policy, legacy).with_time_base(time_base_us))
        }
        EventFormat::Dat | EventFormat::Csv | EventFormat::Hdf5 => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::events::{EventBuffer, TriggerEvent};
    use crate::formats::stream_encoder;

    /// Each stream format's decoder reads what that format's encoder wrote, its times moved
    /// by the time base; the record formats have none.
    #[test]
    fn every_stream_format_decodes_its_encoding_and_no_record_format_streams() {
        let g = Some(Geometry::new(64, 48));
        let mut events = EventBuffer::new();
        events.push(3, 4, 100, true);
        events.push(10, 20, 250, false);
        events.push(63, 47, 251, true);
        for (format, base) in [
            (EventFormat::Evt2, 0),
            (EventFormat::Evt21 { legacy: false }, 0),
            (EventFormat::Evt21 { legacy: true }, 0),
            (EventFormat::Evt3, 0),
            (EventFormat::Evt3, 1 << 24),
        ] {
            let mut bytes = Vec::new();
            stream_encoder(format)
                .unwrap()
                .encode(events.as_slice(), &[], &mut bytes)
                .unwrap();
            let mut decoder = stream_decoder(format, g, TimePolicy::Monotonic, base).unwrap();
            let (mut got, mut triggers) = (EventBuffer::new(), Vec::<TriggerEvent>::new());
            decoder.decode(&bytes, &mut got, &mut triggers);
            assert_eq!(got.x, events.x, "{format}");
            assert_eq!(got.y, events.y, "{format}");
            assert_eq!(got.on, events.on, "{format}");
            let shifted: Vec<i64> = events.t.iter().map(|t| t + base).collect();
            assert_eq!(got.t, shifted, "{format}, base {base}");
        }
        for f in [EventFormat::Dat, EventFormat::Csv, EventFormat::Hdf5] {
            assert!(
                stream_decoder(f, g, TimePolicy::Monotonic, 0).is_none(),
                "{f}"
            );
        }
    }
}
