//! The HTTP API (axum). Routes, statuses and bodies are specified in `proto/openapi.yaml`; the
//! JSON types are in `proto::api`.
//!
//! # Blob responses (`GET|HEAD /v1/cas/{blake3}`)
//!
//! - `ETag: "<digest>"` (strong: the name is the content), `Cache-Control: public,
//!   max-age=31536000, immutable`, `Accept-Ranges: bytes`, `Vary: Accept-Encoding`.
//! - `If-None-Match` listing the ETag (or `*`) gives `304` with no body.
//! - One `Range: bytes=a-b | a- | -n` gives `206` with `Content-Range: bytes a-b/len`; a range
//!   starting past the end gives `416` with `Content-Range: bytes */len`. A header with several
//!   ranges, or one that does not parse, is ignored as RFC 9110 allows: `200` with the whole blob.
//! - Without a range, `Accept-Encoding` including `zstd` (q > 0) gives the stored file as is
//!   with `Content-Encoding: zstd` (the store's files are valid zstd streams: a skippable header
//!   frame then the data frame; they were verified when written; the client checks the digest).
//!   Otherwise the body is decompressed while streaming and verified as it goes: a blob found
//!   corrupt is quarantined and the connection is cut before the last byte.
//!
//! # Authentication
//!
//! With a token configured, `POST`, `PUT` and `DELETE` need `Authorization: Bearer <token>`,
//! compared in constant time; a missing or wrong token gives `401` with `WWW-Authenticate:
//! Bearer`. Reads are open (the daemon listens on loopback by default).

use std::convert::Infallible;
use std::sync::Arc;
use std::sync::atomic::Ordering;

use axum::Router;
use axum::body::{Body, Bytes};
use axum::extract::{Path, Query, Request, State};
use axum::http::{HeaderMap, HeaderValue, Method, StatusCode, header};
use axum::middleware::{self, Next};
use axum::response::sse::{Event as SseEvent, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::routing::{delete, get, post};
use cas::{Digest, ErrorKind as CasErrorKind};
use futures_util::{Stream, StreamExt};
use proto::api::{
    ApiError, BakeAccepted, BakeRequest, BlobStored, Event, Health, JobList, JobState, LevelList,
    Quality,
};
use serde::Deserialize;
use tokio::io::AsyncReadExt;
use tokio::sync::watch;
use tracing::warn;

use crate::baker::BakeErrorKind;
use crate::level;
use crate::scheduler;
use crate::state::{Shared, is_final, lock};

/// `Cache-Control` of every blob response.
pub const IMMUTABLE: &str = "public, max-age=31536000, immutable";

/// Largest `POST /v1/levels/{id}/bake` body accepted.
const MAX_BAKE_BODY: usize = 64 * 1024;

#[derive(Clone)]
pub(crate) struct App {
    pub shared: Arc<Shared>,
    pub shutdown: watch::Receiver<bool>,
}

/// An error answer: status, code and message, as `{"error": {"code", "message"}}`.
#[derive(Debug)]
pub(crate) struct HttpError {
    status: StatusCode,
    code: &'static str,
    message: String,
    headers: Vec<(header::HeaderName, String)>,
}

impl HttpError {
    fn new(status: StatusCode, code: &'static str, message: impl Into<String>) -> Self {
        Self {
            status,
            code,
            message: message.into(),
            headers: Vec::new(),
        }
    }

    fn with_header(mut self, name: header::HeaderName, value: String) -> Self {
        self.headers.push((name, value));
        self
    }

    fn internal(message: impl Into<String>) -> Self {
        Self::new(StatusCode::INTERNAL_SERVER_ERROR, "internal", message)
    }
}

impl IntoResponse for HttpError {
    fn into_response(self) -> Response {
        let body = serde_json::to_vec(&ApiError::new(self.code, self.message)).unwrap_or_default();
        let mut response = (self.status, body).into_response();
        let h = response.headers_mut();
        h.insert(
            header::CONTENT_TYPE,
            HeaderValue::from_static("application/json"),
        );
        for (name, value) in self.headers {
            if let Ok(v) = HeaderValue::from_str(&value) {
                h.insert(name, v);
            }
        }
        response
    }
}

type HttpResult<T> = Result<T, HttpError>;

fn json<T: serde::Serialize>(status: StatusCode, value: &T) -> Response {
    match serde_json::to_vec(value) {
        Ok(body) => (status, [(header::CONTENT_TYPE, "application/json")], body).into_response(),
        Err(e) => HttpError::internal(format!("encoding the answer: {e}")).into_response(),
    }
}

/// The router with every route of `proto/openapi.yaml`.
pub(crate) fn router(app: App) -> Router {
    Router::new()
        .route("/healthz", get(healthz))
        .route("/metrics", get(metrics))
        .route("/v1/levels", get(list_levels))
        .route("/v1/levels/{id}", get(get_level))
        .route("/v1/levels/{id}/bake", post(bake_level))
        .route("/v1/levels/{id}/texel", get(texel))
        .route(
            "/v1/cas/{digest}",
            get(get_blob).head(head_blob).put(put_blob),
        )
        .route("/v1/jobs", get(list_jobs))
        .route("/v1/jobs/{key}", delete(cancel_job))
        .route("/v1/events", get(events))
        .fallback(not_found)
        .layer(middleware::from_fn_with_state(app.clone(), auth))
        .with_state(app)
}

async fn not_found(method: Method, uri: axum::http::Uri) -> HttpError {
    HttpError::new(
        StatusCode::NOT_FOUND,
        "not_found",
        format!("no route {method} {}; see proto/openapi.yaml", uri.path()),
    )
}

/// Bearer-token check for state-changing methods.
async fn auth(State(app): State<App>, request: Request, next: Next) -> Response {
    let changes_state = matches!(
        *request.method(),
        Method::POST | Method::PUT | Method::DELETE | Method::PATCH
    );
    if let (true, Some(token)) = (changes_state, app.shared.token.as_deref()) {
        let given = request
            .headers()
            .get(header::AUTHORIZATION)
            .and_then(|v| v.to_str().ok())
            .and_then(|v| v.strip_prefix("Bearer "))
            .map(str::trim);
        let ok = given
            .is_some_and(|g| constant_time_eq::constant_time_eq(g.as_bytes(), token.as_bytes()));
        if !ok {
            let message = if given.is_none() {
                "this request changes state and needs `Authorization: Bearer <token>` (the token \
                 given to `kiln serve --token-file`)"
            } else {
                "the bearer token does not match the daemon's token"
            };
            return HttpError::new(StatusCode::UNAUTHORIZED, "unauthorized", message)
                .with_header(header::WWW_AUTHENTICATE, "Bearer".into())
                .into_response();
        }
    }
    next.run(request).await
}

async fn healthz(State(app): State<App>) -> Response {
    let levels = lock(&app.shared.levels).by_id.len();
    json(
        StatusCode::OK,
        &Health {
            status: "ok".into(),
            levels,
        },
    )
}

async fn metrics(State(app): State<App>) -> HttpResult<Response> {
    let shared = &app.shared;
    let store = shared.store.clone();
    let stats = tokio::task::spawn_blocking(move || store.stats())
        .await
        .map_err(|e| HttpError::internal(e.to_string()))?
        .map_err(|e| HttpError::internal(format!("cache stats: {e}")))?;
    let mut text = String::new();
    text.push_str(
        "# HELP kiln_jobs_executed_total Jobs actually run (cache hits excluded), by kind.\n",
    );
    text.push_str("# TYPE kiln_jobs_executed_total counter\n");
    for (kind, n) in lock(&shared.metrics.executed).iter() {
        text.push_str(&format!(
            "kiln_jobs_executed_total{{kind=\"{}\"}} {n}\n",
            prometheus_escape(kind)
        ));
    }
    let m = &shared.metrics;
    for (name, help, value) in [
        (
            "kiln_cache_hits_total",
            "Jobs answered from the action cache.",
            m.cache_hits.load(Ordering::Relaxed),
        ),
        (
            "kiln_cache_misses_total",
            "Jobs that missed the action cache and ran.",
            m.cache_misses.load(Ordering::Relaxed),
        ),
    ] {
        text.push_str(&format!(
            "# HELP {name} {help}\n# TYPE {name} counter\n{name} {value}\n"
        ));
    }
    text.push_str("# HELP kiln_jobs Jobs in the job table, by state.\n# TYPE kiln_jobs gauge\n");
    {
        let jobs = lock(&shared.jobs);
        for state in JobState::ALL {
            let n = jobs
                .by_key
                .values()
                .filter(|j| j.info.state == state)
                .count();
            text.push_str(&format!("kiln_jobs{{state=\"{}\"}} {n}\n", state.as_str()));
        }
    }
    for (name, help, value) in [
        (
            "kiln_cache_bytes",
            "Bytes the cache folder's blobs take on disk (compressed).",
            stats.stored_bytes,
        ),
        (
            "kiln_queue_depth",
            "Bakes waiting for a worker.",
            m.queue_depth.load(Ordering::Relaxed),
        ),
    ] {
        text.push_str(&format!(
            "# HELP {name} {help}\n# TYPE {name} gauge\n{name} {value}\n"
        ));
    }
    Ok((
        StatusCode::OK,
        [(
            header::CONTENT_TYPE,
            "text/plain; version=0.0.4; charset=utf-8",
        )],
        text,
    )
        .into_response())
}

fn prometheus_escape(s: &str) -> String {
    s.replace('\\', "\\\\")
        .replace('"', "\\\"")
        .replace('\n', "\\n")
}

async fn list_levels(State(app): State<App>) -> Response {
    let levels = lock(&app.shared.levels)
        .by_id
        .values()
        .map(|l| l.summary())
        .collect();
    json(StatusCode::OK, &LevelList { levels })
}

fn check_id(id: &str) -> HttpResult<()> {
    if level::is_valid_level_id(id) {
        Ok(())
    } else {
        Err(HttpError::new(
            StatusCode::BAD_REQUEST,
            "bad_level_id",
            format!(
                "`{id}` is not a level id (ids use only A-Z a-z 0-9 . _ - ~ !); list them with \
                 GET /v1/levels"
            ),
        ))
    }
}

fn unknown_level(id: &str) -> HttpError {
    HttpError::new(
        StatusCode::NOT_FOUND,
        "not_found",
        format!("no level `{id}` in the project; list them with GET /v1/levels"),
    )
}

async fn get_level(State(app): State<App>, Path(id): Path<String>) -> HttpResult<Response> {
    check_id(&id)?;
    let published = {
        let levels = lock(&app.shared.levels);
        let level = levels.by_id.get(&id).ok_or_else(|| unknown_level(&id))?;
        level.published.clone()
    };
    let published = published.ok_or_else(|| {
        HttpError::new(
            StatusCode::NOT_FOUND,
            "not_published",
            format!("level `{id}` has no published manifest yet; follow GET /v1/events"),
        )
    })?;
    let mut response = json(StatusCode::OK, &*published.manifest);
    let h = response.headers_mut();
    if let Ok(v) = HeaderValue::from_str(&format!("\"{}\"", published.manifest_digest)) {
        h.insert(header::ETAG, v);
    }
    if let Ok(v) = HeaderValue::from_str(&published.manifest_digest.to_hex()) {
        h.insert("x-kiln-manifest-digest", v);
    }
    h.insert(
        "x-kiln-quality",
        HeaderValue::from_static(published.quality.as_str()),
    );
    h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-cache"));
    Ok(response)
}

async fn bake_level(
    State(app): State<App>,
    Path(id): Path<String>,
    body: Body,
) -> HttpResult<Response> {
    check_id(&id)?;
    let bytes = axum::body::to_bytes(body, MAX_BAKE_BODY)
        .await
        .map_err(|_| {
            HttpError::new(
                StatusCode::PAYLOAD_TOO_LARGE,
                "too_large",
                format!("a bake request body is at most {MAX_BAKE_BODY} bytes"),
            )
        })?;
    let request: BakeRequest = if bytes.iter().all(|b| b.is_ascii_whitespace()) {
        BakeRequest::default()
    } else {
        serde_json::from_slice(&bytes).map_err(|e| {
            HttpError::new(
                StatusCode::BAD_REQUEST,
                "bad_request",
                format!(
                    "the body must be {{\"quality\": \"preview\"|\"final\", \"force\": bool}}: {e}"
                ),
            )
        })?
    };
    let abs = {
        let levels = lock(&app.shared.levels);
        levels
            .by_id
            .get(&id)
            .ok_or_else(|| unknown_level(&id))?
            .abs
            .clone()
    };
    // Re-hash now: the bake is of the files as they are.
    scheduler::check_level(&app.shared, abs).await;
    let inputs = {
        let levels = lock(&app.shared.levels);
        levels
            .by_id
            .get(&id)
            .ok_or_else(|| unknown_level(&id))?
            .inputs
    };
    let inputs = inputs.ok_or_else(|| {
        HttpError::new(
            StatusCode::CONFLICT,
            "not_hashable",
            format!("level `{id}` could not be hashed; see its `error` in GET /v1/levels"),
        )
    })?;
    let qualities = match request.quality {
        Some(q) => vec![q],
        None => vec![Quality::Preview, Quality::Final],
    };
    let jobs = scheduler::schedule(&app.shared, &id, inputs, qualities.clone(), request.force);
    Ok(json(
        StatusCode::ACCEPTED,
        &BakeAccepted {
            level: id,
            qualities,
            jobs,
        },
    ))
}

/// `GET /v1/levels/{id}/texel` query.
#[derive(Debug, Deserialize)]
struct TexelQuery {
    lightmap: String,
    x: u32,
    y: u32,
}

async fn texel(
    State(app): State<App>,
    Path(id): Path<String>,
    query: Result<Query<TexelQuery>, axum::extract::rejection::QueryRejection>,
) -> HttpResult<Response> {
    check_id(&id)?;
    let Query(q) = query.map_err(|e| {
        HttpError::new(
            StatusCode::BAD_REQUEST,
            "bad_request",
            format!("texel queries need ?lightmap=ID&x=X&y=Y with unsigned x and y: {e}"),
        )
    })?;
    let (abs, published) = {
        let levels = lock(&app.shared.levels);
        let level = levels.by_id.get(&id).ok_or_else(|| unknown_level(&id))?;
        (level.abs.clone(), level.published.clone())
    };
    let published = published.ok_or_else(|| {
        HttpError::new(
            StatusCode::NOT_FOUND,
            "not_published",
            format!("level `{id}` has no published manifest yet"),
        )
    })?;
    let shared = app.shared.clone();
    let answer = tokio::task::spawn_blocking(move || {
        shared.baker.texel(
            &abs,
            &published.manifest,
            &shared.store,
            &q.lightmap,
            q.x,
            q.y,
        )
    })
    .await
    .map_err(|e| HttpError::internal(e.to_string()))?;
    match answer {
        Ok(value) => Ok(json(StatusCode::OK, &value)),
        Err(e) => Err(match e.kind() {
            BakeErrorKind::NotFound => {
                HttpError::new(StatusCode::NOT_FOUND, "not_found", e.to_string())
            }
            BakeErrorKind::InvalidLevel => HttpError::new(
                StatusCode::UNPROCESSABLE_ENTITY,
                "invalid_level",
                e.to_string(),
            ),
            _ => HttpError::internal(e.to_string()),
        }),
    }
}

fn parse_digest(text: &str) -> HttpResult<Digest> {
    text.parse().map_err(|_| {
        HttpError::new(
            StatusCode::BAD_REQUEST,
            "bad_digest",
            format!("`{text}` is not a BLAKE3 digest: use 64 lowercase hex digits"),
        )
    })
}

fn cas_error(e: cas::Error) -> HttpError {
    match e.kind() {
        CasErrorKind::NotFound => HttpError::new(StatusCode::NOT_FOUND, "not_found", e.to_string()),
        CasErrorKind::InvalidRange => HttpError::new(
            StatusCode::RANGE_NOT_SATISFIABLE,
            "bad_range",
            e.to_string(),
        ),
        CasErrorKind::DigestMismatch => HttpError::new(
            StatusCode::UNPROCESSABLE_ENTITY,
            "digest_mismatch",
            e.to_string(),
        ),
        CasErrorKind::Corrupt => HttpError::new(
            StatusCode::NOT_FOUND,
            "corrupt",
            format!("{e} (the blob was quarantined; put it again)"),
        ),
        _ => HttpError::internal(e.to_string()),
    }
}

/// A parsed `Range` header against a blob of `len` bytes.
#[derive(Debug, PartialEq, Eq)]
pub(crate) enum RangeSpec {
    /// No range, several ranges, or one that does not parse: the whole blob.
    Full,
    /// Bytes `start..=end`.
    Single(u64, u64),
    /// A well-formed single range that selects nothing.
    Unsatisfiable,
}

/// Parses `bytes=a-b`, `bytes=a-` and `bytes=-n` (see the module docs).
pub(crate) fn parse_range(value: &str, len: u64) -> RangeSpec {
    let Some(spec) = value.trim().strip_prefix("bytes=") else {
        return RangeSpec::Full;
    };
    if spec.contains(',') {
        return RangeSpec::Full;
    }
    let Some((a, b)) = spec.trim().split_once('-') else {
        return RangeSpec::Full;
    };
    let (a, b) = (a.trim(), b.trim());
    let num = |s: &str| -> Option<u64> {
        (!s.is_empty() && s.bytes().all(|c| c.is_ascii_digit()))
            .then(|| s.parse().ok())
            .flatten()
    };
    match (a.is_empty(), b.is_empty()) {
        (true, true) => RangeSpec::Full,
        (true, false) => match num(b) {
            None => RangeSpec::Full,
            Some(0) => RangeSpec::Unsatisfiable,
            Some(_) if len == 0 => RangeSpec::Unsatisfiable,
            Some(n) => RangeSpec::Single(len - n.min(len), len - 1),
        },
        (false, _) => {
            let Some(start) = num(a) else {
                return RangeSpec::Full;
            };
            let end = if b.is_empty() {
                u64::MAX
            } else {
                match num(b) {
                    Some(end) if end >= start => end,
                    _ => return RangeSpec::Full,
                }
            };
            if start >= len {
                RangeSpec::Unsatisfiable
            } else {
                RangeSpec::Single(start, end.min(len - 1))
            }
        }
    }
}

fn accepts_zstd(headers: &HeaderMap) -> bool {
    headers
        .get_all(header::ACCEPT_ENCODING)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(','))
        .any(|item| {
            let mut parts = item.split(';');
            let name = parts.next().unwrap_or("").trim();
            let q_zero = parts.any(|p| {
                p.trim()
                    .strip_prefix("q=")
                    .and_then(|q| q.trim().parse::<f32>().ok())
                    .is_some_and(|q| q <= 0.0)
            });
            name.eq_ignore_ascii_case("zstd") && !q_zero
        })
}

fn etag_matches(headers: &HeaderMap, etag: &str) -> bool {
    headers
        .get_all(header::IF_NONE_MATCH)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(','))
        .map(|t| t.trim())
        .any(|t| t == "*" || t == etag || t.strip_prefix("W/") == Some(etag))
}

fn blob_headers(
    builder: axum::http::response::Builder,
    etag: &str,
) -> axum::http::response::Builder {
    builder
        .header(header::ETAG, etag)
        .header(header::CACHE_CONTROL, IMMUTABLE)
        .header(header::ACCEPT_RANGES, "bytes")
        .header(header::VARY, "Accept-Encoding")
}

fn build(builder: axum::http::response::Builder, body: Body) -> HttpResult<Response> {
    builder
        .body(body)
        .map_err(|e| HttpError::internal(format!("building the response: {e}")))
}

async fn blob_len(app: &App, digest: Digest) -> HttpResult<u64> {
    let store = app.shared.store.clone();
    tokio::task::spawn_blocking(move || store.len_of(&digest))
        .await
        .map_err(|e| HttpError::internal(e.to_string()))?
        .map_err(cas_error)
}

async fn head_blob(
    State(app): State<App>,
    Path(digest): Path<String>,
    headers: HeaderMap,
) -> HttpResult<Response> {
    let digest = parse_digest(&digest)?;
    let len = blob_len(&app, digest).await?;
    let etag = format!("\"{digest}\"");
    if etag_matches(&headers, &etag) {
        return build(
            blob_headers(Response::builder().status(StatusCode::NOT_MODIFIED), &etag),
            Body::empty(),
        );
    }
    build(
        blob_headers(Response::builder().status(StatusCode::OK), &etag)
            .header(header::CONTENT_TYPE, "application/octet-stream")
            .header(header::CONTENT_LENGTH, len),
        Body::empty(),
    )
}

async fn get_blob(
    State(app): State<App>,
    Path(digest): Path<String>,
    headers: HeaderMap,
) -> HttpResult<Response> {
    let digest = parse_digest(&digest)?;
    let len = blob_len(&app, digest).await?;
    let etag = format!("\"{digest}\"");
    if etag_matches(&headers, &etag) {
        return build(
            blob_headers(Response::builder().status(StatusCode::NOT_MODIFIED), &etag),
            Body::empty(),
        );
    }
    let range = headers
        .get(header::RANGE)
        .and_then(|v| v.to_str().ok())
        .map_or(RangeSpec::Full, |v| parse_range(v, len));
    let store = app.shared.store.clone();
    match range {
        RangeSpec::Unsatisfiable => Err(HttpError::new(
            StatusCode::RANGE_NOT_SATISFIABLE,
            "bad_range",
            format!("the range selects no byte of a {len}-byte blob"),
        )
        .with_header(header::CONTENT_RANGE, format!("bytes */{len}"))),
        RangeSpec::Single(start, end) => {
            let n = end - start + 1;
            let bytes = tokio::task::spawn_blocking(move || store.get_range(&digest, start, n))
                .await
                .map_err(|e| HttpError::internal(e.to_string()))?
                .map_err(cas_error)?;
            build(
                blob_headers(
                    Response::builder().status(StatusCode::PARTIAL_CONTENT),
                    &etag,
                )
                .header(header::CONTENT_TYPE, "application/octet-stream")
                .header(header::CONTENT_RANGE, format!("bytes {start}-{end}/{len}"))
                .header(header::CONTENT_LENGTH, n),
                Body::from(bytes),
            )
        }
        RangeSpec::Full if accepts_zstd(&headers) => {
            let path = store.blob_path(&digest);
            let file = tokio::fs::File::open(&path).await.map_err(|_| {
                HttpError::new(
                    StatusCode::NOT_FOUND,
                    "not_found",
                    format!("blob {digest} is gone"),
                )
            })?;
            let size = file
                .metadata()
                .await
                .map_err(|e| HttpError::internal(e.to_string()))?
                .len();
            build(
                blob_headers(Response::builder().status(StatusCode::OK), &etag)
                    .header(header::CONTENT_TYPE, "application/octet-stream")
                    .header(header::CONTENT_ENCODING, "zstd")
                    .header(header::CONTENT_LENGTH, size),
                Body::from_stream(file_stream(file)),
            )
        }
        RangeSpec::Full => {
            let reader = tokio::task::spawn_blocking(move || store.reader(&digest))
                .await
                .map_err(|e| HttpError::internal(e.to_string()))?
                .map_err(cas_error)?;
            build(
                blob_headers(Response::builder().status(StatusCode::OK), &etag)
                    .header(header::CONTENT_TYPE, "application/octet-stream")
                    .header(header::CONTENT_LENGTH, len),
                Body::from_stream(blob_stream(reader)),
            )
        }
    }
}

/// Streams a file in 64 KiB chunks.
fn file_stream(file: tokio::fs::File) -> impl Stream<Item = std::io::Result<Bytes>> + Send {
    futures_util::stream::unfold(Some(file), |file| async move {
        let mut file = file?;
        let mut buf = vec![0u8; 64 * 1024];
        match file.read(&mut buf).await {
            Ok(0) => None,
            Ok(n) => {
                buf.truncate(n);
                Some((Ok(Bytes::from(buf)), Some(file)))
            }
            Err(e) => Some((Err(e), None)),
        }
    })
}

/// Streams a verifying blob reader from a blocking thread through a small channel.
fn blob_stream(mut reader: cas::BlobReader) -> impl Stream<Item = std::io::Result<Bytes>> + Send {
    let (tx, rx) = tokio::sync::mpsc::channel::<std::io::Result<Bytes>>(4);
    tokio::task::spawn_blocking(move || {
        use std::io::Read;
        loop {
            let mut buf = vec![0u8; 256 * 1024];
            match reader.read(&mut buf) {
                Ok(0) => return,
                Ok(n) => {
                    buf.truncate(n);
                    if tx.blocking_send(Ok(Bytes::from(buf))).is_err() {
                        return;
                    }
                }
                Err(e) => {
                    warn!(digest = %reader.digest(), error = %e, "blob failed verification while streaming");
                    let _ = tx.blocking_send(Err(e));
                    return;
                }
            }
        }
    });
    futures_util::stream::unfold(rx, |mut rx| async move {
        rx.recv().await.map(|item| (item, rx))
    })
}

async fn put_blob(
    State(app): State<App>,
    Path(digest): Path<String>,
    headers: HeaderMap,
    body: Body,
) -> HttpResult<Response> {
    let digest = parse_digest(&digest)?;
    let limit = app.shared.max_upload_bytes;
    let too_large = || {
        HttpError::new(
            StatusCode::PAYLOAD_TOO_LARGE,
            "too_large",
            format!("blob uploads are limited to {limit} bytes (set by the daemon's config)"),
        )
    };
    let declared = headers
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<u64>().ok());
    if declared.is_some_and(|n| n > limit) {
        return Err(too_large());
    }
    // Spool to an anonymous temp file in the cache folder: bounded memory for any size.
    let root = app.shared.store.root().to_path_buf();
    let spool = tokio::task::spawn_blocking(move || tempfile::tempfile_in(root))
        .await
        .map_err(|e| HttpError::internal(e.to_string()))?
        .map_err(|e| HttpError::internal(format!("cannot spool the upload: {e}")))?;
    let mut spool = tokio::fs::File::from_std(spool);
    let mut stream = body.into_data_stream();
    let mut received: u64 = 0;
    while let Some(chunk) = stream.next().await {
        let chunk = chunk.map_err(|e| {
            HttpError::new(
                StatusCode::BAD_REQUEST,
                "bad_body",
                format!("reading the upload: {e}"),
            )
        })?;
        received += chunk.len() as u64;
        if received > limit {
            return Err(too_large());
        }
        tokio::io::AsyncWriteExt::write_all(&mut spool, &chunk)
            .await
            .map_err(|e| HttpError::internal(format!("spooling the upload: {e}")))?;
    }
    tokio::io::AsyncWriteExt::flush(&mut spool)
        .await
        .map_err(|e| HttpError::internal(format!("spooling the upload: {e}")))?;
    let mut spool = spool.into_std().await;
    let store = app.shared.store.clone();
    let existed = store.contains(&digest);
    tokio::task::spawn_blocking(move || {
        use std::io::Seek;
        spool
            .seek(std::io::SeekFrom::Start(0))
            .map_err(|e| HttpError::internal(e.to_string()))?;
        store
            .put_reader_expecting(spool, &digest)
            .map_err(cas_error)
    })
    .await
    .map_err(|e| HttpError::internal(e.to_string()))??;
    let status = if existed {
        StatusCode::OK
    } else {
        StatusCode::CREATED
    };
    Ok(json(
        status,
        &BlobStored {
            digest: digest.to_hex(),
            bytes: received,
        },
    ))
}

async fn list_jobs(State(app): State<App>) -> Response {
    let jobs = lock(&app.shared.jobs)
        .by_key
        .values()
        .map(|j| j.info.clone())
        .collect();
    json(StatusCode::OK, &JobList { jobs })
}

async fn cancel_job(State(app): State<App>, Path(key): Path<String>) -> HttpResult<Response> {
    let info = {
        let jobs = lock(&app.shared.jobs);
        let job = jobs.by_key.get(&key).ok_or_else(|| {
            HttpError::new(
                StatusCode::NOT_FOUND,
                "not_found",
                format!("no job `{key}`; list them with GET /v1/jobs"),
            )
        })?;
        if is_final(job.info.state) {
            return Err(HttpError::new(
                StatusCode::CONFLICT,
                "already_done",
                format!("job `{key}` is already {}", job.info.state.as_str()),
            ));
        }
        // Cancelling a job cancels the bake it belongs to (one flag per level generation).
        job.cancel.store(true, Ordering::Release);
        job.info.clone()
    };
    Ok(json(StatusCode::ACCEPTED, &info))
}

fn event_name(event: &Event) -> &'static str {
    match event {
        Event::JobStarted { .. } => "job_started",
        Event::JobProgress { .. } => "job_progress",
        Event::JobFinished { .. } => "job_finished",
        Event::JobFailed { .. } => "job_failed",
        Event::JobCancelled { .. } => "job_cancelled",
        Event::LevelPublished { .. } => "level_published",
        Event::Lagged { .. } => "lagged",
    }
}

fn sse_event(id: Option<u64>, event: &Event) -> SseEvent {
    let e = SseEvent::default().event(event_name(event));
    let e = match id {
        Some(id) => e.id(id.to_string()),
        None => e,
    };
    e.json_data(event)
        .unwrap_or_else(|_| SseEvent::default().comment("unencodable event"))
}

async fn events(
    State(app): State<App>,
    headers: HeaderMap,
) -> Sse<impl Stream<Item = Result<SseEvent, Infallible>>> {
    let last = headers
        .get("last-event-id")
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.trim().parse::<u64>().ok());
    let sub = app.shared.events.subscribe(last);
    let mut head = Vec::new();
    if let Some(oldest) = sub.lagged {
        head.push(sse_event(
            None,
            &Event::Lagged {
                oldest_retained: oldest,
            },
        ));
    }
    let mut last_sent = last.unwrap_or(0);
    for (id, event) in &sub.backlog {
        head.push(sse_event(Some(*id), event));
        last_sent = *id;
    }
    let live = futures_util::stream::unfold(
        (sub.rx, app.shutdown.clone(), last_sent),
        |(mut rx, mut shutdown, mut last_sent)| async move {
            loop {
                if *shutdown.borrow() {
                    return None;
                }
                tokio::select! {
                    _ = shutdown.changed() => return None,
                    item = rx.recv() => match item {
                        Ok((id, event)) => {
                            if id <= last_sent {
                                continue;
                            }
                            last_sent = id;
                            return Some((sse_event(Some(id), &event), (rx, shutdown, last_sent)));
                        }
                        Err(tokio::sync::broadcast::error::RecvError::Lagged(_)) => {
                            let e = sse_event(None, &Event::Lagged { oldest_retained: last_sent + 1 });
                            return Some((e, (rx, shutdown, last_sent)));
                        }
                        Err(tokio::sync::broadcast::error::RecvError::Closed) => return None,
                    },
                }
            }
        },
    );
    let stream = futures_util::stream::iter(head)
        .chain(live)
        .map(Ok::<_, Infallible>);
    Sse::new(stream).keep_alive(KeepAlive::default())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_follow_rfc_9110() {
        // A 100-byte blob: bytes 0..=99.
        assert_eq!(parse_range("bytes=0-9", 100), RangeSpec::Single(0, 9));
        assert_eq!(parse_range("bytes=90-", 100), RangeSpec::Single(90, 99));
        assert_eq!(parse_range("bytes=90-1000", 100), RangeSpec::Single(90, 99));
        // The last 10 bytes; a suffix longer than the blob is the whole blob.
        assert_eq!(parse_range("bytes=-10", 100), RangeSpec::Single(90, 99));
        assert_eq!(parse_range("bytes=-1000", 100), RangeSpec::Single(0, 99));
        assert_eq!(parse_range("bytes=100-", 100), RangeSpec::Unsatisfiable);
        assert_eq!(parse_range("bytes=-0", 100), RangeSpec::Unsatisfiable);
        assert_eq!(parse_range("bytes=0-1,5-6", 100), RangeSpec::Full);
        assert_eq!(parse_range("bytes=5-1", 100), RangeSpec::Full);
        assert_eq!(parse_range("items=0-1", 100), RangeSpec::Full);
        assert_eq!(parse_range("bytes=0-0", 0), RangeSpec::Unsatisfiable);
    }

    proptest::proptest! {
        /// Any satisfiable single range selects bytes inside the blob, starting where asked,
        /// and never more than asked for.
        #[test]
        fn single_ranges_stay_inside_the_blob(len in 1u64..10_000, a in 0u64..12_000, extra in 0u64..12_000) {
            let b = a + extra;
            match parse_range(&format!("bytes={a}-{b}"), len) {
                RangeSpec::Single(s, e) => {
                    proptest::prop_assert!(a < len);
                    proptest::prop_assert_eq!(s, a);
                    proptest::prop_assert_eq!(e, b.min(len - 1));
                }
                RangeSpec::Unsatisfiable => proptest::prop_assert!(a >= len),
                RangeSpec::Full => proptest::prop_assert!(false, "a well-formed range was ignored"),
            }
        }
    }

    #[test]
    fn zstd_negotiation_honours_q_zero() {
        let mut h = HeaderMap::new();
        h.insert(
            header::ACCEPT_ENCODING,
            HeaderValue::from_static("gzip, zstd;q=0.5"),
        );
        assert!(accepts_zstd(&h));
        h.insert(
            header::ACCEPT_ENCODING,
            HeaderValue::from_static("gzip, zstd;q=0"),
        );
        assert!(!accepts_zstd(&h));
        h.insert(header::ACCEPT_ENCODING, HeaderValue::from_static("gzip"));
        assert!(!accepts_zstd(&h));
    }
}
