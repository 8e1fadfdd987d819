//! `evshutter inspect`: everything a user needs to know about an event file, and the per-field
//! digests that prove two files hold the same events.
//!
//! Reading is the only thing that can fail here, so the error is the reader's own
//! [`FormatError`], which names the file, the offset or record, the field and the value.
use std::path::Path;

use evshutter_rig::events::StreamSummary;
use evshutter_rig::formats::file::{EventReader, OpenOptions};
use evshutter_rig::formats::{DecodeStats, EventFormat, FormatError};
use evshutter_rig::{EventBuffer, Geometry, TriggerEvent};
use indicatif::ProgressBar;
use serde_json::{json, Value};

/// The facts `inspect` reports about one file.
pub struct InspectReport {
    pub path: String,
    pub format: EventFormat,
    pub geometry: Option<Geometry>,
    pub header: Vec<(String, String)>,
    pub file_bytes: u64,
    pub summary: StreamSummary,
    /// EVT decoder counters (None for `.dat` / CSV).
    pub decode_stats: Option<DecodeStats>,
}

/// Streams `path` once and summarises it. `progress` (if any) tracks bytes read.
pub fn inspect_file(
    path: &Path,
    options: &OpenOptions,
    progress: Option<&ProgressBar>,
) -> Result<InspectReport, FormatError> {
    let mut reader = EventReader::open(path, options)?;
    let summary = summarise_chunks::<FormatError>(&mut reader, progress, |_, _| Ok(()))?;
    Ok(InspectReport {
        path: path.display().to_string(),
        format: reader.format(),
        geometry: reader.geometry(),
        header: reader
            .header()
            .map(|h| h.entries.clone())
            .unwrap_or_default(),
        file_bytes: reader.progress().1,
        summary,
        decode_stats: reader.decode_stats().cloned(),
    })
}

/// Reads `reader` to the end chunk by chunk, hands each chunk to `each` and summarises it;
/// `progress` (if any) tracks bytes read. Shared by `inspect` and `convert` (whose `each`
/// writes, so it has an error type of its own that a read error converts into).
pub fn summarise_chunks<E: From<FormatError>>(
    reader: &mut EventReader,
    progress: Option<&ProgressBar>,
    mut each: impl FnMut(&EventBuffer, &[TriggerEvent]) -> Result<(), E>,
) -> Result<StreamSummary, E> {
    let mut summary = StreamSummary::new();
    let mut events = EventBuffer::new();
    let mut triggers = Vec::new();
    if let Some(bar) = progress {
        bar.set_length(reader.progress().1);
    }
    loop {
        events.clear();
        triggers.clear();
        if !reader.read_chunk(&mut events, &mut triggers)? {
            break;
        }
        each(&events, &triggers)?;
        summary.add_events(events.as_slice());
        summary.add_triggers(&triggers);
        if let Some(bar) = progress {
            bar.set_position(reader.progress().0);
        }
    }
    Ok(summary)
}

impl InspectReport {
    /// Anomalies the decoder counted (dropped events, truncation, time regressions).
    pub fn warnings(&self) -> Vec<String> {
        self.decode_stats
            .as_ref()
            .map(DecodeStats::anomalies)
            .unwrap_or_default()
    }

    /// One JSON object; the keys are a stable interface for scripts.
    pub fn to_json(&self) -> Value {
        let s = &self.summary;
        let digests = s.digests();
        let channels: serde_json::Map<String, Value> = s
            .triggers
            .channels
            .iter()
            .map(|(ch, (rising, falling))| {
                (
                    ch.to_string(),
                    json!({"rising": rising, "falling": falling}),
                )
            })
            .collect();
        let mut value = json!({
            "path": self.path,
            "format": self.format.name(),
            "width": self.geometry.map(|g| g.width),
            "height": self.geometry.map(|g| g.height),
            "file_bytes": self.file_bytes,
            "events": s.events,
            "on": s.on,
            "off": s.off,
            "t_first_us": s.t_first_us,
            "t_last_us": s.t_last_us,
            "sum_t_us": big_int(s.sum_t_us),
            "event_rate_hz": s.event_rate_hz(),
            "triggers": {
                "count": s.triggers.count,
                "rising": s.triggers.rising,
                "falling": s.triggers.falling,
                "channels": channels,
                "sum_t_us": big_int(s.triggers.sum_t_us),
                "t_first_us": s.triggers.t_first_us,
                "t_last_us": s.triggers.t_last_us,
            },
            "digests": {"t": digests.t, "x": digests.x, "y": digests.y, "on": digests.on},
            "warnings": self.warnings(),
        });
        if let Some(stats) = &self.decode_stats {
            value["decoder"] = json!({
                "words": stats.words,
                "time_high_words": stats.time_high_words,
                "time_wraps": stats.time_wraps,
                "others_words": stats.others_words,
                "continued_words": stats.continued_words,
                "time_regressions": stats.time_regressions,
                "max_time_regression_us": stats.max_time_regression_us,
                "dropped_events": stats.events_before_time + stats.events_missing_y
                    + stats.events_missing_base + stats.out_of_bounds_events,
                "trailing_bytes": stats.trailing_bytes,
            });
        }
        value
    }

    /// The human-readable report.
    pub fn to_text(&self) -> String {
        let s = &self.summary;
        let mut out = String::new();
        let mut line = |k: &str, v: String| out.push_str(&format!("{k:<12}{v}\n"));
        line(
            "file",
            format!("{} ({} bytes)", self.path, group(self.file_bytes as i128)),
        );
        let header_format = self
            .header
            .iter()
            .find(|(k, _)| k == "format")
            .map(|(_, v)| format!(" (header: {v})"))
            .unwrap_or_default();
        line("format", format!("{}{header_format}", self.format));
        line(
            "geometry",
            self.geometry
                .map_or("unknown (pass --geometry WxH)".into(), |g| g.to_string()),
        );
        line(
            "CD events",
            format!(
                "{} ({} on, {} off)",
                group(s.events as i128),
                group(s.on as i128),
                group(s.off as i128)
            ),
        );
        if let (Some(a), Some(b)) = (s.t_first_us, s.t_last_us) {
            line(
                "time",
                format!(
                    "{} … {} µs ({:.6} s)",
                    group(a as i128),
                    group(b as i128),
                    (b - a) as f64 * 1e-6
                ),
            );
        }
        if let Some(rate) = s.event_rate_hz() {
            line("event rate", format!("{:.1} kev/s", rate / 1e3));
        }
        line("Σt (CD)", format!("{} µs", group(s.sum_t_us)));
        let tr = &s.triggers;
        if tr.count == 0 {
            line("triggers", "none".into());
        } else {
            line(
                "triggers",
                format!(
                    "{} ({} rising, {} falling), Σt {} µs",
                    tr.count,
                    tr.rising,
                    tr.falling,
                    group(tr.sum_t_us)
                ),
            );
            for (ch, (rising, falling)) in &tr.channels {
                line(
                    "",
                    format!("channel {ch}: {rising} rising, {falling} falling"),
                );
            }
        }
        let d = s.digests();
        line("digest t", d.t);
        line("digest x", d.x);
        line("digest y", d.y);
        line("digest on", d.on);
        for w in self.warnings() {
            line("warning", w);
        }
        out
    }
}

/// Integers beyond i64 (Σt of huge files) become strings rather than losing digits.
fn big_int(v: i128) -> Value {
    i64::try_from(v).map_or_else(|_| Value::String(v.to_string()), Value::from)
}

/// 1234567 → "1,234,567".
fn group(v: i128) -> String {
    let digits = v.unsigned_abs().to_string();
    let mut out = String::new();
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    if v < 0 {
        out.insert(0, '-');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::group;

    #[test]
    fn groups_thousands() {
        assert_eq!(group(0), "0");
        assert_eq!(group(999), "999");
        assert_eq!(group(1000), "1,000");
        assert_eq!(group(-1234567), "-1,234,567");
    }
}
