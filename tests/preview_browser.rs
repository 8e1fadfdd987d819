//! `evshutter preview` end to end in a real browser: headless Chromium (driven through
//! chromedriver's WebDriver API) opens the page of a `--mock` replay of a simulated sequence;
//! the corrected panel read back from the page matches `evshutter correct` on the same frame
//! (PSNR ≥ 35 dB after JPEG), the counters advance, switching the method changes the image,
//! the end of the replay is shown, and a bad parameter gets a 400. Writes a screenshot
//! (`preview.png` in cargo's test scratch folder, target/tmp/; docs/preview.png with
//! EVSHUTTER_UPDATE_SCREENSHOT=1).
//!
//! Needs the Debian packages `chromium` and `chromium-driver`; skips, saying so, without them.
use crate::common;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use base64::Engine as _;
use serde_json::{json, Value};

fn find(names: &[&str]) -> Option<PathBuf> {
    names.iter().map(PathBuf::from).find(|p| p.exists())
}

struct Kill(Child);
impl Drop for Kill {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn agent() -> ureq::Agent {
    ureq::Agent::config_builder()
        .http_status_as_error(false)
        .timeout_global(Some(Duration::from_secs(60)))
        .build()
        .into()
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn wait_http(agent: &ureq::Agent, url: &str) {
    let t = Instant::now();
    while agent.get(url).call().is_err() {
        assert!(
            t.elapsed() < Duration::from_secs(30),
            "{url} never answered"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// A WebDriver session.
struct Browser {
    agent: ureq::Agent,
    base: String,
}

/// Ends the session, so that chromedriver closes Chromium also when an assertion fails (a
/// panicking test used to leave Chromium running after chromedriver was killed).
impl Drop for Browser {
    fn drop(&mut self) {
        let _ = self.agent.delete(&self.base).call();
    }
}

impl Browser {
    fn call(&self, method: &str, path: &str, body: Option<Value>) -> Value {
        let url = format!("{}{}", self.base, path);
        let mut r = match (method, body) {
            ("GET", _) => self.agent.get(&url).call(),
            ("DELETE", _) => self.agent.delete(&url).call(),
            (_, b) => self.agent.post(&url).send_json(b.unwrap_or(json!({}))),
        }
        .unwrap_or_else(|e| panic!("{method} {url}: {e}"));
        let status = r.status();
        let v: Value = r.body_mut().read_json().unwrap();
        assert!(status.is_success(), "{method} {path}: {status} {v}");
        v["value"].clone()
    }

    fn js(&self, script: &str) -> Value {
        self.call(
            "POST",
            "/execute/sync",
            Some(json!({ "script": script, "args": [] })),
        )
    }

    fn wait_js(&self, what: &str, script: &str, limit: Duration) -> Value {
        let t = Instant::now();
        loop {
            let v = self.js(script);
            if !v.is_null() && v != json!(false) {
                return v;
            }
            assert!(t.elapsed() < limit, "timed out waiting for {what}");
            std::thread::sleep(Duration::from_millis(100));
        }
    }
}

/// The displayed corrected panel: its frame and its pixels (drawn onto a canvas, returned as
/// a lossless PNG data URL).
const READ_PANEL: &str = r#"
const img = document.getElementById('img-corrected');
const st = window.previewState;
if (!img.complete || !img.naturalWidth || !st.lastFrame) return null;
const c = document.createElement('canvas');
c.width = img.naturalWidth; c.height = img.naturalHeight;
c.getContext('2d').drawImage(img, 0, 0);
return { seq: st.shownSeq, frame_id: st.lastFrame.frame_id, method: st.lastFrame.method,
         shown: st.framesShown, png: c.toDataURL('image/png') };
"#;

fn decode_png_data_url(url: &str) -> image::RgbImage {
    let b64 = url
        .strip_prefix("data:image/png;base64,")
        .expect("a PNG data URL");
    let bytes = base64::engine::general_purpose::STANDARD
        .decode(b64)
        .unwrap();
    image::load_from_memory(&bytes).unwrap().to_rgb8()
}

fn psnr(a: &image::RgbImage, b: &image::RgbImage) -> f64 {
    assert_eq!(a.dimensions(), b.dimensions());
    let se: f64 = a
        .as_raw()
        .iter()
        .zip(b.as_raw())
        .map(|(&x, &y)| (x as f64 - y as f64).powi(2))
        .sum();
    let mse = se / a.as_raw().len() as f64;
    if mse == 0.0 {
        return f64::INFINITY;
    }
    10.0 * (255.0f64 * 255.0 / mse).log10()
}

fn offline(dir: &Path, frame: u64) -> image::RgbImage {
    let p = dir.join(format!("{frame:06}_000.png"));
    image::open(&p)
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
        .to_rgb8()
}

#[test]
fn preview_page_in_headless_chromium() {
    let (Some(chromium), Some(driver)) = (
        find(&["/usr/bin/chromium", "/usr/bin/chromium-browser"]),
        find(&["/usr/bin/chromedriver", "/usr/lib/chromium/chromedriver"]),
    ) else {
        eprintln!(
            "skipping: headless Chromium is not installed (apt-get install chromium chromium-driver)"
        );
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let seq = common::simulate_demo(tmp.path(), "8", "192", "120", &[]);
    let s = seq.to_str().unwrap();
    let off = tmp.path().join("offline");
    common::run_evshutter(&[
        "correct",
        s,
        "--method",
        "integrate",
        "-o",
        off.to_str().unwrap(),
    ]);

    // The browser starts before the preview: on a loaded machine Chromium's start took longer
    // than the whole replay, and the page then only ever saw its last frame.
    let agent = agent();
    let dport = free_port();
    let _driver = Kill(
        Command::new(&driver)
            .arg(format!("--port={dport}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    let dbase = format!("http://127.0.0.1:{dport}");
    wait_http(&agent, &format!("{dbase}/status"));
    let profile = tmp.path().join("chromium-profile");
    let caps = json!({ "capabilities": { "alwaysMatch": {
        "browserName": "chrome",
        "goog:chromeOptions": {
            "binary": chromium,
            "args": ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                     "--no-first-run", "--disable-background-networking",
                     "--disable-component-update", "--disable-sync",
                     "--disable-dev-shm-usage", "--window-size=1500,900",
                     format!("--user-data-dir={}", profile.display())],
        }
    }}});
    let mut r = agent
        .post(&format!("{dbase}/session"))
        .send_json(&caps)
        .unwrap();
    let v: Value = r.body_mut().read_json().unwrap();
    let id = v["value"]["sessionId"]
        .as_str()
        .unwrap_or_else(|| panic!("no session: {v}"))
        .to_string();
    let b = Browser {
        agent: agent.clone(),
        base: format!("{dbase}/session/{id}"),
    };
    let port = free_port();
    let listen = format!("127.0.0.1:{port}");
    let page = format!("http://{listen}/");
    // 8 frames at 30 Hz slowed 25× ≈ 7 s of replay: time to see the counters advance and a
    // `warp` frame after the switch even on a loaded machine.
    let preview = Kill(
        Command::new(env!("CARGO_BIN_EXE_evshutter"))
            .args([
                "preview",
                "--mock",
                s,
                "--speed",
                "0.04",
                "--method",
                "integrate",
                "--listen",
                &listen,
                "--exit-after-end",
                "60",
            ])
            .stdout(Stdio::null())
            .spawn()
            .unwrap(),
    );
    wait_http(&agent, &page);

    // Bad parameters: 400 with a message.
    for (q, says) in [
        ("method=sharpen", "sharpen"),
        ("t_ref=5000", "outside the frame"),
        ("t_ref=-1", "outside the frame"),
        ("speed=2", "unknown"),
    ] {
        let mut r = agent
            .post(&format!("{page}api/settings?{q}"))
            .send_empty()
            .unwrap();
        assert_eq!(r.status(), 400, "{q}");
        let body = r.body_mut().read_to_string().unwrap();
        assert!(body.contains(says), "{q}: {body}");
    }
    let r = agent
        .get(&format!("{page}frame/1/thumbnail.jpg"))
        .call()
        .unwrap();
    assert_eq!(r.status(), 400);

    b.call("POST", "/url", Some(json!({ "url": page })));

    // The corrected panel matches the offline correction of the same frame.
    // (A frame whose events did not arrive in time is shown as it is, labelled `none`: on a
    // loaded machine the first frames can be such.)
    let first = b.wait_js(
        "a corrected frame",
        &format!("const r = (function(){{ {READ_PANEL} }})(); return r && r.method === 'integrate' ? r : null;"),
        Duration::from_secs(40),
    );
    let img = decode_png_data_url(first["png"].as_str().unwrap());
    let frame_id = first["frame_id"].as_u64().unwrap();
    let reference = offline(&off, frame_id);
    let p = psnr(&img, &reference);
    eprintln!("frame {frame_id}: PSNR {p:.2} dB page vs offline correct");
    assert!(p >= 35.0, "frame {frame_id}: {p:.2} dB");
    assert_eq!(first["method"], "integrate");

    // The counters advance.
    let frames_text = |b: &Browser| b.js("return document.getElementById('c-frames').textContent");
    let before = frames_text(&b);
    b.wait_js(
        "the counters to advance",
        &format!(
            "return window.previewState.framesShown > {} && document.getElementById('c-frames').textContent !== {}",
            first["shown"], before
        ),
        Duration::from_secs(20),
    );
    let lat = b.js("return document.getElementById('c-lat-ready').textContent");
    assert!(lat.as_str().unwrap().contains("p95"), "{lat}");

    // Switching the method changes the image.
    b.js("const s = document.getElementById('method'); s.value = 'warp'; s.dispatchEvent(new Event('change')); return true;");
    let warped = b.wait_js(
        "a warp frame",
        &format!("const r = (function(){{ {READ_PANEL} }})(); return r && r.method === 'warp' ? r : null;"),
        Duration::from_secs(40),
    );
    let wimg = decode_png_data_url(warped["png"].as_str().unwrap());
    let wid = warped["frame_id"].as_u64().unwrap();
    let against = psnr(&wimg, &offline(&off, wid));
    assert!(
        against < 60.0,
        "warp looks exactly like integrate: {against:.1} dB"
    );
    assert_ne!(wimg.as_raw(), offline(&off, wid).as_raw());

    // The end of the replay is shown.
    let ended = b.wait_js(
        "the end of the replay",
        "const s = document.getElementById('state'); return s.dataset.ended === '1' ? s.textContent : null;",
        Duration::from_secs(60),
    );
    assert!(ended.as_str().unwrap().contains("replay ended"), "{ended}");

    let shot = b.call("GET", "/screenshot", None);
    let png = base64::engine::general_purpose::STANDARD
        .decode(shot.as_str().unwrap())
        .unwrap();
    // The scratch folder cargo makes for integration tests (wherever CARGO_TARGET_DIR is).
    let shot_path = Path::new(env!("CARGO_TARGET_TMPDIR")).join("preview.png");
    std::fs::write(&shot_path, &png).unwrap_or_else(|e| panic!("{}: {e}", shot_path.display()));
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    if std::env::var_os("EVSHUTTER_UPDATE_SCREENSHOT").is_some() {
        std::fs::write(root.join("docs/preview.png"), &png).unwrap();
    }
    drop(b);
    drop(preview);
}
