//! The interface between the daemon and the bake pipeline: [`Baker`], [`BakeContext`],
//! [`JobEvent`] and [`BakeError`].
//!
//! The daemon owns watching, scheduling, caching of whole-level results, publishing and HTTP;
//! the baker owns everything about a level's content. The daemon never parses a level.

use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

pub use proto::api::Quality;

/// The bake pipeline, as the daemon sees it. Implemented by the `kiln` binary.
///
/// # Contract
///
/// - Every method is **blocking** and may be CPU-heavy. The daemon calls them from its bounded
///   worker pool (`bake`) or from tokio's blocking threads (`dependencies`, `texel`), never on
///   an async worker thread; an implementation may use rayon or its own threads inside.
/// - Paths given to the baker are absolute and inside the project folder. The baker must read
///   only the files that [`Baker::dependencies`] returns for that level.
/// - Calls for different levels, and a `texel` call during a `bake`, may run concurrently.
/// - Nothing may panic on bad input: a malformed level is a [`BakeError`] of kind
///   [`BakeErrorKind::InvalidLevel`].
pub trait Baker: Send + Sync + 'static {
    /// Every file that the bake of `level` reads: the level itself, its buffers, its images and
    /// its sidecar settings `<stem>.kiln.toml` (listed even when absent, so that creating it
    /// triggers a bake). Saving any of them rebakes the level. Paths may be absolute or relative
    /// to the level's folder; the daemon ignores (with a warning) any that resolve outside the
    /// project. Must be cheap (parse the level's JSON header, do not load buffers) and
    /// deterministic for given file contents.
    fn dependencies(&self, level: &Path) -> Result<Vec<PathBuf>, BakeError>;

    /// Bakes `level` at `quality` and returns its manifest.
    ///
    /// - Every layer in the manifest (`LayerFile::blake3`) must be in `store` when this returns;
    ///   the daemon checks and fails the job otherwise.
    /// - `ctx.is_cancelled()` becomes true when a newer save supersedes this bake or a client
    ///   cancels it: return `Err(BakeError::cancelled())` soon after (checking between stages or
    ///   tiles is enough). A result returned after cancellation is discarded.
    /// - Report the pipeline's own jobs through `ctx.job(...)`: one `Started`, any number of
    ///   `Progress`, then exactly one of `Finished { cache_hit }`, `Failed` or `Cancelled` per
    ///   job key. A job answered from the pipeline's action cache is reported as
    ///   `Finished { cache_hit: true }` (it may skip `Started`). These feed `/v1/jobs`,
    ///   `/v1/events` and `/metrics` (`kiln_jobs_executed_total` counts only `cache_hit: false`).
    fn bake(
        &self,
        level: &Path,
        quality: Quality,
        store: &cas::Store,
        ctx: &BakeContext,
    ) -> Result<proto::Manifest, BakeError>;

    /// What the texel `(x, y)` of page `lightmap` holds in the published `manifest` (values at
    /// each stage, samples, seam membership): any JSON object, returned as-is by
    /// `GET /v1/levels/{id}/texel`. An unknown page or a texel outside it is
    /// [`BakeErrorKind::NotFound`] (HTTP 404).
    fn texel(
        &self,
        level: &Path,
        manifest: &proto::Manifest,
        store: &cas::Store,
        lightmap: &str,
        x: u32,
        y: u32,
    ) -> Result<serde_json::Value, BakeError>;

    /// The texels of the published layer `name` (`file`) of a `width` x `height` page, in the
    /// browser's `kiln.pixels/1` form ([`proto::pixels`]): what `GET /v1/pixels/{blake3}` serves
    /// (the daemon has already checked that `file` is a layer of a published manifest). The
    /// answer must depend on the layer's bytes alone (it is cached as immutable by digest). A
    /// layer that is no image is [`BakeErrorKind::InvalidLevel`] (HTTP 422).
    ///
    /// Default: [`BakeErrorKind::NotFound`] (this pipeline serves no pixels).
    fn pixels(
        &self,
        store: &cas::Store,
        name: &str,
        file: &proto::LayerFile,
        width: u32,
        height: u32,
    ) -> Result<Vec<u8>, BakeError> {
        let _ = (store, file, width, height);
        Err(BakeError::new(
            BakeErrorKind::NotFound,
            format!("this pipeline serves no pixels (layer `{name}`)"),
        ))
    }

    /// More Prometheus text for `/metrics`, after the daemon's own: complete `# HELP`, `# TYPE`
    /// and sample lines of metrics the pipeline keeps (a build farm's queue and workers).
    /// Blocking, like every method; called on a blocking thread. Default: none.
    fn metrics(&self) -> String {
        String::new()
    }

    /// Identifies the pipeline's version and settings that are not in the level's files (a
    /// build id, a command-line quality override). It is part of the daemon's cache key for a
    /// whole-level bake, so changing it rebakes instead of serving an old manifest. Default: "".
    fn cache_salt(&self) -> String {
        String::new()
    }

    /// Every file the fit of the colour grade `grade` (a `*.grade.toml` file; its format is
    /// the baker's) reads besides the grade file itself: its source and graded images. Saving
    /// the grade file or any of them refits the grade. Paths are absolute or relative to the
    /// grade file's folder; one that resolves outside the project is an error (the grade is
    /// not fitted). Must be cheap (parse the TOML, do not decode images). A malformed file is
    /// [`BakeErrorKind::InvalidLevel`] with a message naming the file and the key.
    ///
    /// Default: an error saying this pipeline fits no grades (the daemon lists the grade as
    /// failed with that message and serves nothing for it).
    fn grade_dependencies(&self, grade: &Path) -> Result<Vec<PathBuf>, BakeError> {
        Err(no_grades(grade))
    }

    /// Fits the colour grade `grade` and returns what to publish. Every file of the result
    /// (`GradeManifest::files`) must be in `store` when this returns (the daemon checks).
    /// Cancellation and job reports follow [`Baker::bake`]'s rules. The baker must read only
    /// the grade file and what [`Baker::grade_dependencies`] returned for it.
    ///
    /// Default: the same error as [`Baker::grade_dependencies`].
    fn grade(
        &self,
        grade: &Path,
        store: &cas::Store,
        ctx: &BakeContext,
    ) -> Result<proto::GradeManifest, BakeError> {
        let _ = (store, ctx);
        Err(no_grades(grade))
    }
}

/// What a baker without colour grading answers for a grade file.
fn no_grades(grade: &Path) -> BakeError {
    let name = grade.file_name().unwrap_or_default().to_string_lossy();
    BakeError::new(
        BakeErrorKind::Failed,
        format!("{name}: this pipeline does not fit colour grades"),
    )
}

/// What [`BakeContext::job`] reports about one pipeline job.
#[derive(Debug, Clone, PartialEq)]
pub struct JobEvent {
    /// The job key (unique per job; the pipeline's BLAKE3 key, hex, is the natural choice).
    pub key: String,
    /// The job kind (`import`, `bake`, `stitch`, ...): the `kind` label of metrics.
    pub kind: String,
    /// Human-readable label (`bake page 0`).
    pub label: String,
    /// What happened: the pipeline's own vocabulary of a job's life, which the daemon turns
    /// into the wire's `JobState` and events in one place (`scheduler::job_context`).
    pub state: pipeline::EventState,
}

type Sink = dyn Fn(&JobEvent) + Send + Sync;

/// What a running bake can ask of the daemon: whether it was cancelled, and where to report
/// its jobs. Cheap to clone.
#[derive(Clone)]
pub struct BakeContext {
    cancelled: Arc<AtomicBool>,
    sink: Arc<Sink>,
}

impl fmt::Debug for BakeContext {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("BakeContext")
            .field("cancelled", &self.is_cancelled())
            .finish_non_exhaustive()
    }
}

impl BakeContext {
    /// A context whose cancellation flag is `cancelled` and whose job events go to `sink`
    /// (for callers outside the daemon, such as `kiln bake` showing progress).
    pub fn new(
        cancelled: Arc<AtomicBool>,
        sink: impl Fn(&JobEvent) + Send + Sync + 'static,
    ) -> Self {
        Self {
            cancelled,
            sink: Arc::new(sink),
        }
    }

    /// A context that is never cancelled and drops job events.
    pub fn detached() -> Self {
        Self::new(Arc::new(AtomicBool::new(false)), |_| {})
    }

    /// Whether the bake should stop (superseded by a newer save, or cancelled by a client).
    pub fn is_cancelled(&self) -> bool {
        self.cancelled.load(Ordering::Acquire)
    }

    /// Reports a pipeline job's state change.
    pub fn job(&self, event: JobEvent) {
        (self.sink)(&event);
    }
}

/// Why a [`Baker`] call failed.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum BakeErrorKind {
    /// The bake stopped because [`BakeContext::is_cancelled`] became true.
    Cancelled,
    /// The level or one of its inputs is malformed (the message says which file and what).
    InvalidLevel,
    /// A texel query named an unknown page or a texel outside it.
    NotFound,
    /// Reading an input or writing to the store failed.
    Io,
    /// Anything else the pipeline reports.
    Failed,
}

/// An error from a [`Baker`]: a kind and a message saying what to fix and where.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BakeError {
    kind: BakeErrorKind,
    message: String,
}

impl BakeError {
    /// An error of `kind` with `message`.
    pub fn new(kind: BakeErrorKind, message: impl Into<String>) -> Self {
        Self {
            kind,
            message: message.into(),
        }
    }

    /// The error a bake returns after seeing [`BakeContext::is_cancelled`].
    pub fn cancelled() -> Self {
        Self::new(BakeErrorKind::Cancelled, "the bake was cancelled")
    }

    /// What kind of failure this is.
    pub fn kind(&self) -> &BakeErrorKind {
        &self.kind
    }

    /// The message.
    pub fn message(&self) -> &str {
        &self.message
    }
}

impl fmt::Display for BakeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for BakeError {}
