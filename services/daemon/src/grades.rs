//! Colour grades: the `*.grade.toml` files of the project, fitted by the baker and served.
//!
//! A grade file names source and graded image pairs and the LUT's settings; its format belongs
//! to the baker ([`Baker::grade_dependencies`], [`Baker::grade`]), as a level's content does.
//! The daemon treats a grade file as it treats a level, with one pass instead of two:
//!
//! ```text
//! grade file found (scan or watcher), or the file or one of its images changed
//!   -> hash inputs (grade file + the images the baker names, confined to the project as a
//!      level's files are); unchanged digest: nothing to do; not hashable: `failed`, with why
//!   -> generation += 1 (the previous fit is cancelled and its result discarded); `queued`
//!   -> a worker permit (the same pool as bakes); `baking`; Baker::grade on a blocking thread
//!      (the pipeline's own `grade` job, cached by decoded pixels and settings)
//!   -> every file of the result checked in the CAS, the GradeManifest JSON stored there
//!   -> publish (if still current): `.kiln/grades/<id>.json` by `formats::write_atomic`, then memory;
//!      a `grade_published` event; `ready`
//! ```
//!
//! A failure leaves the previous grade served, with the error in the listing. Ids are level
//! ids (module `level`); every status or error change sends one `grade_changed` event, and
//! removal `grade_removed`.
//!
//! # Grade job key (the daemon's job table)
//!
//! ```text
//! key = BLAKE3("kiln-daemon grade v1\0" || baker.cache_salt() || "\0" || grade id || "\0"
//!              || inputs digest hex)
//! ```
//!
//! The daemon keeps no action record of its own for grades: the baker's `grade` job is the
//! cache, so the key only names the job in `/v1/jobs`.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use cas::Digest;
use proto::GradeManifest;
use proto::api::{Event, GradeSummary, JobState, LevelStatus};
use serde::{Deserialize, Serialize};
use tracing::{Instrument, debug, info, info_span, warn};

use crate::baker::{BakeErrorKind, Baker};
use crate::level;
use crate::scheduler;
use crate::state::{JobUpdate, Shared, lock, reindex};

/// Version of the daemon's grade job; bump when what it publishes changes.
pub const GRADE_JOB_VERSION: u32 = 1;

/// The job kind of a grade file's fit in `/v1/jobs` and metrics.
const KIND: &str = "grade_file";

/// A grade being served.
#[derive(Debug, Clone)]
pub(crate) struct PublishedGrade {
    pub manifest: Arc<GradeManifest>,
    pub digest: Digest,
}

/// One grade file.
#[derive(Debug)]
pub(crate) struct GradeState {
    pub id: String,
    pub rel: String,
    pub abs: PathBuf,
    /// Bumped by every schedule; work of an older generation is stale.
    pub generation: u64,
    /// Inputs digest last hashed (and scheduled).
    pub inputs: Option<Digest>,
    pub deps: Vec<PathBuf>,
    /// Cancellation flag of the current generation's fit.
    pub cancel: Arc<AtomicBool>,
    pub status: LevelStatus,
    pub error: Option<String>,
    pub published: Option<PublishedGrade>,
    /// What the last `grade_changed` event said, to send each change once.
    notified: Option<(LevelStatus, Option<String>)>,
}

impl GradeState {
    fn new(id: String, rel: String, abs: PathBuf) -> Self {
        Self {
            id,
            rel,
            abs,
            generation: 0,
            inputs: None,
            deps: Vec::new(),
            cancel: Arc::new(AtomicBool::new(false)),
            status: LevelStatus::Pending,
            error: None,
            published: None,
            notified: None,
        }
    }

    pub fn summary(&self) -> GradeSummary {
        GradeSummary {
            id: self.id.clone(),
            path: self.rel.clone(),
            status: self.status,
            manifest_digest: self.published.as_ref().map(|p| p.digest.to_hex()),
            inputs_digest: self.inputs.map(|d| d.to_hex()),
            error: self.error.clone(),
            published: self.published.as_ref().map(|p| (*p.manifest).clone()),
        }
    }
}

/// All grade files, and which grades each dependency file belongs to.
#[derive(Debug, Default)]
pub(crate) struct Grades {
    pub by_id: BTreeMap<String, GradeState>,
    pub by_dep: BTreeMap<PathBuf, BTreeSet<String>>,
}

impl Grades {
    fn set_deps(&mut self, id: &str, deps: Vec<PathBuf>) {
        if let Some(grade) = self.by_id.get_mut(id) {
            reindex(&mut self.by_dep, id, &mut grade.deps, deps);
        }
    }

    fn remove(&mut self, id: &str) -> Option<GradeState> {
        self.set_deps(id, Vec::new());
        self.by_id.remove(id)
    }
}

/// Sends `grade_changed` when the grade's status or error differs from the last one sent.
fn changed(shared: &Shared, grade: &mut GradeState) {
    let now = (grade.status, grade.error.clone());
    if grade.notified.as_ref() == Some(&now) {
        return;
    }
    grade.notified = Some(now);
    shared.events.push(Event::GradeChanged {
        grade: grade.summary(),
    });
}

/// The pointer file `.kiln/grades/<id>.json`: which grade manifest a grade file serves.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct GradePointer {
    pub id: String,
    pub path: String,
    pub manifest_digest: String,
    pub inputs_digest: String,
}

/// The grade job key (see the module docs).
fn grade_key(salt: &str, id: &str, inputs: &Digest) -> String {
    let mut h = blake3::Hasher::new();
    h.update(format!("kiln-daemon grade v{GRADE_JOB_VERSION}\0").as_bytes());
    h.update(salt.as_bytes());
    h.update(b"\0");
    h.update(id.as_bytes());
    h.update(b"\0");
    h.update(inputs.to_hex().as_bytes());
    h.finalize().to_hex().to_string()
}

/// Re-hashes the grade file at `abs` and schedules a fit if its inputs changed. Removes it when
/// the file is gone.
pub(crate) async fn check_grade(shared: &Arc<Shared>, abs: PathBuf) {
    let Ok(rel) = abs.strip_prefix(&shared.project).map(Path::to_path_buf) else {
        return;
    };
    let Some(id) = level::level_id(&rel) else {
        warn!(path = %abs.display(), "grade path is not plain UTF-8; skipped");
        return;
    };
    let hashed = if level::is_grade_file(&abs) {
        scheduler::hash_inputs(shared, abs.clone(), |baker: &dyn Baker, path| {
            baker.grade_dependencies(path)
        })
        .await
    } else {
        None
    };
    let mut grades = lock(&shared.grades);
    let Some(hashed) = hashed else {
        if let Some(old) = grades.remove(&id) {
            old.cancel.store(true, Ordering::Release);
            info!(grade = %id, "grade removed");
            let _ = std::fs::remove_file(shared.grade_pointers.join(format!("{id}.json")));
            shared.events.push(Event::GradeRemoved { grade: id });
        }
        return;
    };
    let grade = grades
        .by_id
        .entry(id.clone())
        .or_insert_with(|| GradeState::new(id.clone(), level::rel_string(&rel), abs.clone()));
    let (digest, deps) = match hashed {
        Ok(v) => v,
        Err(message) => {
            warn!(grade = %id, %message, "cannot hash grade");
            grade.cancel.store(true, Ordering::Release);
            grade.generation += 1;
            grade.inputs = None;
            grade.status = LevelStatus::Failed;
            grade.error = Some(message);
            changed(shared, grade);
            return;
        }
    };
    if grade.inputs == Some(digest) {
        debug!(grade = %id, "inputs unchanged; nothing to do");
        return;
    }
    grades.set_deps(&id, deps);
    drop(grades);
    schedule(shared, &id, digest);
}

/// Starts a new generation of grade `id` with inputs `digest`: cancels the previous fit and
/// queues one.
fn schedule(shared: &Arc<Shared>, id: &str, digest: Digest) {
    let key = grade_key(&shared.baker.cache_salt(), id, &digest);
    let mut grades = lock(&shared.grades);
    let Some(grade) = grades.by_id.get_mut(id) else {
        return;
    };
    grade.cancel.store(true, Ordering::Release);
    let cancel = Arc::new(AtomicBool::new(false));
    grade.cancel = cancel.clone();
    grade.generation += 1;
    grade.inputs = Some(digest);
    grade.status = LevelStatus::Queued;
    grade.error = None;
    changed(shared, grade);
    let fit = Fit {
        shared: shared.clone(),
        id: id.to_string(),
        label: format!("fit {}", grade.rel),
        rel: grade.rel.clone(),
        abs: grade.abs.clone(),
        generation: grade.generation,
        run: shared.next_run(),
        inputs: digest,
        cancel,
        key,
    };
    drop(grades);
    fit.update(JobState::Queued, None);
    info!(grade = %id, generation = fit.generation, inputs = %digest, "grade scheduled");
    let span = info_span!("grade", grade = %id, generation = fit.generation);
    tokio::spawn(fit.run().instrument(span));
}

/// One generation's fit of one grade file.
struct Fit {
    shared: Arc<Shared>,
    id: String,
    rel: String,
    label: String,
    abs: PathBuf,
    generation: u64,
    run: u64,
    inputs: Digest,
    cancel: Arc<AtomicBool>,
    key: String,
}

impl Fit {
    fn update(&self, state: JobState, error: Option<String>) {
        self.shared.job_update(
            self.run,
            &self.cancel,
            JobUpdate {
                key: self.key.clone(),
                level: self.id.clone(),
                kind: KIND.into(),
                label: self.label.clone(),
                state,
                progress: (state == JobState::Queued).then_some(0.0),
                cache_hit: false,
                error,
                worker: None,
            },
        );
    }

    /// Sets the grade's status if this generation is still current.
    fn set_status(&self, status: LevelStatus, error: Option<String>) {
        let mut grades = lock(&self.shared.grades);
        if let Some(grade) = grades.by_id.get_mut(&self.id)
            && grade.generation == self.generation
        {
            grade.status = status;
            grade.error = error;
            changed(&self.shared, grade);
        }
    }

    fn cancelled(&self) -> bool {
        if self.cancel.load(Ordering::Acquire) {
            self.update(JobState::Cancelled, None);
            self.set_status(LevelStatus::Cancelled, None);
            return true;
        }
        false
    }

    async fn run(self) {
        let shared = &self.shared;
        if self.cancelled() {
            return;
        }
        shared.metrics.queue_depth.fetch_add(1, Ordering::Relaxed);
        let permit = shared.pool.clone().acquire_owned().await;
        shared.metrics.queue_depth.fetch_sub(1, Ordering::Relaxed);
        let Ok(permit) = permit else {
            return;
        };
        if self.cancelled() {
            return;
        }
        self.set_status(LevelStatus::Baking, None);
        self.update(JobState::Running, None);
        let ctx = scheduler::job_context(shared, self.run, self.cancel.clone(), self.id.clone());
        let (baker, store, abs) = (shared.baker.clone(), shared.store.clone(), self.abs.clone());
        let started = std::time::Instant::now();
        let result = tokio::task::spawn_blocking(move || {
            let manifest = baker.grade(&abs, &store, &ctx).map_err(|e| {
                let cancelled = *e.kind() == BakeErrorKind::Cancelled;
                (cancelled, e.to_string())
            })?;
            if ctx.is_cancelled() {
                return Err((true, "cancelled".to_string()));
            }
            let digest = store_grade(&store, &manifest).map_err(|m| (false, m))?;
            Ok((manifest, digest))
        })
        .await;
        drop(permit);
        match result {
            Ok(Ok((manifest, digest))) => {
                if self.cancelled() {
                    return;
                }
                self.update(JobState::Finished, None);
                info!(manifest = %digest, seconds = started.elapsed().as_secs_f64(), "grade fitted");
                self.publish(Arc::new(manifest), digest).await;
            }
            Ok(Err((true, _))) => {
                self.update(JobState::Cancelled, None);
                self.set_status(LevelStatus::Cancelled, None);
            }
            Ok(Err((false, message))) => self.fail(message),
            Err(e) => self.fail(format!("grade task failed: {e}")),
        }
    }

    fn fail(&self, message: String) {
        warn!(%message, "grade failed");
        self.update(JobState::Failed, Some(message.clone()));
        self.set_status(LevelStatus::Failed, Some(message));
    }

    /// Publishes `manifest` if this generation is still current.
    async fn publish(&self, manifest: Arc<GradeManifest>, digest: Digest) {
        let shared = &self.shared;
        let _serial = shared.publish.lock().await;
        let current = lock(&shared.grades)
            .by_id
            .get(&self.id)
            .is_some_and(|g| g.generation == self.generation);
        if !current {
            return;
        }
        let pointer = GradePointer {
            id: self.id.clone(),
            path: self.rel.clone(),
            manifest_digest: digest.to_hex(),
            inputs_digest: self.inputs.to_hex(),
        };
        let dir = shared.grade_pointers.clone();
        let written = tokio::task::spawn_blocking(move || {
            std::fs::create_dir_all(&dir).map_err(|e| e.to_string())?;
            scheduler::write_json(&dir, &pointer.id, &pointer)
        })
        .await;
        match written {
            Ok(Ok(())) => {}
            Ok(Err(m)) => {
                warn!(message = %m, "grade pointer not written; a restart will refit")
            }
            Err(e) => warn!(error = %e, "grade pointer task failed"),
        }
        {
            let mut grades = lock(&shared.grades);
            let Some(grade) = grades.by_id.get_mut(&self.id) else {
                return;
            };
            if grade.generation != self.generation {
                return;
            }
            grade.published = Some(PublishedGrade { manifest, digest });
            grade.status = LevelStatus::Ready;
            grade.error = None;
            shared.events.push(Event::GradePublished {
                grade: self.id.clone(),
                manifest_digest: digest.to_hex(),
            });
            changed(shared, grade);
        }
        info!(manifest = %digest, "grade published");
    }
}

/// Checks every file of `manifest` is in the store and stores the manifest JSON. Returns its
/// digest.
fn store_grade(store: &cas::Store, manifest: &GradeManifest) -> Result<Digest, String> {
    for (name, file) in &manifest.files {
        let digest: Digest = file
            .blake3
            .parse()
            .map_err(|e| format!("grade file `{name}` has a bad digest: {e}"))?;
        if !store.contains(&digest) {
            return Err(format!(
                "the baker returned grade file `{name}` ({digest}) without putting it in the store"
            ));
        }
    }
    let json = serde_json::to_vec_pretty(manifest).map_err(|e| format!("grade JSON: {e}"))?;
    store
        .put(&json)
        .map_err(|e| format!("storing the grade manifest: {e}"))
}

/// Reads every grade pointer in `dir` whose manifest is in `store`.
pub(crate) fn read_pointers(
    dir: &Path,
    store: &cas::Store,
) -> Vec<(GradePointer, GradeManifest, Digest)> {
    fn fields(p: &GradePointer) -> [&str; 3] {
        [&p.id, &p.path, &p.manifest_digest]
    }
    scheduler::read_pointer_files(dir, store, fields, level::is_grade_file)
}

/// Adopts the grades published before a restart (`ready`; the first check finds their inputs
/// unchanged and fits nothing).
pub(crate) fn load(shared: &Shared, loaded: Vec<(GradePointer, GradeManifest, Digest)>) {
    let mut grades = lock(&shared.grades);
    for (pointer, manifest, digest) in loaded {
        let Ok(inputs) = pointer.inputs_digest.parse() else {
            continue;
        };
        let abs = shared.project.join(&pointer.path);
        let mut grade = GradeState::new(pointer.id.clone(), pointer.path.clone(), abs);
        grade.inputs = Some(inputs);
        grade.status = LevelStatus::Ready;
        grade.published = Some(PublishedGrade {
            manifest: Arc::new(manifest),
            digest,
        });
        grades.by_id.insert(pointer.id, grade);
    }
}

/// Every digest the published grades of `dir` reference (manifest and files), for eviction.
pub(crate) fn pinned(dir: &Path, store: &cas::Store, pins: &mut BTreeSet<Digest>) {
    for (_, manifest, digest) in read_pointers(dir, store) {
        pins.insert(digest);
        pins.extend(
            manifest
                .files
                .values()
                .filter_map(|f| f.blake3.parse::<Digest>().ok()),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The key changes with every part the module docs list, and only with those.
    #[test]
    fn grade_keys_hash_salt_id_and_inputs() {
        let a: Digest = blake3::hash(b"a").into();
        let b: Digest = blake3::hash(b"b").into();
        let k = grade_key("s", "warm.grade.toml", &a);
        assert_eq!(k, grade_key("s", "warm.grade.toml", &a));
        assert_ne!(k, grade_key("t", "warm.grade.toml", &a));
        assert_ne!(k, grade_key("s", "cold.grade.toml", &a));
        assert_ne!(k, grade_key("s", "warm.grade.toml", &b));
    }
}
