//! Levels and colour grades: listing, one level's manifest, the texel query and manual bakes.

use axum::body::Body;
use axum::extract::{Path, Query, State};
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::Response;
use proto::api::{BakeAccepted, BakeRequest, GradeList, LevelList, Quality};
use serde::Deserialize;

use crate::level;
use crate::scheduler;
use crate::state::lock;

use super::error::{HttpError, HttpResult, body_timeout, is_body_timeout, shown};
use super::{App, json};

/// Largest `POST /v1/levels/{id}/bake` body accepted.
const MAX_BAKE_BODY: usize = 64 * 1024;

pub(super) async fn list_levels(State(app): State<App>) -> Response {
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

pub(super) async fn get_level(
    State(app): State<App>,
    Path(id): Path<String>,
) -> HttpResult<Response> {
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

pub(super) async fn bake_level(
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

pub(super) async fn list_grades(State(app): State<App>) -> Response {
    let grades = lock(&app.shared.grades)
        .by_id
        .values()
        .map(|g| g.summary())
        .collect();
    json(StatusCode::OK, &GradeList { grades })
}

/// `GET /v1/grades/{id}`: the published grade manifest, with the headers of a level's.
pub(super) async fn get_grade(
    State(app): State<App>,
    Path(id): Path<String>,
) -> HttpResult<Response> {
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
pub(super) struct TexelQuery {
    lightmap: String,
    x: u32,
    y: u32,
}

pub(super) async fn texel(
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
