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
//! With a token configured, `POST`, `PUT` and `DELETE` need `Authorization: Bearer <token>`
//! (the scheme in any case, RFC 9110 section 11.1), compared in constant time; a missing or
//! wrong token gives `401` with `WWW-Authenticate: Bearer`. Reads are open (the daemon listens
//! on loopback by default).
//!
//! # Web pages (the browser threat model)
//!
//! A page the user visits can make the browser send requests to `127.0.0.1:7777`. Two guards,
//! checked before anything else, each failing with `403` and an `ApiError`:
//!
//! - **Host** (every request; against DNS rebinding, where a page's own domain is re-pointed at
//!   127.0.0.1 so the browser treats the daemon as same-origin and lets the page read it):
//!   `Host` (or an absolute request target's authority) must be `localhost`, `127.0.0.1` or
//!   `[::1]` with the bound port, the bound address itself (any IP literal when bound to
//!   `0.0.0.0`/`::`; a rebinding page always names a domain), or a name of
//!   `Config::allowed_hosts` (`kiln serve --allow-host NAME`). A missing `Host` (HTTP/1.0
//!   clients; browsers always send one) passes. Code `host_not_allowed`.
//! - **Cross-site state changes** (only without a token: with one, a page cannot add the
//!   `Authorization` header without a CORS preflight, which the daemon never approves):
//!   `POST`, `PUT` and `DELETE` are refused when `Origin` is present and does not name an
//!   allowed host (`Origin: null` included), when `Content-Type` is one an HTML form can send
//!   (`text/plain`, `multipart/form-data`, `application/x-www-form-urlencoded`), and for
//!   `POST .../bake` unless `Content-Type` is `application/json`, even with an empty body:
//!   JSON is not a CORS-safelisted type, so a page cannot send it cross-site at all, which holds
//!   even where a browser omits `Origin`. Code `cross_site`. (`PUT` and `DELETE` always need a
//!   preflight from a page, so for them the checks are defence in depth.)
//!
//! # Resource limits
//!
//! - Connections, header read and idle keep-alive timeouts: module `listener`.
//! - Request bodies: `Config::body_read_timeout` between chunks, then `408` (`timeout`).
//! - Expensive routes (`GET .../texel`, which re-imports the level and decodes its layers,
//!   `GET /v1/pixels/{blake3}`, which decodes one, and `POST .../bake`, which re-hashes its
//!   inputs) run at most `Config::expensive_concurrency`
//!   at once; up to `Config::expensive_queue` more wait in arrival order, and one past that is
//!   answered at once with `503` (`busy`) and `Retry-After: 1`. Rejecting beyond a short queue
//!   keeps memory bounded (a waiting request holds nothing) while a burst from one dashboard is
//!   still served rather than bounced.
//!
//! # Error messages
//!
//! Ids, keys and paths taken from the request are echoed shortened to 64 characters (then
//! `…`), and a whole message to 1024 bytes, so a client cannot make the daemon amplify input.
//! A full disk (`ENOSPC`, or a quota) while storing an upload is `507` (`insufficient_storage`).
//! An internal error (`500`, `internal`) is logged with its cause at `error` level, inside the
//! request's span (method, route template, request number), and the client gets only
//! `internal error (request N; the daemon's log has the cause)`: causes name files and paths of
//! the daemon's machine, which are not the client's business.
//!
//! # Request spans
//!
//! Every request runs in a `request` span with its method, its route template (`/v1/levels/{id}`,
//! not the id: the span's cardinality stays that of the routes) and a number counted from the
//! daemon's start; its status and time are logged at `debug` when it ends.

use std::convert::Infallible;
use std::net::{IpAddr, SocketAddr};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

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
    ApiError, BakeAccepted, BakeRequest, BlobStored, Event, GradeList, Health, JobList, JobState,
    LevelList, Quality,
};
use serde::Deserialize;
use tokio::io::AsyncReadExt;
use tokio::sync::{OwnedSemaphorePermit, Semaphore, watch};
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
    edge: Arc<Edge>,
}

impl App {
    /// The router's state for a daemon bound to `bound`.
    pub fn new(
        shared: Arc<Shared>,
        shutdown: watch::Receiver<bool>,
        bound: SocketAddr,
        config: &crate::Config,
    ) -> Self {
        Self {
            shared,
            shutdown,
            edge: Arc::new(Edge {
                hosts: HostPolicy::new(bound, &config.allowed_hosts),
                body_read_timeout: config.body_read_timeout,
                expensive: Arc::new(Semaphore::new(
                    config
                        .expensive_concurrency
                        .clamp(1, Semaphore::MAX_PERMITS),
                )),
                expensive_waiting: Arc::new(AtomicUsize::new(0)),
                expensive_queue: config.expensive_queue,
            }),
        }
    }

    /// A slot for an expensive request: at once, after waiting in the bounded queue, or `503`.
    async fn expensive_slot(&self) -> HttpResult<OwnedSemaphorePermit> {
        let edge = &self.edge;
        if let Ok(permit) = edge.expensive.clone().try_acquire_owned() {
            return Ok(permit);
        }
        let busy = || {
            HttpError::new(
                StatusCode::SERVICE_UNAVAILABLE,
                "busy",
                "too many texel queries and bakes in flight; retry in a second",
            )
            .with_header(header::RETRY_AFTER, "1".into())
        };
        /// One place in the queue, given back however the wait ends (a client that hangs up
        /// drops the future).
        struct Waiting(Arc<AtomicUsize>);
        impl Drop for Waiting {
            fn drop(&mut self) {
                self.0.fetch_sub(1, Ordering::AcqRel);
            }
        }
        if edge.expensive_waiting.fetch_add(1, Ordering::AcqRel) >= edge.expensive_queue {
            edge.expensive_waiting.fetch_sub(1, Ordering::AcqRel);
            return Err(busy());
        }
        let _waiting = Waiting(edge.expensive_waiting.clone());
        edge.expensive
            .clone()
            .acquire_owned()
            .await
            .map_err(|_| busy())
    }
}

/// The HTTP edge's settings and limits (see the module docs).
struct Edge {
    hosts: HostPolicy,
    body_read_timeout: Duration,
    /// Permits of the expensive routes.
    expensive: Arc<Semaphore>,
    /// Requests waiting for one of those permits.
    expensive_waiting: Arc<AtomicUsize>,
    expensive_queue: usize,
}

/// Longest echo of a request's id, key or path in an error message, in characters.
const MAX_ECHO: usize = 64;

/// Longest error message, in bytes.
const MAX_MESSAGE: usize = 1024;

/// `text` shortened to [`MAX_ECHO`] characters, with `…` where it was cut.
fn shown(text: &str) -> String {
    match text.char_indices().nth(MAX_ECHO) {
        Some((cut, _)) => format!("{}…", &text[..cut]),
        None => text.to_string(),
    }
}

/// Which `Host` (and `Origin`) values the daemon answers (see the module docs).
#[derive(Debug, Clone)]
pub(crate) struct HostPolicy {
    bound: SocketAddr,
    any: bool,
    /// Configured names, lowercase, with their port if one was given.
    names: Vec<(String, Option<u16>)>,
}

impl HostPolicy {
    pub(crate) fn new(bound: SocketAddr, allowed: &[String]) -> Self {
        let any = allowed.iter().any(|a| a.trim() == "*");
        let names = allowed
            .iter()
            .filter(|a| a.trim() != "*")
            .filter_map(|a| split_authority(a.trim()))
            .collect();
        Self { bound, any, names }
    }

    /// Whether `host` (lowercase, IPv6 in brackets) on `port` is this daemon.
    fn allows(&self, host: &str, port: u16) -> bool {
        if self.any {
            return true;
        }
        if self
            .names
            .iter()
            .any(|(name, p)| name == host && p.is_none_or(|p| p == port))
        {
            return true;
        }
        if port != self.bound.port() {
            return false;
        }
        if matches!(host, "localhost" | "127.0.0.1" | "[::1]") {
            return true;
        }
        let literal = host
            .strip_prefix('[')
            .and_then(|h| h.strip_suffix(']'))
            .unwrap_or(host)
            .parse::<IpAddr>();
        match literal {
            // A bracketed name must be IPv6 and a bare one IPv4, as a URL writes them.
            Ok(ip) if ip.is_ipv6() == host.starts_with('[') => {
                self.bound.ip().is_unspecified() || ip == self.bound.ip()
            }
            _ => false,
        }
    }

    /// Checks a `Host` value (`name`, `name:port`, `[v6]:port`; no port means 80).
    pub(crate) fn allows_host(&self, value: &str) -> bool {
        split_authority(value).is_some_and(|(host, port)| self.allows(&host, port.unwrap_or(80)))
    }

    /// Checks an `Origin` value (`http://name:port`; `null` and other schemes fail).
    pub(crate) fn allows_origin(&self, value: &str) -> bool {
        let value = value.trim();
        let (rest, default_port) = if let Some(rest) = value.strip_prefix("http://") {
            (rest, 80)
        } else if let Some(rest) = value.strip_prefix("https://") {
            (rest, 443)
        } else {
            return false;
        };
        split_authority(rest)
            .is_some_and(|(host, port)| self.allows(&host, port.unwrap_or(default_port)))
    }
}

/// Splits `host[:port]` (IPv6 as `[addr]`), lowercasing the host. `None` if it does not parse
/// (empty, a path or user info in it, a bad port).
fn split_authority(value: &str) -> Option<(String, Option<u16>)> {
    let value = value.trim();
    if value.is_empty() || value.contains(['/', '@', '?', '#', ' ']) {
        return None;
    }
    let (host, port) = if value.starts_with('[') {
        let end = value.find(']')?;
        match &value[end + 1..] {
            "" => (&value[..=end], None),
            rest => (&value[..=end], Some(rest.strip_prefix(':')?)),
        }
    } else {
        match value.split_once(':') {
            Some((h, p)) => (h, Some(p)),
            None => (value, None),
        }
    };
    if host.is_empty() || host == "[]" {
        return None;
    }
    let port = match port {
        Some(p) => Some(p.parse::<u16>().ok()?),
        None => None,
    };
    Some((host.to_ascii_lowercase(), port))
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
        let mut message = message.into();
        if message.len() > MAX_MESSAGE {
            let mut cut = MAX_MESSAGE;
            while !message.is_char_boundary(cut) {
                cut -= 1;
            }
            message.truncate(cut);
            message.push('…');
        }
        Self {
            status,
            code,
            message,
            headers: Vec::new(),
        }
    }

    /// A file system failure while handling the request: `507` when the disk (or a quota) is
    /// full, otherwise an internal error.
    fn storage(context: &str, e: &(dyn std::error::Error + 'static)) -> Self {
        if is_storage_full(e) {
            Self::new(
                StatusCode::INSUFFICIENT_STORAGE,
                "insufficient_storage",
                format!("{context}: the daemon's disk is full; free space and retry"),
            )
        } else {
            Self::internal(format!("{context}: {e}"))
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
        let message = if self.status == StatusCode::INTERNAL_SERVER_ERROR {
            tracing::error!(code = self.code, "internal error: {}", self.message);
            let n = REQUEST.try_with(|n| *n).ok();
            match n {
                Some(n) => {
                    format!("internal error (request {n}; the daemon's log has the cause)")
                }
                None => "internal error (the daemon's log has the cause)".to_owned(),
            }
        } else {
            self.message
        };
        let body = serde_json::to_vec(&ApiError::new(self.code, message)).unwrap_or_default();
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

/// Whether `e`, or an error it was caused by, is an `io::Error` saying the disk or a quota is
/// full (`ENOSPC` 28, `EDQUOT` 122 on Linux, whatever kind the standard library gave them).
pub(crate) fn is_storage_full(e: &(dyn std::error::Error + 'static)) -> bool {
    let mut next = Some(e);
    while let Some(e) = next {
        if let Some(io) = e.downcast_ref::<std::io::Error>() {
            let full = matches!(
                io.kind(),
                std::io::ErrorKind::StorageFull | std::io::ErrorKind::QuotaExceeded
            ) || matches!(io.raw_os_error(), Some(28 | 122));
            if full {
                return true;
            }
        }
        next = e.source();
    }
    false
}

/// Whether a request body error is the body idle timeout.
fn is_body_timeout(e: &axum::Error) -> bool {
    let mut next: Option<&(dyn std::error::Error + 'static)> = Some(e);
    while let Some(e) = next {
        if e.is::<tower_http::timeout::TimeoutError>() {
            return true;
        }
        next = e.source();
    }
    false
}

fn json<T: serde::Serialize>(status: StatusCode, value: &T) -> Response {
    match serde_json::to_vec(value) {
        Ok(body) => (status, [(header::CONTENT_TYPE, "application/json")], body).into_response(),
        Err(e) => HttpError::internal(format!("encoding the answer: {e}")).into_response(),
    }
}

/// The router with every route of `proto/openapi.yaml`.
pub(crate) fn router(app: App) -> Router {
    let body_timeout = app.edge.body_read_timeout;
    // State-change checks wrap only the routes' own methods (`route_layer`), so that a method
    // a route does not have is `405`, not `401` or `403`; the Host check wraps everything.
    let changes = || middleware::from_fn_with_state(app.clone(), state_change_guard);
    Router::new()
        .route("/healthz", get(healthz))
        .route("/metrics", get(metrics))
        .route("/v1/levels", get(list_levels))
        .route("/v1/levels/{id}", get(get_level))
        .route(
            "/v1/levels/{id}/bake",
            post(bake_level).route_layer(changes()),
        )
        .route("/v1/levels/{id}/texel", get(texel))
        .route("/v1/pixels/{digest}", get(pixels))
        .route("/", get(crate::dashboard::index))
        .route("/ui/{file}", get(crate::dashboard::asset))
        .route("/v1/grades", get(list_grades))
        .route("/v1/grades/{id}", get(get_grade))
        .route(
            "/v1/cas/{digest}",
            get(get_blob)
                .head(head_blob)
                .put(put_blob)
                .route_layer(changes()),
        )
        .route("/v1/jobs", get(list_jobs))
        .route("/v1/jobs/{key}", delete(cancel_job).route_layer(changes()))
        .route("/v1/events", get(events))
        .fallback(not_found)
        .layer(middleware::from_fn_with_state(app.clone(), host_guard))
        .layer(middleware::from_fn(request_span))
        .layer(tower_http::timeout::RequestBodyTimeoutLayer::new(
            body_timeout,
        ))
        .with_state(app)
}

tokio::task_local! {
    /// The number of the request being handled (see "Request spans" in the module doc).
    static REQUEST: u64;
}

/// Runs each request in its `request` span (module doc), numbered from the daemon's start.
async fn request_span(request: Request, next: Next) -> Response {
    static COUNT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = COUNT.fetch_add(1, Ordering::Relaxed) + 1;
    let route = request
        .extensions()
        .get::<axum::extract::MatchedPath>()
        .map_or("(no route)", |p| p.as_str())
        .to_owned();
    let span = tracing::info_span!("request", method = %request.method(), route, n);
    let start = std::time::Instant::now();
    let response =
        tracing::Instrument::instrument(REQUEST.scope(n, next.run(request)), span.clone()).await;
    span.in_scope(|| {
        tracing::debug!(
            status = response.status().as_u16(),
            ms = start.elapsed().as_secs_f64() * 1e3,
            "request done"
        )
    });
    response
}

async fn not_found(method: Method, uri: axum::http::Uri) -> HttpError {
    HttpError::new(
        StatusCode::NOT_FOUND,
        "not_found",
        format!(
            "no route {method} {}; see proto/openapi.yaml",
            shown(uri.path())
        ),
    )
}

/// The `404` of a path no route serves.
pub(crate) fn not_found_named(path: &str) -> HttpError {
    HttpError::new(
        StatusCode::NOT_FOUND,
        "not_found",
        format!("no route GET {}; see proto/openapi.yaml", shown(path)),
    )
}

/// The `Host` check every request passes first (see the module docs).
async fn host_guard(State(app): State<App>, request: Request, next: Next) -> Response {
    match check_host(&app, &request) {
        Ok(()) => next.run(request).await,
        Err(e) => e.into_response(),
    }
}

/// For `POST`, `PUT` and `DELETE` of a route that has them: the bearer token, or without one
/// the cross-site rules (see the module docs).
async fn state_change_guard(State(app): State<App>, request: Request, next: Next) -> Response {
    let changes_state = matches!(
        *request.method(),
        Method::POST | Method::PUT | Method::DELETE | Method::PATCH
    );
    let checked = match (changes_state, app.shared.token.as_deref()) {
        (false, _) => Ok(()),
        (true, Some(token)) => check_bearer(request.headers(), token),
        (true, None) => check_same_site(&request, &app.edge.hosts),
    };
    match checked {
        Ok(()) => next.run(request).await,
        Err(e) => e.into_response(),
    }
}

fn check_host(app: &App, request: &Request) -> HttpResult<()> {
    let headers = request.headers();
    let policy = &app.edge.hosts;
    let host = match request.uri().authority() {
        Some(authority) => Some(authority.as_str()),
        None => headers
            .get(header::HOST)
            .map(|v| v.to_str().unwrap_or("\u{fffd}")),
    };
    if let Some(host) = host
        && !policy.allows_host(host)
    {
        return Err(HttpError::new(
            StatusCode::FORBIDDEN,
            "host_not_allowed",
            format!(
                "Host `{}` is not this daemon's address; pass `kiln serve --allow-host NAME` \
                 to serve it under another name",
                shown(host)
            ),
        ));
    }
    Ok(())
}

fn check_bearer(headers: &HeaderMap, token: &str) -> HttpResult<()> {
    // RFC 9110 section 11.1: the scheme is case-insensitive; one or more spaces follow it.
    let given = headers
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| {
            let (scheme, rest) = v.trim_start().split_once(' ')?;
            scheme.eq_ignore_ascii_case("bearer").then_some(rest)
        })
        .map(str::trim);
    let ok =
        given.is_some_and(|g| constant_time_eq::constant_time_eq(g.as_bytes(), token.as_bytes()));
    if ok {
        return Ok(());
    }
    let message = if given.is_none() {
        "this request changes state and needs `Authorization: Bearer <token>` (the token given \
         to `kiln serve --token-file`)"
    } else {
        "the bearer token does not match the daemon's token"
    };
    Err(
        HttpError::new(StatusCode::UNAUTHORIZED, "unauthorized", message)
            .with_header(header::WWW_AUTHENTICATE, "Bearer".into()),
    )
}

/// Without a token: a state change must be one a web page on another site cannot send.
fn check_same_site(request: &Request, policy: &HostPolicy) -> HttpResult<()> {
    let headers = request.headers();
    let refuse = |why: String| {
        Err(HttpError::new(
            StatusCode::FORBIDDEN,
            "cross_site",
            format!(
                "{why}; without a token the daemon refuses state changes a web page could send \
                 (see proto/openapi.yaml)"
            ),
        ))
    };
    if let Some(origin) = headers.get(header::ORIGIN) {
        let origin = origin.to_str().unwrap_or("\u{fffd}");
        if !policy.allows_origin(origin) {
            return refuse(format!("Origin `{}` is not this daemon", shown(origin)));
        }
    }
    let content_type = headers.get(header::CONTENT_TYPE).map(|v| {
        v.to_str()
            .unwrap_or("")
            .split(';')
            .next()
            .unwrap_or("")
            .trim()
            .to_ascii_lowercase()
    });
    if let Some(ct) = content_type.as_deref()
        && matches!(
            ct,
            "text/plain" | "multipart/form-data" | "application/x-www-form-urlencoded"
        )
    {
        return refuse(format!("Content-Type `{ct}` can be sent by an HTML form"));
    }
    if *request.method() == Method::POST && content_type.as_deref() != Some("application/json") {
        return refuse(
            "POST needs `Content-Type: application/json` (an empty body is fine)".to_string(),
        );
    }
    Ok(())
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
        .await?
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
        (
            "kiln_cache_evictions_total",
            "Background eviction passes run.",
            m.eviction_runs.load(Ordering::Relaxed),
        ),
        (
            "kiln_cache_evicted_blobs_total",
            "Blobs removed by background eviction.",
            m.evicted_blobs.load(Ordering::Relaxed),
        ),
        (
            "kiln_cache_evicted_bytes_total",
            "On-disk bytes freed by background eviction.",
            m.evicted_bytes.load(Ordering::Relaxed),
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
            "kiln_cache_blobs",
            "Blobs in the cache folder.",
            stats.blob_count,
        ),
        (
            "kiln_cache_uncompressed_bytes",
            "Uncompressed bytes of the cache folder's blobs.",
            stats.uncompressed_bytes,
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
                "`{}` is not a level id (ids use only A-Z a-z 0-9 . _ - ~ !); list them with \
                 GET /v1/levels",
                shown(id)
            ),
        ))
    }
}

fn unknown_level(id: &str) -> HttpError {
    HttpError::new(
        StatusCode::NOT_FOUND,
        "not_found",
        format!(
            "no level `{}` in the project; list them with GET /v1/levels",
            shown(id)
        ),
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
            format!(
                "level `{}` has no published manifest yet; follow GET /v1/events",
                shown(&id)
            ),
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
        .map_err(|e| {
            if is_body_timeout(&e) {
                body_timeout(&app)
            } else {
                HttpError::new(
                    StatusCode::PAYLOAD_TOO_LARGE,
                    "too_large",
                    format!("a bake request body is at most {MAX_BAKE_BODY} bytes"),
                )
            }
        })?;
    let request: BakeRequest = if bytes.iter().all(|b| b.is_ascii_whitespace()) {
        BakeRequest::default()
    } else {
        let bad = |e: String| {
            HttpError::new(
                StatusCode::BAD_REQUEST,
                "bad_request",
                format!(
                    "the body must be {{\"quality\": \"preview\"|\"final\", \"force\": bool}}: {e}"
                ),
            )
        };
        // An object only: serde would also read the struct from an array (`[]`, `["final"]`).
        let value: serde_json::Value =
            serde_json::from_slice(&bytes).map_err(|e| bad(e.to_string()))?;
        if !value.is_object() {
            return Err(bad("not a JSON object".into()));
        }
        serde_json::from_value(value).map_err(|e| bad(e.to_string()))?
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
    // Re-hash now: the bake is of the files as they are. Hashing reads every input, so it
    // takes a slot of the expensive routes.
    let slot = app.expensive_slot().await?;
    scheduler::check_level(&app.shared, abs).await;
    drop(slot);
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
            format!(
                "level `{}` could not be hashed; see its `error` in GET /v1/levels",
                shown(&id)
            ),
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

async fn list_grades(State(app): State<App>) -> Response {
    let grades = lock(&app.shared.grades)
        .by_id
        .values()
        .map(|g| g.summary())
        .collect();
    json(StatusCode::OK, &GradeList { grades })
}

/// `GET /v1/grades/{id}`: the published grade manifest, with the headers of a level's.
async fn get_grade(State(app): State<App>, Path(id): Path<String>) -> HttpResult<Response> {
    check_id(&id)?;
    let published = {
        let grades = lock(&app.shared.grades);
        let grade = grades.by_id.get(&id).ok_or_else(|| {
            HttpError::new(
                StatusCode::NOT_FOUND,
                "not_found",
                format!(
                    "no grade `{}` in the project; list them with GET /v1/grades",
                    shown(&id)
                ),
            )
        })?;
        grade.published.clone()
    };
    let published = published.ok_or_else(|| {
        HttpError::new(
            StatusCode::NOT_FOUND,
            "not_published",
            format!(
                "grade `{}` has no published LUT yet; see its status and error in GET /v1/grades",
                shown(&id)
            ),
        )
    })?;
    let mut response = json(StatusCode::OK, &*published.manifest);
    let h = response.headers_mut();
    if let Ok(v) = HeaderValue::from_str(&format!("\"{}\"", published.digest)) {
        h.insert(header::ETAG, v);
    }
    if let Ok(v) = HeaderValue::from_str(&published.digest.to_hex()) {
        h.insert("x-kiln-manifest-digest", v);
    }
    h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-cache"));
    Ok(response)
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
            format!("level `{}` has no published manifest yet", shown(&id)),
        )
    })?;
    let slot = app.expensive_slot().await?;
    let shared = app.shared.clone();
    // The slot is held by the blocking work itself: a client that hangs up does not free it
    // before the work is done.
    let answer = tokio::task::spawn_blocking(move || {
        let _slot = slot;
        shared.baker.texel(
            &abs,
            &published.manifest,
            &shared.store,
            &q.lightmap,
            q.x,
            q.y,
        )
    })
    .await?;
    Ok(json(StatusCode::OK, &answer?))
}

/// A blocking task that panicked or was cancelled: internal.
impl From<tokio::task::JoinError> for HttpError {
    fn from(e: tokio::task::JoinError) -> Self {
        HttpError::internal(format!("a blocking task failed: {e}"))
    }
}

/// A baker's answer to a query: `404` for what is not there, `422` for a level it cannot read,
/// otherwise internal.
impl From<crate::baker::BakeError> for HttpError {
    fn from(e: crate::baker::BakeError) -> Self {
        match e.kind() {
            BakeErrorKind::NotFound => {
                HttpError::new(StatusCode::NOT_FOUND, "not_found", e.to_string())
            }
            BakeErrorKind::InvalidLevel => HttpError::new(
                StatusCode::UNPROCESSABLE_ENTITY,
                "invalid_level",
                e.to_string(),
            ),
            _ => HttpError::internal(e.to_string()),
        }
    }
}

/// `GET /v1/pixels/{blake3}`: a published layer's texels as `kiln.pixels/1` (module
/// `proto::pixels`), decoded by the baker. Named by the source layer's digest, so the answer
/// never changes: the blob headers (strong ETag, immutable caching) apply, with the format in
/// the ETag (`"kiln.pixels/1:<digest>"`) since these are not the blob's own bytes.
async fn pixels(
    State(app): State<App>,
    Path(digest): Path<String>,
    headers: HeaderMap,
) -> HttpResult<Response> {
    let digest = parse_digest(&digest)?;
    let etag = format!("\"{}:{digest}\"", proto::pixels::FORMAT);
    let hex = digest.to_hex();
    let found = {
        let levels = lock(&app.shared.levels);
        levels.by_id.values().find_map(|level| {
            let published = level.published.as_ref()?;
            published.manifest.lightmaps.iter().find_map(|page| {
                page.layers
                    .iter()
                    .find(|(_, f)| f.blake3 == hex)
                    .map(|(name, f)| (name.clone(), f.clone(), page.width, page.height))
            })
        })
    };
    let (name, file, width, height) = found.ok_or_else(|| {
        HttpError::new(
            StatusCode::NOT_FOUND,
            "not_found",
            format!(
                "no published layer has digest {digest}; the layers are listed in \
                 GET /v1/levels/{{id}}"
            ),
        )
    })?;
    if etag_matches(&headers, &etag) {
        return build(
            Response::builder()
                .status(StatusCode::NOT_MODIFIED)
                .header(header::ETAG, &etag)
                .header(header::CACHE_CONTROL, IMMUTABLE),
            Body::empty(),
        );
    }
    let slot = app.expensive_slot().await?;
    let shared = app.shared.clone();
    let answer = tokio::task::spawn_blocking(move || {
        let _slot = slot;
        shared
            .baker
            .pixels(&shared.store, &name, &file, width, height)
    })
    .await?;
    let bytes = answer.map_err(|e| match e.kind() {
        BakeErrorKind::NotFound => {
            HttpError::new(StatusCode::NOT_FOUND, "not_found", e.to_string())
        }
        BakeErrorKind::InvalidLevel => HttpError::new(
            StatusCode::UNPROCESSABLE_ENTITY,
            "not_an_image",
            e.to_string(),
        ),
        _ => HttpError::internal(e.to_string()),
    })?;
    build(
        Response::builder()
            .status(StatusCode::OK)
            .header(header::CONTENT_TYPE, "application/octet-stream")
            .header(header::ETAG, &etag)
            .header(header::CACHE_CONTROL, IMMUTABLE)
            .header("x-kiln-pixels", proto::pixels::FORMAT)
            .header(header::CONTENT_LENGTH, bytes.len()),
        Body::from(bytes),
    )
}

fn parse_digest(text: &str) -> HttpResult<Digest> {
    text.parse().map_err(|_| {
        HttpError::new(
            StatusCode::BAD_REQUEST,
            "bad_digest",
            format!(
                "`{}` is not a BLAKE3 digest: use 64 lowercase hex digits",
                shown(text)
            ),
        )
    })
}

/// A store failure: `404` for a missing or quarantined blob, `416` for a bad range, `422` for a
/// digest mismatch, `507` for a full disk, otherwise internal.
impl From<cas::Error> for HttpError {
    fn from(e: cas::Error) -> Self {
        match e.kind() {
            CasErrorKind::NotFound => {
                HttpError::new(StatusCode::NOT_FOUND, "not_found", e.to_string())
            }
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
            _ if is_storage_full(&e) => HttpError::storage("storing the blob", &e),
            _ => HttpError::internal(e.to_string()),
        }
    }
}

fn body_timeout(app: &App) -> HttpError {
    HttpError::new(
        StatusCode::REQUEST_TIMEOUT,
        "timeout",
        format!(
            "the request body stalled for {} s; send it without pauses",
            app.edge.body_read_timeout.as_secs_f64()
        ),
    )
    .with_header(header::CONNECTION, "close".into())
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

pub(crate) fn etag_matches(headers: &HeaderMap, etag: &str) -> bool {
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
        .await?
        .map_err(HttpError::from)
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
            let bytes =
                tokio::task::spawn_blocking(move || store.get_range(&digest, start, n)).await??;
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
                .map_err(|e| HttpError::internal(format!("reading blob {digest}: {e}")))?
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
            let reader = tokio::task::spawn_blocking(move || store.reader(&digest)).await??;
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
        .await?
        .map_err(|e| HttpError::storage("cannot spool the upload", &e))?;
    let mut spool = tokio::fs::File::from_std(spool);
    let mut stream = body.into_data_stream();
    let mut received: u64 = 0;
    while let Some(chunk) = stream.next().await {
        let chunk = chunk.map_err(|e| {
            if is_body_timeout(&e) {
                body_timeout(&app)
            } else {
                HttpError::new(
                    StatusCode::BAD_REQUEST,
                    "bad_body",
                    format!("reading the upload: {e}"),
                )
            }
        })?;
        received += chunk.len() as u64;
        if received > limit {
            return Err(too_large());
        }
        tokio::io::AsyncWriteExt::write_all(&mut spool, &chunk)
            .await
            .map_err(|e| HttpError::storage("spooling the upload", &e))?;
    }
    tokio::io::AsyncWriteExt::flush(&mut spool)
        .await
        .map_err(|e| HttpError::storage("spooling the upload", &e))?;
    let mut spool = spool.into_std().await;
    let store = app.shared.store.clone();
    // The store says whether this call created the blob (decided by the rename itself), so
    // among concurrent uploads of one digest exactly one gets 201.
    let outcome = tokio::task::spawn_blocking(move || {
        use std::io::Seek;
        spool
            .seek(std::io::SeekFrom::Start(0))
            .map_err(|e| HttpError::internal(e.to_string()))?;
        store
            .put_reader_expecting_outcome(spool, &digest)
            .map_err(HttpError::from)
    })
    .await??;
    let status = match outcome {
        cas::PutOutcome::Created => StatusCode::CREATED,
        cas::PutOutcome::Existed => StatusCode::OK,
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
                format!("no job `{}`; list them with GET /v1/jobs", shown(&key)),
            )
        })?;
        if is_final(job.info.state) {
            return Err(HttpError::new(
                StatusCode::CONFLICT,
                "already_done",
                format!(
                    "job `{}` is already {}",
                    shown(&key),
                    job.info.state.as_str()
                ),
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
        Event::LevelChanged { .. } => "level_changed",
        Event::LevelRemoved { .. } => "level_removed",
        Event::GradePublished { .. } => "grade_published",
        Event::GradeChanged { .. } => "grade_changed",
        Event::GradeRemoved { .. } => "grade_removed",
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

    /// An internal error is answered without its cause (it names the daemon's files), but with
    /// the request's number, which the log line of the cause carries too; other errors keep
    /// their message.
    #[tokio::test]
    async fn internal_errors_are_logged_not_sent() {
        let body = |e: HttpError| async move {
            let r = e.into_response();
            let status = r.status();
            let bytes = axum::body::to_bytes(r.into_body(), 1 << 16).await.unwrap();
            (status, String::from_utf8(bytes.to_vec()).unwrap())
        };
        let (status, text) = REQUEST
            .scope(
                7,
                body(HttpError::internal("reading /home/artist/cache/x: EIO")),
            )
            .await;
        assert_eq!(status, StatusCode::INTERNAL_SERVER_ERROR);
        assert!(!text.contains("/home/artist"), "{text}");
        assert!(
            text.contains("request 7") && text.contains("\"internal\""),
            "{text}"
        );
        let (status, text) = body(HttpError::new(
            StatusCode::NOT_FOUND,
            "not_found",
            "no level x",
        ))
        .await;
        assert_eq!(status, StatusCode::NOT_FOUND);
        assert!(text.contains("no level x"), "{text}");
    }

    /// Every route of [`router`] is a path of `proto/openapi.yaml` and every path there is a
    /// route (path parameters compared by position: `{digest}` here is `{blake3}` there).
    #[test]
    fn openapi_documents_every_route() {
        fn shape(path: &str) -> String {
            let mut out = String::new();
            let mut in_param = false;
            for c in path.chars() {
                match c {
                    '{' => {
                        in_param = true;
                        out.push_str("{}");
                    }
                    '}' => in_param = false,
                    _ if !in_param => out.push(c),
                    _ => {}
                }
            }
            out
        }
        let source = include_str!("http.rs");
        let routes: std::collections::BTreeSet<String> = source
            .split(".route(")
            .skip(1)
            .filter_map(|rest| rest.trim_start().strip_prefix('"')?.split_once('"'))
            .map(|(p, _)| shape(p))
            // (This test's own pattern string is split too; it is no path.)
            .filter(|p| p.starts_with('/'))
            .collect();
        let spec = include_str!("../../../proto/openapi.yaml");
        let paths_start = spec.find("\npaths:\n").expect("openapi.yaml has paths");
        let documented: std::collections::BTreeSet<String> = spec[paths_start..]
            .lines()
            .filter_map(|l| l.strip_prefix("  /"))
            .filter_map(|l| l.strip_suffix(':'))
            .map(|p| shape(&format!("/{p}")))
            .collect();
        assert!(routes.contains("/v1/grades/{}"), "{routes:?}");
        assert_eq!(routes, documented);
    }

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

    /// The Host rule of the module docs, for a daemon on 127.0.0.1:7777 with two extra names.
    #[test]
    fn issue_17_host_policy_accepts_only_this_daemons_names() {
        let bound: SocketAddr = "127.0.0.1:7777".parse().unwrap();
        let p = HostPolicy::new(bound, &["kiln.lan".into(), "Proxy.Lan:8443".into()]);
        for ok in [
            "localhost:7777",
            "LOCALHOST:7777",
            "127.0.0.1:7777",
            "[::1]:7777",
            "kiln.lan",
            "kiln.lan:1234",
            "proxy.lan:8443",
        ] {
            assert!(p.allows_host(ok), "{ok}");
        }
        for bad in [
            "attacker.example:7777",
            "localhost",
            "localhost:7778",
            "127.0.0.2:7777",
            "proxy.lan",
            "proxy.lan:8444",
            "[127.0.0.1]:7777",
            "::1:7777",
            "localhost:7777/x",
            "user@localhost:7777",
            "localhost:port",
            "",
        ] {
            assert!(!p.allows_host(bad), "{bad}");
        }
        assert!(p.allows_origin("http://localhost:7777"));
        assert!(p.allows_origin("https://kiln.lan"));
        for bad in [
            "null",
            "http://localhost",
            "file://",
            "http://attacker.example:7777",
        ] {
            assert!(!p.allows_origin(bad), "{bad}");
        }
        // Bound to every interface: any IP literal on the port (a rebinding page names a
        // domain), still no foreign domain; `*` lets everything through.
        let any = HostPolicy::new("0.0.0.0:7777".parse().unwrap(), &[]);
        assert!(any.allows_host("192.168.1.20:7777"));
        assert!(any.allows_host("[fe80::1]:7777"));
        assert!(!any.allows_host("attacker.example:7777"));
        assert!(HostPolicy::new(bound, &["*".into()]).allows_host("attacker.example"));
    }

    /// A full disk (ENOSPC, or EDQUOT) anywhere in an error's source chain is 507; other io
    /// failures stay 500.
    #[test]
    fn issue_17_full_disk_maps_to_507() {
        #[derive(Debug)]
        struct Wrapped(std::io::Error);
        impl std::fmt::Display for Wrapped {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                write!(f, "cannot write temp file: {}", self.0)
            }
        }
        impl std::error::Error for Wrapped {
            fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
                Some(&self.0)
            }
        }
        let full = [
            std::io::Error::from_raw_os_error(28),
            std::io::Error::from_raw_os_error(122),
            std::io::Error::from(std::io::ErrorKind::StorageFull),
        ];
        for e in full {
            let wrapped = Wrapped(e);
            assert!(is_storage_full(&wrapped), "{wrapped}");
            let answer = HttpError::storage("spooling the upload", &wrapped);
            assert_eq!(answer.status, StatusCode::INSUFFICIENT_STORAGE);
            assert_eq!(answer.code, "insufficient_storage");
        }
        let denied = std::io::Error::from(std::io::ErrorKind::PermissionDenied);
        assert!(!is_storage_full(&denied));
        assert_eq!(
            HttpError::storage("spooling", &denied).status,
            StatusCode::INTERNAL_SERVER_ERROR
        );
    }

    /// Echoes are cut at 64 characters (not bytes: never inside a UTF-8 sequence), messages
    /// at 1024 bytes.
    #[test]
    fn issue_17_echoes_and_messages_are_bounded() {
        assert_eq!(shown("short"), "short");
        assert_eq!(shown(&"x".repeat(64)), "x".repeat(64));
        assert_eq!(shown(&"é".repeat(100)), format!("{}…", "é".repeat(64)));
        let e = HttpError::new(StatusCode::BAD_REQUEST, "bad_request", "ü".repeat(2000));
        assert!(e.message.len() <= MAX_MESSAGE + '…'.len_utf8());
        assert!(e.message.ends_with('…'));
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
