//! The labelling server (axum): one page with the task's instruction, the queried pair as one
//! side-by-side looping clip, buttons and keys (← or 1: left better, → or 2: right better,
//! = : equally good, s: can't tell, u: undo), progress and the budget left; and a small JSON API
//! the page (or a script) talks to.
//!
//! - Binds to 127.0.0.1 unless told otherwise; any other address needs a token, which every API
//!   request then carries (`Authorization: Bearer TOKEN` or `?token=TOKEN`).
//! - Bodies are limited to 4 KiB and validated field by field; errors are JSON
//!   `{"error": "..."}` with a 4xx status that names the bad value.
//! - `POST /api/label` answers 200 only after the label is committed to the store (fsync'd).

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;

use axum::Router;
use axum::body::Bytes;
use axum::extract::{DefaultBodyLimit, Path, Query, State};
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::{get, post};
use serde::Serialize;
use serde_json::{Value, json};

use crate::store::{Answer, LabelStore, Posted, StoreError};

/// The clip file of pair `pair` of round `round`.
pub fn clip_name(round: i64, pair: i64) -> String {
    format!("round{round:05}-pair{pair:04}.png")
}

/// Request bodies above this are refused with 413.
pub const MAX_BODY: usize = 4096;

#[derive(Debug, Clone)]
pub struct ServerConfig {
    pub bind: SocketAddr,
    /// Required when `bind` is not a loopback address.
    pub token: Option<String>,
    pub task: String,
    pub instruction: String,
    /// The run's feedback budget in pairs; the page shows what is left of it after the pairs
    /// asked so far ("budget left").
    pub budget: i64,
    /// Folder with one clip per query, named by [`clip_name`].
    pub clips: PathBuf,
    /// What the trainer does while it waits: "paused" or "training on the current reward".
    pub waiting: String,
}

pub struct AppState {
    pub store: Arc<LabelStore>,
    pub config: ServerConfig,
}

#[derive(Debug, thiserror::Error)]
pub enum ServerError {
    #[error(
        "binding to {0} exposes the labelling page beyond this machine: give a token (--token) or bind to 127.0.0.1"
    )]
    NeedsToken(SocketAddr),
    #[error("cannot listen on {addr}: {message}")]
    Bind { addr: SocketAddr, message: String },
}

fn error(status: StatusCode, message: impl Into<String>) -> Response {
    (status, axum::Json(json!({ "error": message.into() }))).into_response()
}

fn store_error(e: StoreError) -> Response {
    match e {
        StoreError::UnknownQuery(_) => error(StatusCode::NOT_FOUND, e.to_string()),
        StoreError::Conflict { .. } | StoreError::Closed(_) => {
            error(StatusCode::CONFLICT, e.to_string())
        }
        other => error(StatusCode::INTERNAL_SERVER_ERROR, other.to_string()),
    }
}

fn authorised(state: &AppState, headers: &HeaderMap, query: &Query<Vec<(String, String)>>) -> bool {
    let Some(token) = &state.config.token else {
        return true;
    };
    let bearer = headers
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.strip_prefix("Bearer "));
    let param = query
        .0
        .iter()
        .find(|(k, _)| k == "token")
        .map(|(_, v)| v.as_str());
    bearer == Some(token.as_str()) || param == Some(token.as_str())
}

macro_rules! guard {
    ($state:expr, $headers:expr, $query:expr) => {
        if !authorised(&$state, &$headers, &$query) {
            return error(
                StatusCode::UNAUTHORIZED,
                "missing or wrong token: send `Authorization: Bearer TOKEN` or `?token=TOKEN`",
            );
        }
    };
}

#[derive(Serialize)]
struct StateView {
    task: String,
    instruction: String,
    asked: i64,
    answered: i64,
    skipped: i64,
    pending: i64,
    budget_left: i64,
    waiting: String,
    next: Option<i64>,
}

async fn page() -> Html<&'static str> {
    Html(include_str!("page.html"))
}

async fn state_view(
    State(state): State<Arc<AppState>>,
    headers: HeaderMap,
    query: Query<Vec<(String, String)>>,
) -> Response {
    guard!(state, headers, query);
    let (p, pending) = match (state.store.progress(), state.store.pending()) {
        (Ok(p), Ok(q)) => (p, q),
        (Err(e), _) | (_, Err(e)) => return store_error(e),
    };
    axum::Json(StateView {
        task: state.config.task.clone(),
        instruction: state.config.instruction.clone(),
        asked: p.asked,
        answered: p.answered,
        skipped: p.skipped,
        pending: p.pending,
        budget_left: (state.config.budget - p.asked).max(0),
        waiting: state.config.waiting.clone(),
        next: pending.first().copied(),
    })
    .into_response()
}

async fn clip(
    State(state): State<Arc<AppState>>,
    Path(id): Path<String>,
    headers: HeaderMap,
    query: Query<Vec<(String, String)>>,
) -> Response {
    guard!(state, headers, query);
    let Ok(id) = id.parse::<i64>() else {
        return error(
            StatusCode::BAD_REQUEST,
            format!("query id \"{id}\" is not a number"),
        );
    };
    let q = match state.store.query(id) {
        Ok(q) => q,
        Err(e) => return store_error(e),
    };
    match std::fs::read(state.config.clips.join(clip_name(q.round, q.pair))) {
        Ok(bytes) => ([(header::CONTENT_TYPE, "image/apng")], bytes).into_response(),
        Err(_) => error(StatusCode::NOT_FOUND, format!("query {id} has no clip yet")),
    }
}

/// The JSON object of a body, or the 4xx response saying why not.
fn object(body: &Bytes) -> Result<serde_json::Map<String, Value>, Response> {
    match serde_json::from_slice::<Value>(body) {
        Ok(Value::Object(m)) => Ok(m),
        Ok(_) => Err(error(
            StatusCode::BAD_REQUEST,
            "the body must be a JSON object",
        )),
        Err(e) => Err(error(
            StatusCode::BAD_REQUEST,
            format!("the body is not JSON: {e}"),
        )),
    }
}

fn annotator(m: &serde_json::Map<String, Value>) -> Result<String, Response> {
    match m.get("annotator") {
        Some(Value::String(s)) if !s.trim().is_empty() && s.chars().count() <= 64 => {
            Ok(s.trim().to_string())
        }
        Some(v) => Err(error(
            StatusCode::UNPROCESSABLE_ENTITY,
            format!("annotator {v} must be a name of 1 to 64 characters"),
        )),
        None => Err(error(
            StatusCode::UNPROCESSABLE_ENTITY,
            "annotator is missing: send your name, e.g. \"annotator\": \"alice\"",
        )),
    }
}

async fn label(
    State(state): State<Arc<AppState>>,
    headers: HeaderMap,
    query: Query<Vec<(String, String)>>,
    body: Bytes,
) -> Response {
    guard!(state, headers, query);
    let m = match object(&body) {
        Ok(m) => m,
        Err(r) => return r,
    };
    let unprocessable = |msg: String| error(StatusCode::UNPROCESSABLE_ENTITY, msg);
    let id = match m.get("query_id") {
        Some(Value::Number(n)) if n.as_i64().is_some() => n.as_i64().unwrap_or_default(),
        Some(v) => return unprocessable(format!("query_id {v} must be an integer query id")),
        None => return unprocessable("query_id is missing".into()),
    };
    let answer = match m.get("answer") {
        Some(Value::String(s)) => match Answer::parse(s) {
            Some(a) => a,
            None => {
                return unprocessable(format!(
                    "answer \"{s}\" is not one of left, right, equal, skip"
                ));
            }
        },
        Some(v) => {
            return unprocessable(format!(
                "answer {v} must be a string: left, right, equal or skip"
            ));
        }
        None => return unprocessable("answer is missing (left, right, equal or skip)".into()),
    };
    let who = match annotator(&m) {
        Ok(a) => a,
        Err(r) => return r,
    };
    let latency = match m.get("latency_ms") {
        None => 0,
        Some(Value::Number(n)) if n.as_i64().is_some_and(|v| v >= 0) => n.as_i64().unwrap_or(0),
        Some(v) => return unprocessable(format!("latency_ms {v} must be a non-negative integer")),
    };
    if let Some(k) = m
        .keys()
        .find(|k| !["query_id", "answer", "annotator", "latency_ms"].contains(&k.as_str()))
    {
        return unprocessable(format!(
            "unknown field \"{k}\"; a label has query_id, answer, annotator, latency_ms"
        ));
    }
    let who2 = who.clone();
    match on_store(&state.store, move |s| s.label(id, answer, &who2, latency)).await {
        Ok(p) => axum::Json(json!({
            "saved": true,
            "query_id": id,
            "answer": answer.as_str(),
            "annotator": who,
            "already": p == Posted::AlreadySaved,
        }))
        .into_response(),
        Err(r) => r,
    }
}

async fn undo(
    State(state): State<Arc<AppState>>,
    headers: HeaderMap,
    query: Query<Vec<(String, String)>>,
    body: Bytes,
) -> Response {
    guard!(state, headers, query);
    let m = match object(&body) {
        Ok(m) => m,
        Err(r) => return r,
    };
    let who = match annotator(&m) {
        Ok(a) => a,
        Err(r) => return r,
    };
    let who2 = who.clone();
    match on_store(&state.store, move |s| s.undo(&who2)).await {
        Ok(Some(id)) => axum::Json(json!({ "undone": id })).into_response(),
        Ok(None) => error(
            StatusCode::NOT_FOUND,
            format!("{who} has no label left to undo in the open rounds"),
        ),
        Err(r) => r,
    }
}

/// Runs a label-store call (it fsyncs) off the async workers; its error, or a 500 if the task
/// died, comes back as the response to send.
async fn on_store<T: Send + 'static>(
    store: &Arc<LabelStore>,
    f: impl FnOnce(&LabelStore) -> Result<T, StoreError> + Send + 'static,
) -> Result<T, Response> {
    let store = Arc::clone(store);
    match tokio::task::spawn_blocking(move || f(&store)).await {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(store_error(e)),
        Err(e) => Err(error(StatusCode::INTERNAL_SERVER_ERROR, e.to_string())),
    }
}

pub fn router(state: Arc<AppState>) -> Router {
    Router::new()
        .route("/", get(page))
        .route("/api/state", get(state_view))
        .route("/api/clip/{id}", get(clip))
        .route("/api/label", post(label))
        .route("/api/undo", post(undo))
        .layer(DefaultBodyLimit::max(MAX_BODY))
        .with_state(state)
}

/// A server running on its own thread and runtime, stopped on drop.
pub struct Server {
    pub addr: SocketAddr,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Drop for Server {
    fn drop(&mut self) {
        if let Some(s) = self.stop.take() {
            let _ = s.send(());
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Starts the server; returns once it listens.
pub fn start(config: ServerConfig, store: Arc<LabelStore>) -> Result<Server, ServerError> {
    if !config.bind.ip().is_loopback() && config.token.is_none() {
        return Err(ServerError::NeedsToken(config.bind));
    }
    let addr = config.bind;
    let listener = std::net::TcpListener::bind(addr).map_err(|e| ServerError::Bind {
        addr,
        message: e.to_string(),
    })?;
    let bound = listener.local_addr().map_err(|e| ServerError::Bind {
        addr,
        message: e.to_string(),
    })?;
    listener
        .set_nonblocking(true)
        .map_err(|e| ServerError::Bind {
            addr,
            message: e.to_string(),
        })?;
    let (tx, rx) = tokio::sync::oneshot::channel::<()>();
    let state = Arc::new(AppState { store, config });
    let thread = std::thread::spawn(move || {
        let Ok(rt) = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
        else {
            return;
        };
        rt.block_on(async move {
            let Ok(listener) = tokio::net::TcpListener::from_std(listener) else {
                return;
            };
            let _ = axum::serve(listener, router(state))
                .with_graceful_shutdown(async {
                    let _ = rx.await;
                })
                .await;
        });
    });
    Ok(Server {
        addr: bound,
        stop: Some(tx),
        thread: Some(thread),
    })
}
