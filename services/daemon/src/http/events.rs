//! Jobs (`/v1/jobs`) and the server-sent event stream (`/v1/events`, resuming with
//! `Last-Event-ID`).

use std::convert::Infallible;
use std::sync::atomic::Ordering;

use axum::extract::{Path, State};
use axum::http::{HeaderMap, StatusCode};
use axum::response::Response;
use axum::response::sse::{Event as SseEvent, KeepAlive, Sse};
use futures_util::{Stream, StreamExt};
use proto::api::{Event, JobList};

use crate::state::{is_final, lock};

use super::error::{HttpError, HttpResult, shown};
use super::{App, json};

pub(super) async fn list_jobs(State(app): State<App>) -> Response {
    let jobs = lock(&app.shared.jobs)
        .by_key
        .values()
        .map(|j| j.info.clone())
        .collect();
    json(StatusCode::OK, &JobList { jobs })
}

pub(super) async fn cancel_job(
    State(app): State<App>,
    Path(key): Path<String>,
) -> HttpResult<Response> {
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
        Event::JobAssigned { .. } => "job_assigned",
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

pub(super) async fn events(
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
