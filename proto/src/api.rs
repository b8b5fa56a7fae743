//! The daemon's HTTP bodies (`kiln serve`): what `/v1/...` routes accept and return.
//!
//! The routes, statuses and headers are documented in `proto/openapi.yaml`; this module holds the
//! JSON shapes. Enums are written in lowercase (`"preview"`, `"running"`), events are tagged by
//! `"type"`.
//!
//! ```
//! use proto::api::{ApiError, BakeRequest, Quality};
//!
//! let req: BakeRequest = serde_json::from_str(r#"{"quality": "final"}"#).unwrap();
//! assert_eq!(req.quality, Some(Quality::Final));
//! let body = ApiError::new("not_found", "no level `x.gltf`");
//! assert_eq!(serde_json::to_value(&body).unwrap()["error"]["code"], "not_found");
//! ```

use serde::{Deserialize, Serialize};

/// Bake quality: a quick preview pass first on every save, then the final pass.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Quality {
    /// Few samples, fast: what an editor shows right after a save.
    Preview,
    /// The shipping quality.
    Final,
}

impl Quality {
    /// The lowercase name used on the wire (`preview`, `final`).
    pub fn as_str(self) -> &'static str {
        match self {
            Quality::Preview => "preview",
            Quality::Final => "final",
        }
    }
}

/// Where a level stands (`GET /v1/levels`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LevelStatus {
    /// Found, nothing scheduled yet.
    Pending,
    /// A bake is waiting for a worker.
    Queued,
    /// A bake is running.
    Baking,
    /// The latest inputs are published at final quality.
    Ready,
    /// The latest bake failed (an older manifest may still be served).
    Failed,
    /// The latest bake was cancelled by a client (an older manifest may still be served).
    Cancelled,
}

/// One level in `GET /v1/levels`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LevelSummary {
    /// URL-safe id, used in `/v1/levels/{id}`.
    pub id: String,
    /// Path relative to the project folder, with `/` separators.
    pub path: String,
    /// Where the level stands.
    pub status: LevelStatus,
    /// BLAKE3 of the published manifest's JSON (also a CAS blob), if one is published.
    pub manifest_digest: Option<String>,
    /// Quality of the published manifest, if one is published.
    pub quality: Option<Quality>,
    /// BLAKE3 over the level and its dependencies, as last hashed.
    pub inputs_digest: Option<String>,
    /// Why the latest bake failed, when it did.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// `GET /v1/levels`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LevelList {
    /// Levels sorted by id.
    pub levels: Vec<LevelSummary>,
}

/// One colour grade (a `*.grade.toml` file) in `GET /v1/grades`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GradeSummary {
    /// URL-safe id (the same escape of the relative path as a level's), used in
    /// `/v1/grades/{id}`.
    pub id: String,
    /// Path relative to the project folder, with `/` separators.
    pub path: String,
    /// Where the grade stands: the states of a level (`baking` while the fit runs; `ready`
    /// once the latest inputs are published).
    pub status: LevelStatus,
    /// BLAKE3 of the published [`crate::GradeManifest`]'s JSON (also a CAS blob).
    pub manifest_digest: Option<String>,
    /// BLAKE3 over the grade file and its images, as last hashed.
    pub inputs_digest: Option<String>,
    /// Why the latest fit failed, when it did (naming the file and the TOML key).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// The published grade: its size, storage, pairs and files with their digests.
    #[serde(default)]
    pub published: Option<crate::GradeManifest>,
}

/// `GET /v1/grades`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GradeList {
    /// Grades sorted by id.
    pub grades: Vec<GradeSummary>,
}

/// `POST /v1/levels/{id}/bake` body (optional; an empty body means preview then final).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct BakeRequest {
    /// Only this quality; absent: preview then final.
    #[serde(default)]
    pub quality: Option<Quality>,
    /// Bake even when the daemon's action cache holds a manifest for the same inputs.
    #[serde(default)]
    pub force: bool,
}

/// `202 Accepted` answer to `POST /v1/levels/{id}/bake`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BakeAccepted {
    /// The level.
    pub level: String,
    /// The qualities scheduled, in order.
    pub qualities: Vec<Quality>,
    /// Job keys of the scheduled bakes, in the same order (see `/v1/jobs`).
    pub jobs: Vec<String>,
}

/// State of one job.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JobState {
    /// Waiting for a worker.
    Queued,
    /// Running.
    Running,
    /// Done (ran, or answered from the cache when `cache_hit`).
    Finished,
    /// Failed; see `error`.
    Failed,
    /// Cancelled by a newer save or a client.
    Cancelled,
}

impl JobState {
    /// The lowercase name used on the wire and in metrics labels.
    pub fn as_str(self) -> &'static str {
        match self {
            JobState::Queued => "queued",
            JobState::Running => "running",
            JobState::Finished => "finished",
            JobState::Failed => "failed",
            JobState::Cancelled => "cancelled",
        }
    }

    /// Every state, in a fixed order (metrics list them all, zeros included).
    pub const ALL: [JobState; 5] = [
        JobState::Queued,
        JobState::Running,
        JobState::Finished,
        JobState::Failed,
        JobState::Cancelled,
    ];
}

/// One job in `GET /v1/jobs`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JobInfo {
    /// The job key (BLAKE3 hex for the daemon's bakes; the pipeline's own key for its jobs).
    pub key: String,
    /// Level id the job belongs to (for the jobs of a colour grade, the grade's id).
    pub level: String,
    /// Job kind (`bake` for the daemon's level bakes, `grade_file` for its colour grades; the
    /// pipeline's stage names otherwise).
    pub kind: String,
    /// Human-readable label.
    pub label: String,
    /// Current state.
    pub state: JobState,
    /// Progress in `[0, 1]`.
    pub progress: f64,
    /// Whether it finished from the cache without running.
    pub cache_hit: bool,
    /// Why it failed, when it did.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// The build-farm worker that runs (or ran) the job, when the daemon sends jobs to a farm
    /// (`kiln serve --farm`); absent for jobs run in the daemon's own process.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub worker: Option<String>,
    /// Seconds the job has been running (measured by the daemon from its `Started` report to
    /// this update; for a finished job, its whole run time): the measured job cost that the
    /// dashboard's ETA is computed from. Absent for a job that never started (queued, or a
    /// cache hit reported without a start).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub elapsed_s: Option<f64>,
}

/// `GET /v1/jobs`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JobList {
    /// Jobs sorted by key (finished ones are kept up to a bound, oldest dropped first).
    pub jobs: Vec<JobInfo>,
}

/// One server-sent event's `data` (`GET /v1/events`); the SSE `event:` field is `type`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Event {
    /// A job started running.
    JobStarted {
        /// The job.
        job: JobInfo,
    },
    /// A build-farm worker took the job (`job.worker` names it; again on a redelivery).
    JobAssigned {
        /// The job.
        job: JobInfo,
    },
    /// A running job reported progress.
    JobProgress {
        /// The job.
        job: JobInfo,
    },
    /// A job finished (ran, or was a cache hit).
    JobFinished {
        /// The job.
        job: JobInfo,
    },
    /// A job failed.
    JobFailed {
        /// The job.
        job: JobInfo,
    },
    /// A job was cancelled.
    JobCancelled {
        /// The job.
        job: JobInfo,
    },
    /// A level's manifest was published (it is what `GET /v1/levels/{id}` now returns).
    LevelPublished {
        /// Level id.
        level: String,
        /// BLAKE3 of the manifest JSON.
        manifest_digest: String,
        /// Quality of the manifest.
        quality: Quality,
    },
    /// A level's status or error changed (queued, baking, ready, failed, cancelled, or
    /// recovered from a failure): its summary as `GET /v1/levels` lists it.
    LevelChanged {
        /// The level, after the change.
        level: LevelSummary,
    },
    /// A level's file was removed (or is no longer a level): it is gone from `/v1/levels`.
    LevelRemoved {
        /// Level id.
        level: String,
    },
    /// A colour grade was published (it is what `GET /v1/grades/{id}` now returns).
    GradePublished {
        /// Grade id.
        grade: String,
        /// BLAKE3 of the grade manifest's JSON.
        manifest_digest: String,
    },
    /// A grade's status or error changed: its summary as `GET /v1/grades` lists it.
    GradeChanged {
        /// The grade, after the change.
        grade: GradeSummary,
    },
    /// A grade file was removed: it is gone from `/v1/grades`.
    GradeRemoved {
        /// Grade id.
        grade: String,
    },
    /// The client resumed from an id older than the retained events: some were lost and it
    /// should re-read `/v1/levels` and `/v1/jobs`.
    Lagged {
        /// The oldest event id still retained.
        oldest_retained: u64,
    },
}

/// `PUT /v1/cas/{blake3}` answer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BlobStored {
    /// The digest, verified.
    pub digest: String,
    /// Uncompressed size in bytes.
    pub bytes: u64,
}

/// `GET /healthz`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Health {
    /// `"ok"`.
    pub status: String,
    /// Known levels.
    pub levels: usize,
}

/// The `error` object of an error body.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ApiErrorDetail {
    /// Stable machine-readable code (`bad_digest`, `not_found`, `unauthorized`, ...).
    pub code: String,
    /// What went wrong and what to fix.
    pub message: String,
}

/// Every 4xx/5xx body: `{"error": {"code", "message"}}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ApiError {
    /// The error.
    pub error: ApiErrorDetail,
}

impl ApiError {
    /// An error body with `code` and `message`.
    pub fn new(code: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            error: ApiErrorDetail {
                code: code.into(),
                message: message.into(),
            },
        }
    }
}
