//! Correction workers: each owns a [`Corrector`] (its buffers are reused frame after frame),
//! takes the oldest queued frame, corrects it to the page's t_ref with the page's method (or
//! auto's choice), renders the three panels and encodes them as JPEG, then publishes them.
use std::sync::atomic::Ordering::Relaxed;
use std::sync::mpsc::Sender;
use std::sync::Mutex;
use std::time::Instant;

use super::assemble::{FrameDesc, Job, StreamInfo};
use super::auto::Auto;
use super::hub::{lock, Hub, Published};
use super::jpeg::{encode_jpeg, encode_jpeg_at, VIEW_QUALITY};
use super::queue::DropOldest;
use super::render::{encode_linear, event_image, for_view, frame_codes, overlay, Rgb8};
use super::settings::MethodChoice;
use crate::correct::{CorrectionInput, CorrectionStats, Corrector, Method, Options};
use crate::image::io::from_rig_image;
use crate::image::FloatImage;
use crate::timing::RowTiming;
use evshutter_rig::events::EventBuffer;

pub fn work(
    info: &StreamInfo,
    options: &Options,
    queue: &DropOldest<Job>,
    hub: &Hub,
    auto: &Mutex<Auto>,
    ready: Sender<()>,
) {
    let mut corrector = match Corrector::new(options.clone()) {
        Ok(c) => c,
        Err(e) => {
            lock(&hub.stats).last_error = Some(e.to_string());
            let _ = ready.send(());
            return;
        }
    };
    warm_up(info, &mut corrector, hub.settings().method);
    // The receiver is gone if starting the pipeline failed after this worker started.
    let _ = ready.send(());
    while let Some(job) = queue.pop() {
        let seq = job.seq;
        match process(info, &mut corrector, job, hub, auto) {
            Ok(p) => {
                lock(&hub.stats).frames_out.add(1);
                hub.publish(p);
            }
            Err(e) => {
                tracing::warn!("preview: frame {seq}: {e}");
                let mut s = lock(&hub.stats);
                s.correction_errors += 1;
                s.last_error = Some(format!("frame {seq}: {e}"));
            }
        }
    }
}

/// Corrects and encodes one synthetic frame of the stream's size (mid grey, events spread
/// over its rows) before the first real one. The first correction of a [`Corrector`] sizes its
/// buffers (and `net` loads its weights), and the first JPEG sizes the encoder's. Measured at
/// 970×625 with `integrate`, the first real frame's correction took 252 ms without this and
/// 55 ms with it. Nothing is published or counted, and the synthetic frame's motion is
/// forgotten. (What still slows the first second is the memory's first touch: README,
/// *Preview*.)
fn warm_up(info: &StreamInfo, corrector: &mut Corrector, choice: MethodChoice) {
    let Some(desc) = &info.frame else { return };
    let (Some(readout_us), Some((contrast, log_eps))) = (desc.readout_us, desc.contrast) else {
        return;
    };
    let method = match choice {
        MethodChoice::Fixed(Method::None) => return,
        MethodChoice::Fixed(m) => m,
        MethodChoice::Auto => super::auto::ORDER[0],
    };
    let started = Instant::now();
    let exposure_us = desc.exposure_us.unwrap_or(0);
    let (Ok(rs), Ok(timing)) = (
        FloatImage::filled(desc.width, desc.height, 3, 0.18),
        RowTiming::new(desc.height as u32, 0, readout_us, exposure_us),
    ) else {
        return;
    };
    let geometry = desc.alignment.event_geometry();
    let (gw, gh) = (geometry.width.max(1), geometry.height.max(1));
    let (start_us, end_us) = timing.span_us();
    let n = WARM_UP_EVENTS as i64;
    let mut events = EventBuffer::with_capacity(WARM_UP_EVENTS);
    for i in 0..n {
        // A lattice walk over the sensor, in time order over the frame's span.
        let x = (i * 7919) % gw as i64;
        let y = (i * 104_729) % gh as i64;
        let t = start_us + (end_us - start_us) * i / n;
        events.push(x as u16, y as u16, t, i % 2 == 0);
    }
    let input = CorrectionInput {
        rs: &rs,
        timing,
        events: events.as_slice(),
        t_ref_us: timing.middle_mid_us(),
        contrast,
        log_eps,
        alignment: &desc.alignment,
    };
    match corrector.correct(method, &input) {
        Ok(c) => {
            let _ = encode_jpeg(&encode_linear(&c.image, desc.transfer));
        }
        Err(e) => tracing::debug!("preview warm-up ({method}): {e}"),
    }
    // The synthetic frame's motion must not warm-start the first real one.
    corrector.forget_motion();
    tracing::debug!(
        "preview worker warmed up with {method} in {:.1} ms",
        started.elapsed().as_secs_f64() * 1e3
    );
}

/// Events of [`warm_up`]'s synthetic frame.
const WARM_UP_EVENTS: usize = 100_000;

/// What one frame's correction chose and did.
struct Corrected {
    image: Rgb8,
    method: Method,
    stats: Option<CorrectionStats>,
    why: Option<String>,
}

fn process(
    info: &StreamInfo,
    corrector: &mut Corrector,
    job: Job,
    hub: &Hub,
    auto: &Mutex<Auto>,
) -> Result<Published, String> {
    let Some(desc) = &info.frame else {
        // Events only: the event image on the sensor's own grid.
        let g = info.event_geometry;
        let ev = event_image(
            job.events.as_slice(),
            None,
            g.width as usize,
            g.height as usize,
        );
        let ready_at = Instant::now();
        let jpeg = encode_jpeg_at(&ev, VIEW_QUALITY)?;
        let mut s = lock(&hub.stats);
        s.to_ready.add(ready_at - job.complete_at);
        return Ok(Published {
            seq: job.seq,
            info: serde_json::json!({
                "kind": "events",
                "t_us": job.info.device_ns / 1000,
                "events": job.events.len(),
                "width": g.width, "height": g.height,
            }),
            jpeg: [None, None, Some(jpeg)],
            second: None,
            complete_at: job.complete_at,
            ready_at: Instant::now(),
        });
    };
    let image = job.image.as_ref().ok_or("a frame without pixels")?;
    let timing = job.timing.ok_or("a frame without timing")?;
    let rs_codes = frame_codes(image, desc.transfer).map_err(|e| e.to_string())?;
    let (second, corrected) = match desc.readout_us {
        Some(_) => {
            let c = correct(desc, corrector, &job, hub, auto)?;
            (c.image.clone(), Some(c))
        }
        None => (
            overlay(&rs_codes, job.events.as_slice(), Some(&desc.alignment)),
            None,
        ),
    };
    let corrected_at = Instant::now();
    let events = event_image(
        job.events.as_slice(),
        Some(&desc.alignment),
        desc.width,
        desc.height,
    );
    // The corrected panel at full size (it is the one compared); the others as shown.
    let ((rs_j, second_j), ev_j) = rayon::join(
        || {
            rayon::join(
                || encode_jpeg_at(&for_view(rs_codes.clone()), VIEW_QUALITY),
                || encode_jpeg(&second),
            )
        },
        || encode_jpeg_at(&for_view(events), VIEW_QUALITY),
    );
    let (rs_j, second_j, ev_j) = (rs_j?, second_j?, ev_j?);
    let ready_at = Instant::now();
    let t_ref_us = job.settings.t_ref.time_us(&timing);
    let mut frame = serde_json::json!({
        "kind": if desc.readout_us.is_some() { "rs" } else { "gs" },
        "frame_id": job.info.id,
        "width": desc.width,
        "height": desc.height,
        "first_row_us": timing.first_row_mid_us,
        "readout_us": timing.readout_us,
        "exposure_us": timing.exposure_us,
        "events": job.events.len(),
        "incomplete": job.incomplete,
        "latency_ms": (ready_at - job.complete_at).as_secs_f64() * 1e3,
    });
    {
        let mut s = lock(&hub.stats);
        s.to_encoded.add(ready_at - corrected_at);
        s.to_corrected.add(corrected_at - job.complete_at);
        s.to_ready.add(ready_at - job.complete_at);
        if let Some(c) = &corrected {
            s.last_method = Some(c.method.name().to_string());
            if let Some(st) = &c.stats {
                s.tiles += st.tiles as u64;
                s.tiles_skipped += st.tiles_skipped as u64;
                s.last_tiles = (st.tiles_skipped, st.tiles);
                frame["tiles"] = st.tiles.into();
                frame["tiles_skipped"] = st.tiles_skipped.into();
            } else {
                s.last_tiles = (0, 0);
            }
            if job.settings.method == MethodChoice::Auto {
                s.auto_reason = c.why.clone();
            }
            frame["method"] = c.method.name().into();
            frame["t_ref_us"] = t_ref_us.into();
            frame["t_ref"] = job.settings.t_ref.to_string().into();
        }
    }
    Ok(Published {
        seq: job.seq,
        info: frame,
        jpeg: [Some(rs_j), Some(second_j), Some(ev_j)],
        second: Some(std::sync::Arc::new(second)),
        complete_at: job.complete_at,
        ready_at,
    })
}

fn correct(
    desc: &FrameDesc,
    corrector: &mut Corrector,
    job: &Job,
    hub: &Hub,
    auto: &Mutex<Auto>,
) -> Result<Corrected, String> {
    let image = job.image.as_ref().ok_or("a frame without pixels")?;
    let timing = job.timing.ok_or("a frame without timing")?;
    let rs = from_rig_image(image, desc.transfer).map_err(|e| e.to_string())?;
    let t_ref_us = job.settings.t_ref.time_us(&timing);
    let (method, why) = match job.settings.method {
        MethodChoice::Fixed(m) => (m, None),
        MethodChoice::Auto => {
            let interval = hub.frame_interval_us.load(Relaxed);
            let budget = (interval > 0).then(|| interval as f64 / 1e3 * hub.workers as f64);
            let (m, why) = lock(auto).choose(budget);
            (m, Some(why))
        }
    };
    if job.events.is_empty() || method == Method::None {
        // Nothing happened during the frame (or nothing asked): shown as it is.
        if job.events.is_empty() {
            lock(&hub.stats).no_events += 1;
        }
        return Ok(Corrected {
            image: encode_linear(&rs, desc.transfer),
            method: Method::None,
            stats: None,
            why,
        });
    }
    let (contrast, log_eps) = desc
        .contrast
        .ok_or("the contrast threshold is unknown (give --contrast C)")?;
    let input = CorrectionInput {
        rs: &rs,
        timing,
        events: job.events.as_slice(),
        t_ref_us,
        contrast,
        log_eps,
        alignment: &desc.alignment,
    };
    let started = Instant::now();
    let c = corrector
        .correct(method, &input)
        .map_err(|e| format!("{method}: {e}"))?;
    let took = started.elapsed();
    lock(auto).measured(method, took.as_secs_f64() * 1e3);
    lock(&hub.stats)
        .correct_ms
        .entry(method.name())
        .or_default()
        .add(took);
    Ok(Corrected {
        image: encode_linear(&c.image, desc.transfer),
        method,
        stats: Some(c.stats),
        why,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::acquire::preview::live_sync::ClockSource;
    use crate::bench::correct::dense_scene;
    use crate::image::Transfer;

    /// The warm-up corrects a synthetic frame and forgets it: a warmed-up worker's first real
    /// frame is corrected exactly as a fresh worker's, also with `warp`'s warm start on.
    #[test]
    fn warming_up_leaves_the_first_frame_unchanged() {
        let scene = dense_scene(160, 104, 20_000);
        let info = StreamInfo {
            event_geometry: scene.alignment.event_geometry(),
            frame: Some(FrameDesc {
                width: 160,
                height: 104,
                readout_us: Some(scene.timing.readout_us),
                exposure_us: Some(scene.timing.exposure_us),
                transfer: Transfer::Srgb,
                alignment: scene.alignment.clone(),
                contrast: Some((scene.contrast, scene.log_eps)),
            }),
            clock: ClockSource::DeviceIsEvent,
        };
        let options = Options {
            warm_start: true,
            ..Options::default()
        };
        for method in [Method::Warp, Method::Integrate] {
            let mut fresh = Corrector::new(options.clone()).unwrap();
            let mut warmed = Corrector::new(options.clone()).unwrap();
            warm_up(&info, &mut warmed, MethodChoice::Fixed(method));
            let a = fresh.correct(method, &scene.input()).unwrap();
            let b = warmed.correct(method, &scene.input()).unwrap();
            assert_eq!(a.image.data(), b.image.data(), "{method}");
            assert_eq!(a.stats.motion, b.stats.motion, "{method}");
        }
    }
}
