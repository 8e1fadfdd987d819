//! The recording pipeline: device readers → decoder → synchroniser → writers, one thread each,
//! joined by bounded queues.
//!
//! ```text
//! event camera ─packets→ decoder ─batches→ ┐                 ┌─→ events writer (raw, idx, csv)
//!                                          ├─ synchroniser ──┤        │ watermark
//! frame camera ─frames──────────────────→ ┘                 └─→ encoder ─→ frames writer
//! ```
//!
//! Queues block when full (the blocked time is counted); a device whose buffer pool runs dry
//! reports an overflow or lost frames, which become loss records. After the devices end, trigger
//! sync gives every frame its exposure window and the sequence is finished.
use std::path::Path;
use std::sync::atomic::Ordering::Relaxed;
use std::sync::Arc;
use std::time::{Duration, Instant};

use evshutter_rig::device::{EventCamera, FrameCamera, FrameStats};
use evshutter_rig::events::StreamSummary;
use evshutter_rig::sequence::{update_exposures, LossRecord, Manifest, SequenceWriter};

use super::context::{RecordConfig, Shared};
use super::counters::QueueStats;
use super::decode::{decode, decoder_for};
use super::error::RecordError;
use super::exposures::sync_exposures;
use super::losses::{loss, DISCONNECT, STALL, WRITE_FAILED};
use super::progress::Progress;
use super::queue::queue;
use super::readers::{read_events, read_frames, DeviceEnd};
use super::report::{EventDeviceReport, FrameDeviceReport, RecordReport, Written};
use super::synchroniser::synchronise;
use super::writers::{encode_frames, write_events, write_frames};

/// A finished recording: the report, and the devices handed back (stopped).
pub struct Recording<E, F> {
    pub report: RecordReport,
    pub events: E,
    pub frames: Option<F>,
}

/// Records from `events` (and `frames`, if any) into a new sequence at `out` described by
/// `manifest`. Device and write failures end the recording early with `report.error` set and
/// the sequence readable; `Err` only when nothing could be started.
pub fn record<E: EventCamera, F: FrameCamera>(
    mut events: E,
    mut frames: Option<F>,
    manifest: &Manifest,
    out: &Path,
    config: &RecordConfig,
) -> Result<Recording<E, F>, RecordError> {
    let decoder = decoder_for(events.info())?;
    let keep_bytes = config.store_camera_bytes
        && events.info().format == evshutter_rig::formats::EventFormat::Evt3;
    let writer = SequenceWriter::create(out, manifest, config.writer).map_err(|source| {
        RecordError::Create {
            out: out.to_path_buf(),
            source: Box::new(source),
        }
    })?;
    let (events_w, frames_w) = writer.into_parts();
    let event_name = events.info().name.clone();
    let frame_name = frames.as_ref().map(|f| f.info().name.clone());
    events.start()?;
    if let Some(f) = &mut frames {
        f.start()?;
    }
    let ctx = Shared::new(config);
    let cap = config.queue_capacity.max(1);
    let (packets_tx, packets_rx, q1) = queue("packets", cap);
    let (batches_tx, batches_rx, q2) = queue("batches", cap);
    let (frames_tx, frames_rx, q3) = queue("frames", 8);
    let (writer_tx, writer_rx, q4) = queue("writer", cap);
    let (encode_tx, encode_rx, q5) = queue("encode", 4);
    let (commit_tx, commit_rx, q6) = queue("commit", 4);
    let queues: Vec<Arc<QueueStats>> = vec![q1, q2, q3, q4, q5, q6];
    let mut progress = Progress::new(config.progress, "recording");
    let start = Instant::now();
    let compression = config.writer.png_compression;

    let joined = std::thread::scope(|s| {
        let ctx = &ctx;
        let ev_reader = s.spawn(move || {
            let r = read_events(&mut events, packets_tx, ctx);
            (events, r)
        });
        let fr_reader = s.spawn(move || {
            let r = frames.as_mut().map(|f| read_frames(f, frames_tx, ctx));
            (frames, r)
        });
        let decoder = s.spawn(move || decode(decoder, keep_bytes, packets_rx, batches_tx, ctx));
        let sync = s.spawn(move || synchronise(batches_rx, frames_rx, writer_tx, encode_tx, ctx));
        let ev_writer = s.spawn(move || write_events(events_w, writer_rx, ctx));
        let encoder = s.spawn(move || encode_frames(encode_rx, commit_tx, compression));
        let fr_writer = s.spawn(move || write_frames(frames_w, commit_rx, ctx));
        while !(ev_writer.is_finished() && fr_writer.is_finished()) {
            std::thread::sleep(Duration::from_millis(100));
            let interrupted = config.interrupt.as_ref().is_some_and(|f| f.load(Relaxed));
            if interrupted && !ctx.stop.swap(true, Relaxed) {
                tracing::info!("interrupted: stopping the devices and finishing the sequence");
            }
            progress.update(ctx.counters.snapshot(), &queues);
        }
        progress.finish();
        let panicked = |thread: &'static str| RecordError::Panicked { thread };
        Ok::<_, RecordError>((
            ev_reader.join().map_err(|_| panicked("event reader"))?,
            fr_reader.join().map_err(|_| panicked("frame reader"))?,
            decoder.join().map_err(|_| panicked("decoder"))?,
            sync.join().map_err(|_| panicked("synchroniser"))?,
            ev_writer.join().map_err(|_| panicked("events writer"))?,
            encoder.join().map_err(|_| panicked("encoder"))?,
            fr_writer.join().map_err(|_| panicked("frames writer"))?,
        ))
    })?;
    let (
        (events, (ev_end, ev_stats)),
        (frames, fr_result),
        _decode_stats,
        sync_counts,
        ev_out,
        (),
        fr_out,
    ) = joined;
    let elapsed = start.elapsed();

    let mut post: Vec<LossRecord> = Vec::new();
    let mut errors: Vec<String> = Vec::new();
    let (fr_end, fr_stats) = match fr_result {
        Some((e, s)) => (Some(e), s),
        None => (None, FrameStats::default()),
    };
    for (source, end) in [("events", Some(&ev_end)), ("frames", fr_end.as_ref())] {
        match end {
            Some(DeviceEnd::Disconnected(why)) => {
                post.push(loss(source, DISCONNECT, 1, why.clone()));
                errors.push(why.clone());
            }
            Some(DeviceEnd::Stalled(why)) => {
                post.push(loss(source, STALL, 1, why.clone()));
                errors.push(why.clone());
            }
            Some(DeviceEnd::Failed(why)) => errors.push(why.clone()),
            _ => {}
        }
    }
    let write_error = ev_out.error.clone().or(fr_out.error.clone());
    let mut losses = std::mem::take(&mut *ctx.losses.lock().unwrap_or_else(|e| e.into_inner()));
    losses.extend(fr_out.losses.iter().cloned());

    let device_frames_lost = fr_stats.frames_lost + fr_stats.frames_lost_no_buffer;
    let event_minus_host = median(
        &mut ctx
            .event_minus_host_us
            .lock()
            .unwrap_or_else(|e| e.into_inner()),
    );
    let synced = sync_exposures(
        manifest,
        &fr_out.records,
        &ev_out.triggers,
        device_frames_lost,
        event_minus_host,
    );
    post.extend(synced.losses.iter().cloned());

    let mut summary = StreamSummary::new();
    summary.add_triggers(&ev_out.triggers);
    let mut counts = ev_out.writer.counts();
    let frames_written = fr_out.records.len() as u64;
    let writer = SequenceWriter::from_parts(ev_out.writer, fr_out.writer)?;
    let mut complete = false;
    let mut digests = None;
    if let Some(e) = &write_error {
        errors.push(format!("write failed: {e}"));
        post.push(loss("recorder", WRITE_FAILED, 1, e.clone()));
        for l in &post {
            let _ = writer.note_loss(l);
        }
        // Not finished: the manifest stays incomplete and a reader recovers what is durable.
    } else {
        for l in &post {
            writer.note_loss(l)?;
        }
        let m = writer.finish()?;
        // Finishing places a last checkpoint (an index entry, maybe restated words): report
        // the totals the manifest records, not those from before it.
        counts.raw_bytes = m.status.events_raw_bytes.unwrap_or(counts.raw_bytes);
        counts.index_entries = m.status.index_entries.unwrap_or(counts.index_entries);
        digests = m.status.digests.clone();
        complete = true;
        if !synced.updates.is_empty() {
            update_exposures(out, &synced.updates)?;
        }
    }
    for l in &post {
        tracing::warn!(source = %l.source, kind = %l.kind, count = l.count, "loss: {}", l.detail);
    }
    losses.extend(post);

    let report = RecordReport {
        out: out.to_path_buf(),
        complete,
        error: (!errors.is_empty()).then(|| errors.join("; ")),
        elapsed_s: elapsed.as_secs_f64(),
        raw_mb_per_s: counts.raw_bytes as f64 / elapsed.as_secs_f64().max(1e-9) / 1e6,
        written: Written {
            events: counts.events,
            on_events: counts.on_events,
            triggers: counts.triggers,
            triggers_by_channel: summary.triggers.channels.clone(),
            frames: frames_written,
            t_first_us: counts.t_first_us,
            t_last_us: counts.t_last_us,
            raw_bytes: counts.raw_bytes,
            index_entries: counts.index_entries,
            digests,
        },
        event_device: EventDeviceReport::new(event_name, ev_end, &ev_stats),
        frame_device: frame_name
            .zip(fr_end)
            .map(|(n, e)| FrameDeviceReport::new(n, e, &fr_stats)),
        counters: ctx.counters.snapshot(),
        queues: queues.iter().map(|q| q.snapshot()).collect(),
        losses: losses.to_vec(),
        events_discarded: ev_out.events_discarded,
        frames_discarded: fr_out.frames_discarded,
        frames_after_stop: sync_counts.frames_after_stop,
        sync: synced.report,
    };
    Ok(Recording {
        report,
        events,
        frames,
    })
}

fn median(v: &mut [i64]) -> Option<i64> {
    if v.is_empty() {
        return None;
    }
    let mid = v.len() / 2;
    Some(*v.select_nth_unstable(mid).1)
}
