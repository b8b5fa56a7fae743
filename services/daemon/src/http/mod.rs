//! The HTTP API (axum). Routes, statuses and bodies are specified in `proto/openapi.yaml`; the
//! JSON types are in `proto::api`.
//!
//! [`router`] builds every route over an [`App`] (the daemon's shared state plus the HTTP edge's
//! limits); one module per concern holds the handlers:
//!
//! - `auth`: the Host check, the bearer token and the cross-site rules every request passes;
//! - `error`: the one error answer (`HttpError`, `{"error": {"code", "message"}}`) and the
//!   `From` impls that map store, bake and task failures into it;
//! - `blobs`: the content-addressed store (`/v1/cas/{blake3}`) and decoded pixels;
//! - `levels`: levels, colour grades, the texel query and manual bakes;
//! - `events`: jobs and the server-sent event stream;
//! - `metrics`: `/healthz` and Prometheus `/metrics`.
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
//! # Request spans
//!
//! Every request runs in a `request` span with its method, its route template (`/v1/levels/{id}`,
//! not the id: the span's cardinality stays that of the routes) and a number counted from the
//! daemon's start; its status and time are logged at `debug` when it ends.

mod auth;
mod blobs;
pub use metrics::prometheus_escape;
mod error;
mod events;
mod levels;
mod metrics;

pub(crate) use blobs::{RangeSpec, etag_matches, parse_range};
pub(crate) use error::not_found_named;

use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

use axum::Router;
use axum::extract::Request;
use axum::http::{Method, StatusCode, header};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use axum::routing::{delete, get, post};
use tokio::sync::{OwnedSemaphorePermit, Semaphore, watch};

use crate::state::Shared;

use self::auth::{HostPolicy, host_guard, state_change_guard};
use self::blobs::{get_blob, head_blob, pixels, put_blob};
use self::error::{HttpError, HttpResult, shown};
use self::events::{cancel_job, events, list_jobs};
use self::levels::{bake_level, get_grade, get_level, list_grades, list_levels, texel};
use self::metrics::{healthz, metrics};

/// `Cache-Control` of every blob response.
pub const IMMUTABLE: &str = "public, max-age=31536000, immutable";

#[derive(Clone)]
pub(crate) struct App {
    pub shared: Arc<Shared>,
    pub shutdown: watch::Receiver<bool>,
    edge: Arc<Edge>,
}

impl std::fmt::Debug for App {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("App").finish_non_exhaustive()
    }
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

#[cfg(test)]
mod tests {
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
        let source = include_str!("mod.rs");
        let routes: std::collections::BTreeSet<String> = source
            .split(".route(")
            .skip(1)
            .filter_map(|rest| rest.trim_start().strip_prefix('"')?.split_once('"'))
            .map(|(p, _)| shape(p))
            // (This test's own pattern string is split too; it is no path.)
            .filter(|p| p.starts_with('/'))
            .collect();
        let spec = include_str!("../../../../proto/openapi.yaml");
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
}
