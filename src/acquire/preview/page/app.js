// evshutter preview page: SSE for updates, one GET per panel per frame (the newest only: a
// frame that arrives while the previous one loads replaces the pending one), and a POST per
// shown frame so the server can measure "events complete → on the page".
"use strict";
const $ = (id) => document.getElementById(id);
const page = {
  shownSeq: 0, loadingSeq: 0, pending: null, height: 0, ended: null,
  framesShown: 0, lastFrame: null,
};
window.previewState = page;

function fmtMs(p) {
  if (!p || p.p50_ms === null || p.p50_ms === undefined) return "–";
  return `p50 ${p.p50_ms.toFixed(1)} ms · p95 ${p.p95_ms.toFixed(1)} ms`;
}
function fmtRate(v, unit) {
  if (v >= 1e6) return (v / 1e6).toFixed(2) + " M" + unit;
  if (v >= 1e3) return (v / 1e3).toFixed(1) + " k" + unit;
  return v.toFixed(1) + " " + unit;
}

function showSettings(s) {
  if (!s) return;
  page.height = s.height;
  $("method").value = s.method;
  $("tref").max = Math.max(0, s.height - 1);
  $("tref").value = s.t_ref_row;
  $("tref-value").textContent = `row ${s.t_ref_row} (${s.t_ref})`;
}

function showStats(st) {
  if (!st) return;
  $("c-input-fps").textContent = st.input_fps.toFixed(1) + " /s";
  $("c-output-fps").textContent = st.output_fps.toFixed(1) + " /s";
  $("c-frames").textContent = `${st.frames_in} / ${st.frames_out}`;
  $("c-skipped").textContent =
    `${st.skipped} (queue full ${st.skipped_queue}, no window ${st.skipped_unsynced})`;
  const l = st.latency;
  $("c-lat-corrected").textContent = fmtMs(l.complete_to_corrected);
  $("c-lat-jpeg").textContent = fmtMs(l.corrected_to_jpeg);
  $("c-lat-ready").textContent = fmtMs(l.complete_to_jpeg);
  $("c-lat-page").textContent = fmtMs(l.complete_to_page);
  $("c-event-rate").textContent = fmtRate(st.event_rate, "ev/s") + ` (${st.events} total)`;
  $("c-tiles").textContent =
    `${st.last_tiles.skipped} of ${st.last_tiles.of} (last frame); ${st.tiles_skipped} of ${st.tiles} in all`;
  const s = st.sync;
  let sync = s.mode;
  if (s.frames) sync += ` · matched ${s.matched} of ${s.frames} frames, ${s.edges} edges`;
  if (s.predicted) sync += ` · ${s.predicted} predicted`;
  if (s.rms_residual_us !== null && s.rms_residual_us !== undefined)
    sync += ` · residual rms ${s.rms_residual_us.toFixed(2)} µs`;
  if (s.error) sync += ` · ${s.error}`;
  $("c-sync").textContent = sync;
  $("c-method").textContent = st.method || "–";
  $("c-auto").textContent = st.auto || "–";
  const notes = [];
  if (st.no_events) notes.push(`${st.no_events} frames without events shown as they are`);
  if (st.events_incomplete) notes.push(`${st.events_incomplete} corrected without all their events`);
  if (st.tap_dropped.frames || st.tap_dropped.batches)
    notes.push(`preview fell behind the recording: ${st.tap_dropped.frames} frames, ${st.tap_dropped.events} events not previewed (the recording has them)`);
  if (st.correction_errors) notes.push(`${st.correction_errors} errors; last: ${st.last_error}`);
  $("c-notes").textContent = notes.length ? notes.join(" · ") : "–";
  if (st.ended && !page.ended) showEnded(st.ended);
}

function showEnded(why) {
  page.ended = why;
  $("state").textContent = why || "replay ended";
  $("state").className = "ended";
  $("state").dataset.ended = "1";
}

function loadImg(img, url) {
  return new Promise((resolve) => {
    if (!url) { img.removeAttribute("src"); resolve(); return; }
    img.onload = () => resolve();
    img.onerror = () => resolve();
    img.src = url;
  });
}

async function showFrame(seq, frame) {
  if (page.loadingSeq) { page.pending = { seq, frame }; return; }
  page.loadingSeq = seq;
  const base = `/frame/${seq}/`;
  const hasRs = frame.kind !== "events";
  const hasSecond = frame.kind === "rs" || frame.kind === "gs";
  await Promise.all([
    loadImg($("img-rs"), hasRs ? base + "rs.jpg" : null),
    loadImg($("img-corrected"), hasSecond ? base + "corrected.jpg" : null),
    loadImg($("img-events"), base + "events.jpg"),
  ]);
  page.shownSeq = seq;
  page.lastFrame = frame;
  page.framesShown += 1;
  $("img-corrected").dataset.seq = String(seq);
  $("img-corrected").dataset.method = frame.method || "";
  $("c-frame").textContent = `#${seq} (camera id ${frame.frame_id ?? "–"}, ${frame.events} events)`;
  if (frame.kind === "gs") $("label-corrected").textContent = "GS frame with events through the calibration";
  else if (frame.kind === "rs") $("label-corrected").textContent = `corrected to t_ref (${frame.method}, ${frame.t_ref})`;
  fetch(`/api/shown?seq=${seq}`, { method: "POST" }).catch(() => {});
  page.loadingSeq = 0;
  const next = page.pending;
  page.pending = null;
  if (next && next.seq > seq) showFrame(next.seq, next.frame);
}

async function post(params) {
  const q = new URLSearchParams(params).toString();
  const r = await fetch(`/api/settings?${q}`, { method: "POST" });
  const body = await r.json();
  if (!r.ok) { $("message").textContent = body.error; return; }
  $("message").textContent = "";
  showSettings(body);
}

$("method").addEventListener("change", (e) => post({ method: e.target.value }));
$("tref").addEventListener("input", (e) => { $("tref-value").textContent = `row ${e.target.value}`; });
$("tref").addEventListener("change", (e) => post({ t_ref: e.target.value }));

function connect() {
  const es = new EventSource("/api/updates");
  es.onmessage = (e) => {
    const m = JSON.parse(e.data);
    if (m.type === "hello") {
      const a = m.about || {};
      $("about").textContent = a.source ? `${a.source} · ${a.mode}` : "";
      $("state").textContent = "live"; $("state").className = "live";
      showSettings(m.settings); showStats(m.stats);
      if (m.ended) showEnded(m.ended);
    } else if (m.type === "frame") {
      if (m.seq > page.shownSeq) showFrame(m.seq, m.frame);
    } else if (m.type === "stats") {
      showStats(m.stats);
    } else if (m.type === "settings") {
      showSettings(m.settings);
    } else if (m.type === "end") {
      showEnded(m.why);
    }
  };
  es.onerror = () => {
    if (!page.ended) { $("state").textContent = "connection lost, retrying…"; $("state").className = "lost"; }
  };
}
connect();
