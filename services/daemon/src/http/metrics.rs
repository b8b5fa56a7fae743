//! Health (`/healthz`) and Prometheus metrics (`/metrics`).

use std::sync::atomic::Ordering;

use axum::extract::State;
use axum::http::{StatusCode, header};
use axum::response::{IntoResponse, Response};
use proto::api::{Health, JobState};

use crate::state::lock;

use super::error::{HttpError, HttpResult};
use super::{App, json};

pub(super) async fn healthz(State(app): State<App>) -> Response {
    let levels = lock(&app.shared.levels).by_id.len();
    json(
        StatusCode::OK,
        &Health {
            status: "ok".into(),
            levels,
        },
    )
}

pub(super) async fn metrics(State(app): State<App>) -> HttpResult<Response> {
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
    let baker = shared.baker.clone();
    text.push_str(&tokio::task::spawn_blocking(move || baker.metrics()).await?);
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

/// `s` as a Prometheus label value (backslash, quote and newline escaped).
pub fn prometheus_escape(s: &str) -> String {
    s.replace('\\', "\\\\")
        .replace('"', "\\\"")
        .replace('\n', "\\n")
}
