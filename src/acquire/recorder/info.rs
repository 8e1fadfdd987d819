//! What a sequence holds, for `evshutter info`: the manifest's facts, what recovery found,
//! counts, time range, frames, triggers and losses.
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use evshutter_rig::sequence::SequenceReader;
use serde::Serialize;

use super::error::RecordError;
use super::report::{write_channels_and_time, write_losses};

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FramesInfo {
    pub count: usize,
    pub width: u32,
    pub height: u32,
    pub pixel_format: String,
    pub first_id: Option<u64>,
    pub last_id: Option<u64>,
    /// Frame ids missing between stored frames.
    pub id_gaps: u64,
    /// Frames per exposure origin (`measured`, `start_filled`, …, `unknown`).
    pub exposures: BTreeMap<String, usize>,
    pub first_exposure_us: Option<i64>,
    pub last_exposure_us: Option<i64>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SequenceInfo {
    pub dir: PathBuf,
    pub format_version: u32,
    pub complete: bool,
    pub recovery: Vec<String>,
    pub durable_until_us: Option<i64>,
    pub rig: String,
    pub strobe_channel: Option<u8>,
    pub event_sensor: String,
    pub geometry: String,
    pub created: String,
    pub source: String,
    pub software: String,
    pub events: Option<u64>,
    pub on_events: Option<u64>,
    pub t_first_us: Option<i64>,
    pub t_last_us: Option<i64>,
    pub events_raw_bytes: u64,
    pub index_entries: usize,
    pub triggers: usize,
    /// Rising and falling edges per channel.
    pub triggers_by_channel: BTreeMap<u8, (u64, u64)>,
    pub frames: Option<FramesInfo>,
    pub losses: Vec<evshutter_rig::sequence::LossRecord>,
    pub digests: Option<evshutter_rig::sequence::Digests>,
}

/// Opens the sequence at `dir` (recovering a stopped recording) and describes it.
pub fn sequence_info(dir: &Path) -> Result<SequenceInfo, RecordError> {
    let r = SequenceReader::open(dir).map_err(|source| RecordError::Open {
        dir: dir.to_path_buf(),
        source: Box::new(source),
    })?;
    let m = r.manifest();
    let mut by_channel: BTreeMap<u8, (u64, u64)> = BTreeMap::new();
    for t in r.triggers() {
        let e = by_channel.entry(t.channel).or_default();
        if t.rising {
            e.0 += 1;
        } else {
            e.1 += 1;
        }
    }
    let frames = m.frame_sensor.as_ref().map(|s| {
        let f = r.frames();
        let mut exposures = BTreeMap::new();
        for rec in f {
            let key = rec
                .exposure
                .map_or("unknown".to_string(), |w| origin_name(w.origin));
            *exposures.entry(key).or_insert(0) += 1;
        }
        let id_gaps = f
            .windows(2)
            .map(|p| {
                p[1].frame_id
                    .saturating_sub(p[0].frame_id)
                    .saturating_sub(1)
            })
            .sum();
        FramesInfo {
            count: f.len(),
            width: s.width,
            height: s.height,
            pixel_format: s.pixel_format.to_string(),
            first_id: f.first().map(|x| x.frame_id),
            last_id: f.last().map(|x| x.frame_id),
            id_gaps,
            exposures,
            first_exposure_us: f.iter().find_map(|x| x.exposure.map(|w| w.start)),
            last_exposure_us: f.iter().rev().find_map(|x| x.exposure.map(|w| w.end)),
        }
    });
    let (on_events, digests) = if m.status.complete {
        (m.status.on_events, m.status.digests.clone())
    } else {
        (None, None)
    };
    let range = r.stream_range();
    Ok(SequenceInfo {
        dir: dir.to_path_buf(),
        format_version: m.format_version,
        complete: r.recovery().complete,
        recovery: r.recovery().lines(),
        durable_until_us: r.recovery().durable_until_us,
        rig: m.rig.name.clone(),
        strobe_channel: m.rig.strobe_channel,
        event_sensor: [
            m.event_sensor.model.as_str(),
            m.event_sensor.serial.as_str(),
        ]
        .iter()
        .filter(|s| !s.is_empty())
        .copied()
        .collect::<Vec<_>>()
        .join(" "),
        geometry: r.geometry().to_string(),
        created: m.provenance.created.clone(),
        source: m.provenance.source.clone(),
        software: m.provenance.software.clone(),
        events: r.event_count(),
        on_events,
        t_first_us: r.time_range().map(|t| t.0),
        t_last_us: r.time_range().map(|t| t.1),
        events_raw_bytes: range.end,
        index_entries: r.index().len(),
        triggers: r.triggers().len(),
        triggers_by_channel: by_channel,
        frames,
        losses: r.losses().to_vec(),
        digests,
    })
}

fn origin_name(o: evshutter_rig::sync::WindowOrigin) -> String {
    use evshutter_rig::sync::WindowOrigin::*;
    match o {
        Measured => "measured",
        StartFilled => "start_filled",
        EndFilled => "end_filled",
        Predicted => "predicted",
    }
    .to_string()
}

impl SequenceInfo {
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::to_value(self).unwrap_or(serde_json::Value::Null)
    }

    pub fn to_text(&self) -> String {
        let mut s = String::new();
        let opt = |v: Option<u64>| v.map_or("unknown".to_string(), |v| v.to_string());
        let _ = writeln!(
            s,
            "sequence    {} (format version {})",
            self.dir.display(),
            self.format_version
        );
        let _ = writeln!(
            s,
            "status      {}",
            if self.complete {
                "complete"
            } else {
                "INCOMPLETE (the recording stopped before it finished)"
            }
        );
        for line in &self.recovery {
            let _ = writeln!(s, "recovery    {line}");
        }
        if let Some(t) = self.durable_until_us {
            let _ = writeln!(s, "durable     until {t} µs");
        }
        let _ = writeln!(
            s,
            "rig         {} (strobe channel {})",
            if self.rig.is_empty() { "-" } else { &self.rig },
            self.strobe_channel.map_or("none".into(), |c| c.to_string())
        );
        let _ = writeln!(
            s,
            "events cam  {} {}",
            if self.event_sensor.is_empty() {
                "-"
            } else {
                &self.event_sensor
            },
            self.geometry
        );
        let _ = writeln!(
            s,
            "created     {} by {}; source: {}",
            self.created,
            self.software,
            if self.source.is_empty() {
                "-"
            } else {
                &self.source
            }
        );
        let _ = writeln!(
            s,
            "events      {} CD ({} on), {} trigger edges",
            opt(self.events),
            opt(self.on_events),
            self.triggers
        );
        write_channels_and_time(
            &mut s,
            &self.triggers_by_channel,
            self.t_first_us,
            self.t_last_us,
        );
        let _ = writeln!(
            s,
            "events.raw  {} bytes, {} index entries",
            self.events_raw_bytes, self.index_entries
        );
        if let Some(d) = &self.digests {
            let _ = writeln!(
                s,
                "digest t    {}\ndigest x    {}\ndigest y    {}\ndigest on   {}",
                d.t, d.x, d.y, d.on
            );
        }
        match &self.frames {
            None => {
                let _ = writeln!(s, "frames      none (events-only sequence)");
            }
            Some(f) => {
                let _ = writeln!(
                    s,
                    "frames      {} of {}x{} {}; ids {} … {} ({} missing between)",
                    f.count,
                    f.width,
                    f.height,
                    f.pixel_format,
                    opt(f.first_id),
                    opt(f.last_id),
                    f.id_gaps
                );
                let ex: Vec<String> = f
                    .exposures
                    .iter()
                    .map(|(k, v)| format!("{v} {k}"))
                    .collect();
                let _ = writeln!(s, "exposures   {}", ex.join(", "));
                if let (Some(a), Some(b)) = (f.first_exposure_us, f.last_exposure_us) {
                    let _ = writeln!(s, "            {a} … {b} µs");
                }
            }
        }
        write_losses(&mut s, &self.losses);
        s
    }
}
