//! The page's HTTP server (axum on a small tokio runtime of its own thread).
//!
//! | route | what |
//! |---|---|
//! | `GET /` (`/app.js`, `/style.css`) | the page, embedded in the binary |
//! | `GET /api/updates` | SSE: `hello` (what is previewed, settings), `frame` (a new frame is ready: its number and facts), `stats` (4 per second), `end` (the stream ended) |
//! | `GET /api/stats` | the counters as JSON |
//! | `GET /api/settings`, `POST /api/settings?method=M&t_ref=ROW` | the settings; a bad value is a 400 saying why |
//! | `GET /frame/{seq}/{rs,corrected,events}.jpg` | a recent frame's panels (404 once gone) |
//! | `GET /latest/corrected.png`, `/latest/corrected.jpg` | the newest corrected frame, lossless PNG or the page's JPEG |
//! | `POST /api/shown?seq=N` | the page showed frame N (the "on the page" latency) |
//!
//! Each SSE client reads its own bounded broadcast receiver: a client that stops reading
//! lags, and is dropped at its first lag (the browser's EventSource reconnects if it is still
//! there); nobody else waits for it. Images are fetched per frame, so a slow client simply
//! fetches fewer frames.
use std::collections::BTreeMap;
use std::convert::Infallible;
use std::net::SocketAddr;
use std::sync::atomic::Ordering::Relaxed;
use std::sync::Arc;
use std::time::Duration;

use axum::extract::{Path, Query, State};
use axum::http::{header, StatusCode};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, Router};
use tokio_stream::wrappers::BroadcastStream;
use tokio_stream::StreamExt as _;

use super::error::PreviewError;
use super::hub::{lock, Hub, Panel};
use super::jpeg::encode_png;

const INDEX: &str = include_str!("page/index.html");
const APP_JS: &str = include_str!("page/app.js");
const STYLE: &str = include_str!("page/style.css");

/// The message that ends every SSE stream (the server is shutting down).
const CLOSE: &str = "{\"type\":\"close\"}";

/// A running server: [`Server::shutdown`] ends it.
pub struct Server {
    pub addr: SocketAddr,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

/// Binds `listen` and serves `hub` on a thread of its own.
pub fn start(listen: SocketAddr, hub: Arc<Hub>) -> Result<Server, PreviewError> {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .thread_name("preview-http")
        .enable_all()
        .build()
        .map_err(|source| PreviewError::Start {
            what: "HTTP runtime",
            source,
        })?;
    let bind = |source| PreviewError::Bind { listen, source };
    let listener = rt
        .block_on(tokio::net::TcpListener::bind(listen))
        .map_err(bind)?;
    let addr = listener.local_addr().map_err(bind)?;
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let app = router(Arc::clone(&hub));
    let thread = std::thread::Builder::new()
        .name("preview-server".into())
        .spawn(move || {
            rt.block_on(async move {
                let ticker = tokio::spawn(tick(Arc::clone(&hub)));
                let (closed_tx, closed_rx) = tokio::sync::oneshot::channel::<()>();
                let serve = tokio::spawn(async move {
                    let r = axum::serve(listener, app)
                        .with_graceful_shutdown(async {
                            let _ = closed_rx.await;
                        })
                        .await;
                    if let Err(e) = r {
                        tracing::warn!("preview server: {e}");
                    }
                });
                let _ = stop_rx.await;
                let _ = hub.updates.send(Arc::from(CLOSE));
                let _ = closed_tx.send(());
                ticker.abort();
                let _ = tokio::time::timeout(Duration::from_secs(2), serve).await;
            });
            rt.shutdown_timeout(Duration::from_millis(200));
        })
        .map_err(|source| PreviewError::Start {
            what: "server thread",
            source,
        })?;
    Ok(Server {
        addr,
        stop: Some(stop_tx),
        thread: Some(thread),
    })
}

impl Server {
    pub fn shutdown(mut self) {
        self.stop_now();
    }

    fn stop_now(&mut self) {
        if let Some(s) = self.stop.take() {
            let _ = s.send(());
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.stop_now();
    }
}

async fn tick(hub: Arc<Hub>) {
    let mut every = tokio::time::interval(Duration::from_millis(250));
    loop {
        every.tick().await;
        let v = serde_json::json!({ "type": "stats", "stats": hub.stats_json() });
        hub.send(&v);
    }
}

pub fn router(hub: Arc<Hub>) -> Router {
    Router::new()
        .route(
            "/",
            get(|| async { asset("text/html; charset=utf-8", INDEX) }),
        )
        .route(
            "/index.html",
            get(|| async { asset("text/html; charset=utf-8", INDEX) }),
        )
        .route(
            "/app.js",
            get(|| async { asset("text/javascript; charset=utf-8", APP_JS) }),
        )
        .route(
            "/style.css",
            get(|| async { asset("text/css; charset=utf-8", STYLE) }),
        )
        .route("/api/updates", get(updates))
        .route("/api/stats", get(stats))
        .route("/api/settings", get(get_settings).post(set_settings))
        .route("/api/shown", post(shown))
        .route("/frame/{seq}/{file}", get(frame))
        .route("/latest/{file}", get(latest))
        .fallback(|| async { bad(StatusCode::NOT_FOUND, "no such page".into()) })
        .with_state(hub)
}

fn asset(kind: &'static str, body: &'static str) -> Response {
    (
        [
            (header::CONTENT_TYPE, kind),
            (header::CACHE_CONTROL, "no-cache"),
        ],
        body,
    )
        .into_response()
}

fn bad(code: StatusCode, message: String) -> Response {
    (code, Json(serde_json::json!({ "error": message }))).into_response()
}

fn jpeg(bytes: Vec<u8>) -> Response {
    (
        [
            (header::CONTENT_TYPE, "image/jpeg"),
            (header::CACHE_CONTROL, "no-store"),
        ],
        bytes,
    )
        .into_response()
}

async fn stats(State(hub): State<Arc<Hub>>) -> Response {
    Json(hub.stats_json()).into_response()
}

async fn get_settings(
    State(hub): State<Arc<Hub>>,
    Query(q): Query<BTreeMap<String, String>>,
) -> Response {
    if let Some(k) = q.keys().next() {
        return bad(
            StatusCode::BAD_REQUEST,
            format!("parameter `{k}`: GET /api/settings takes none; change settings with POST"),
        );
    }
    let h = hub.height.load(Relaxed);
    Json(hub.settings().to_json(h)).into_response()
}

async fn set_settings(
    State(hub): State<Arc<Hub>>,
    Query(q): Query<BTreeMap<String, String>>,
) -> Response {
    let h = hub.height.load(Relaxed);
    let mut s = lock(&hub.settings);
    match s.with_query(&q, h) {
        Ok(new) => {
            *s = new;
            drop(s);
            tracing::info!(method = %new.method, t_ref = %new.t_ref, "preview: settings changed");
            let json = new.to_json(h);
            hub.send(&serde_json::json!({ "type": "settings", "settings": json }));
            Json(new.to_json(h)).into_response()
        }
        Err(e) => bad(StatusCode::BAD_REQUEST, e.to_string()),
    }
}

async fn shown(State(hub): State<Arc<Hub>>, Query(q): Query<BTreeMap<String, String>>) -> Response {
    let seq = match (q.get("seq"), q.len()) {
        (Some(s), 1) => match s.parse::<u64>() {
            Ok(v) => v,
            Err(_) => {
                return bad(
                    StatusCode::BAD_REQUEST,
                    format!("seq `{s}` is not a frame number"),
                )
            }
        },
        _ => {
            return bad(
                StatusCode::BAD_REQUEST,
                "expected one parameter, seq=N".into(),
            )
        }
    };
    if hub.shown(seq) {
        StatusCode::NO_CONTENT.into_response()
    } else {
        bad(
            StatusCode::NOT_FOUND,
            format!("frame {seq} is no longer kept"),
        )
    }
}

async fn frame(State(hub): State<Arc<Hub>>, Path((seq, file)): Path<(String, String)>) -> Response {
    let Ok(seq) = seq.parse::<u64>() else {
        return bad(
            StatusCode::BAD_REQUEST,
            format!("frame `{seq}` is not a frame number"),
        );
    };
    let panel = match Panel::parse(&file) {
        Ok(p) => p,
        Err(e) => return bad(StatusCode::BAD_REQUEST, e.to_string()),
    };
    let Some(p) = hub.frame(seq) else {
        return bad(
            StatusCode::NOT_FOUND,
            format!("frame {seq} is not kept (only the newest few are)"),
        );
    };
    let i = match panel {
        Panel::Rs => 0,
        Panel::Corrected => 1,
        Panel::Events => 2,
    };
    match &p.jpeg[i] {
        Some(b) => jpeg(b.clone()),
        None => bad(
            StatusCode::NOT_FOUND,
            format!("frame {seq} has no {file} panel"),
        ),
    }
}

async fn latest(State(hub): State<Arc<Hub>>, Path(file): Path<String>) -> Response {
    let Some(p) = hub.latest() else {
        return bad(StatusCode::NOT_FOUND, "no corrected frame yet".into());
    };
    let seq = p.seq.to_string();
    match file.as_str() {
        "corrected.jpg" => match &p.jpeg[1] {
            Some(b) => (
                [(header::CONTENT_TYPE, "image/jpeg")],
                [("x-frame-seq", seq)],
                b.clone(),
            )
                .into_response(),
            None => bad(StatusCode::NOT_FOUND, "no corrected panel".into()),
        },
        "corrected.png" => {
            let Some(img) = p.second.clone() else {
                return bad(StatusCode::NOT_FOUND, "no corrected panel".into());
            };
            match tokio::task::spawn_blocking(move || encode_png(&img)).await {
                Ok(Ok(png)) => (
                    [(header::CONTENT_TYPE, "image/png")],
                    [("x-frame-seq", seq)],
                    png,
                )
                    .into_response(),
                Ok(Err(e)) => bad(StatusCode::INTERNAL_SERVER_ERROR, e),
                Err(e) => bad(StatusCode::INTERNAL_SERVER_ERROR, e.to_string()),
            }
        }
        other => bad(
            StatusCode::BAD_REQUEST,
            format!("`{other}` is unknown: corrected.png or corrected.jpg"),
        ),
    }
}

/// Decrements the client count when an SSE stream is dropped.
struct ClientGuard(Arc<Hub>);

impl Drop for ClientGuard {
    fn drop(&mut self) {
        let mut s = lock(&self.0.stats);
        s.sse_clients = s.sse_clients.saturating_sub(1);
    }
}

async fn updates(
    State(hub): State<Arc<Hub>>,
) -> Sse<impl tokio_stream::Stream<Item = Result<Event, Infallible>>> {
    Sse::new(update_stream(hub).map(|m| Ok(Event::default().data(&*m))))
        .keep_alive(KeepAlive::default())
}

/// One client's update messages: `hello`, then every broadcast until the close message, or
/// until this client lags behind the bounded channel (it stopped reading): then the stream ends
/// and the drop is counted, so nothing is ever buffered for a client that does not read.
fn update_stream(hub: Arc<Hub>) -> impl tokio_stream::Stream<Item = Arc<str>> {
    let rx = hub.updates.subscribe();
    lock(&hub.stats).sse_clients += 1;
    let hello = serde_json::json!({
        "type": "hello",
        "about": hub.about,
        "stats": hub.stats_json(),
        "settings": hub.settings().to_json(hub.height.load(Relaxed)),
        "ended": lock(&hub.ended).clone(),
    })
    .to_string();
    let guard = ClientGuard(Arc::clone(&hub));
    let stream = tokio_stream::once(Ok::<Arc<str>, _>(Arc::from(hello)))
        .chain(BroadcastStream::new(rx))
        .map_while(move |msg| {
            let _keep = &guard;
            match msg {
                Ok(m) if &*m == CLOSE => None,
                Ok(m) => Some(m),
                Err(_lagged) => {
                    // This client stopped reading: drop it rather than buffer for it.
                    lock(&guard.0.stats).sse_dropped += 1;
                    None
                }
            }
        });
    stream
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::acquire::preview::settings::{MethodChoice, Settings, TRef};

    /// A client that reads nothing while more messages than the channel holds go out is
    /// dropped when it next reads (its stream ends after `hello`), the drop is counted, and a
    /// client that keeps reading gets every message.
    #[test]
    fn a_client_that_stops_reading_is_dropped_and_counted() {
        let settings = Settings {
            method: "integrate".parse::<MethodChoice>().unwrap(),
            t_ref: TRef::Middle,
        };
        let hub = Arc::new(Hub::new(settings, 100, 1, serde_json::json!({})));
        let rt = tokio::runtime::Builder::new_current_thread()
            .build()
            .unwrap();
        rt.block_on(async {
            let mut stalled = Box::pin(update_stream(Arc::clone(&hub)));
            let mut reading = Box::pin(update_stream(Arc::clone(&hub)));
            assert!(stalled.next().await.unwrap().contains("hello"));
            assert!(reading.next().await.unwrap().contains("hello"));
            assert_eq!(lock(&hub.stats).sse_clients, 2);
            for i in 0..200 {
                hub.updates
                    .send(Arc::from(format!("{{\"n\":{i}}}")))
                    .unwrap();
                assert_eq!(&*reading.next().await.unwrap(), format!("{{\"n\":{i}}}"));
            }
            assert!(
                stalled.next().await.is_none(),
                "the stalled client was not dropped"
            );
            assert_eq!(lock(&hub.stats).sse_dropped, 1);
            drop(stalled);
            assert_eq!(lock(&hub.stats).sse_clients, 1);
        });
    }
}
