//! The scheduler: hashes a level's inputs, decides whether to bake, runs bakes on the bounded
//! worker pool, and publishes manifests.
//!
//! # Per level
//!
//! ```text
//! change seen (watcher hint or rescan)
//!   -> hash inputs (level + dependencies); unchanged digest: nothing to do
//!   -> generation += 1; the previous generation's cancel flag is set (its bakes stop, their
//!      results are discarded); jobs [preview, final] are queued
//!   -> each job: wait for a worker permit; look up the daemon's action cache
//!      (key -> manifest blob); hit: publish without baking; miss: Baker::bake on a blocking
//!      thread, check every layer is in the CAS, store the manifest JSON, record the action
//!   -> publish (only if the generation is still current): pointer file written by
//!      `formats::write_atomic`, then the in-memory manifest swapped; a `level_published` event
//! ```
//!
//! # Bake job key
//!
//! ```text
//! key = BLAKE3("kiln-daemon bake v1\0" || baker.cache_salt() || "\0" || level id || "\0"
//!              || quality || "\0" || inputs digest hex)
//! ```
//!
//! The action record stores the manifest blob under output name `manifest` and every layer
//! under `<page>/<layer>`, so `cas` garbage collection drops the record when a layer is evicted
//! (a later bake then reruns instead of serving a manifest with holes).

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use cas::{ActionRecord, Digest};
use proto::api::{Event, JobState, LevelStatus, Quality};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use tracing::{Instrument, debug, info, info_span, warn};

use crate::baker::{BakeContext, BakeError, BakeErrorKind, Baker, JobEvent};
use crate::level;
use crate::state::{JobUpdate, LevelState, Published, Shared, lock};
use pipeline::EventState;

/// Version of the daemon's whole-level bake job; bump when what it stores changes.
pub const BAKE_JOB_VERSION: u32 = 1;

/// The pointer file `.kiln/levels/<id>.json`: which manifest a level serves.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct Pointer {
    pub id: String,
    pub path: String,
    pub manifest_digest: String,
    pub quality: Quality,
    pub inputs_digest: String,
}

/// The bake job key (see the module docs).
pub(crate) fn bake_key(salt: &str, id: &str, quality: Quality, inputs: &Digest) -> String {
    let mut h = blake3::Hasher::new();
    h.update(format!("kiln-daemon bake v{BAKE_JOB_VERSION}\0").as_bytes());
    h.update(salt.as_bytes());
    h.update(b"\0");
    h.update(id.as_bytes());
    h.update(b"\0");
    h.update(quality.as_str().as_bytes());
    h.update(b"\0");
    h.update(inputs.to_hex().as_bytes());
    h.finalize().to_hex().to_string()
}

/// Hashes a level's inputs on a blocking thread. `None` when the level file is gone (or is a
/// symbolic link the daemon does not follow: see [`level::is_adoptable`]). A dependency outside
/// the project is an error: the bake would refuse to read it, and an input that is not hashed
/// could change without a rebake.
async fn hash_level(
    shared: &Arc<Shared>,
    abs: PathBuf,
) -> Option<Result<(Digest, Vec<PathBuf>), String>> {
    hash_inputs(shared, abs, |baker, path| baker.dependencies(path)).await
}

/// [`hash_level`] for any file the daemon tracks (a level or a colour grade file), whose
/// dependencies `list` asks the baker for.
pub(crate) async fn hash_inputs(
    shared: &Arc<Shared>,
    abs: PathBuf,
    list: fn(&dyn Baker, &std::path::Path) -> Result<Vec<PathBuf>, BakeError>,
) -> Option<Result<(Digest, Vec<PathBuf>), String>> {
    let s = shared.clone();
    let task = tokio::task::spawn_blocking(move || {
        if !level::is_adoptable(&s.project, &abs, s.follow_symlinks) {
            return None;
        }
        let rel = level::rel_string(abs.strip_prefix(&s.project).unwrap_or(&abs));
        // The level's size is checked before the baker parses it for its dependencies.
        match std::fs::metadata(&abs) {
            Ok(m) if m.len() > s.max_input_bytes => {
                return Some(Err(format!(
                    "{rel} is {} bytes, over the limit of {} bytes for one input file",
                    m.len(),
                    s.max_input_bytes
                )));
            }
            _ => {}
        }
        let named = match list(&*s.baker, &abs) {
            Ok(d) => d,
            Err(e) => return Some(Err(format!("listing dependencies: {e}"))),
        };
        let mut deps = vec![abs.clone()];
        for dep in named {
            match level::resolve_dependency(&s.project, &abs, &dep) {
                Some(p) => deps.push(p),
                None => {
                    return Some(Err(format!(
                        "a file {rel} reads lies outside the project; it is refused and not read"
                    )));
                }
            }
        }
        Some(
            level::inputs_digest(&s.project, &deps, s.max_input_bytes)
                .map_err(|e| format!("hashing inputs of {rel}: {e}")),
        )
    });
    match task.await {
        Ok(r) => r,
        Err(e) => Some(Err(format!("hashing task failed: {e}"))),
    }
}

/// Re-hashes the level at `abs` and schedules it if its inputs changed (or its published
/// manifest is only a preview and nothing is running). Removes it when the file is gone.
pub(crate) async fn check_level(shared: &Arc<Shared>, abs: PathBuf) {
    let Ok(rel) = abs.strip_prefix(&shared.project).map(|p| p.to_path_buf()) else {
        return;
    };
    let Some(id) = level::level_id(&rel) else {
        warn!(path = %abs.display(), "level path is not plain UTF-8; skipped");
        return;
    };
    let hashed = hash_level(shared, abs.clone()).await;
    let mut levels = lock(&shared.levels);
    let Some(hashed) = hashed else {
        if let Some(old) = levels.remove(&id) {
            old.cancel.store(true, Ordering::Release);
            info!(level = %id, "level removed");
            let pointer = shared.pointers.join(format!("{id}.json"));
            let _ = std::fs::remove_file(pointer);
            shared.events.push(Event::LevelRemoved { level: id });
        }
        return;
    };
    let level = levels
        .by_id
        .entry(id.clone())
        .or_insert_with(|| LevelState::new(id.clone(), level::rel_string(&rel), abs.clone()));
    let (digest, deps) = match hashed {
        Ok(v) => v,
        Err(message) => {
            warn!(level = %id, %message, "cannot hash level");
            // Stop the stale generation, and forget the inputs: whatever the files become next
            // (their last good bytes included) is a change that schedules.
            level.cancel.store(true, Ordering::Release);
            level.generation += 1;
            level.inputs = None;
            level.status = LevelStatus::Failed;
            level.error = Some(message);
            shared.level_changed(level);
            return;
        }
    };
    let busy = matches!(level.status, LevelStatus::Queued | LevelStatus::Baking);
    let qualities = if level.inputs != Some(digest) {
        vec![Quality::Preview, Quality::Final]
    } else if !busy
        && level.status != LevelStatus::Failed
        && level.status != LevelStatus::Cancelled
        && level
            .published
            .as_ref()
            .is_some_and(|p| p.inputs == digest && p.quality != Quality::Final)
    {
        // Restarted after a preview was published: finish the job.
        vec![Quality::Final]
    } else {
        debug!(level = %id, "inputs unchanged; nothing to do");
        return;
    };
    levels.set_deps(&id, deps);
    drop(levels);
    schedule(shared, &id, digest, qualities, false);
}

/// Starts a new generation of level `id` with inputs `digest`: cancels the previous one and
/// queues `qualities` in order. Returns the job keys.
pub(crate) fn schedule(
    shared: &Arc<Shared>,
    id: &str,
    digest: Digest,
    qualities: Vec<Quality>,
    force: bool,
) -> Vec<String> {
    let salt = shared.baker.cache_salt();
    let mut levels = lock(&shared.levels);
    let Some(level) = levels.by_id.get_mut(id) else {
        return Vec::new();
    };
    level.cancel.store(true, Ordering::Release);
    let cancel = Arc::new(AtomicBool::new(false));
    level.cancel = cancel.clone();
    level.generation += 1;
    level.inputs = Some(digest);
    level.status = LevelStatus::Queued;
    level.error = None;
    shared.level_changed(level);
    let generation = level.generation;
    let abs = level.abs.clone();
    let rel = level.rel.clone();
    drop(levels);

    let run = shared.next_run();
    let jobs: Vec<(Quality, String)> = qualities
        .iter()
        .map(|&q| (q, bake_key(&salt, id, q, &digest)))
        .collect();
    for (q, key) in &jobs {
        shared.job_update(
            run,
            &cancel,
            JobUpdate {
                key: key.clone(),
                level: id.to_string(),
                kind: "level".into(),
                label: format!("bake {rel} ({})", q.as_str()),
                state: JobState::Queued,
                progress: Some(0.0),
                cache_hit: false,
                error: None,
                worker: None,
            },
        );
    }
    info!(level = %id, generation, inputs = %digest, ?qualities, "scheduled");
    let keys = jobs.iter().map(|(_, k)| k.clone()).collect();
    let task = Pipeline {
        shared: shared.clone(),
        id: id.to_string(),
        rel,
        abs,
        generation,
        run,
        inputs: digest,
        cancel,
        force,
    };
    let span = info_span!("level", level = %id, generation);
    tokio::spawn(task.run(jobs).instrument(span));
    keys
}

/// One generation's work on one level.
struct Pipeline {
    shared: Arc<Shared>,
    id: String,
    rel: String,
    abs: PathBuf,
    generation: u64,
    run: u64,
    inputs: Digest,
    cancel: Arc<AtomicBool>,
    force: bool,
}

enum Outcome {
    Published,
    Stopped,
}

impl Pipeline {
    fn update(
        &self,
        key: &str,
        quality: Quality,
        state: JobState,
        cache_hit: bool,
        error: Option<String>,
    ) {
        self.shared.job_update(
            self.run,
            &self.cancel,
            JobUpdate {
                key: key.to_string(),
                level: self.id.clone(),
                kind: "level".into(),
                label: format!("bake {} ({})", self.rel, quality.as_str()),
                state,
                progress: None,
                cache_hit,
                error,
                worker: None,
            },
        );
    }

    fn set_status(&self, status: LevelStatus, error: Option<String>) {
        let mut levels = lock(&self.shared.levels);
        if let Some(level) = levels.by_id.get_mut(&self.id)
            && level.generation == self.generation
        {
            level.status = status;
            level.error = error;
            self.shared.level_changed(level);
        }
    }

    async fn run(self, jobs: Vec<(Quality, String)>) {
        for (i, (quality, key)) in jobs.iter().enumerate() {
            let span = info_span!("job", kind = "level", key = %key, quality = quality.as_str());
            match self.job(*quality, key).instrument(span).await {
                Outcome::Published => {}
                Outcome::Stopped => {
                    for (q, k) in &jobs[i + 1..] {
                        self.update(k, *q, JobState::Cancelled, false, None);
                    }
                    return;
                }
            }
        }
        self.set_status(LevelStatus::Ready, None);
    }

    fn cancelled(&self, key: &str, quality: Quality) -> bool {
        if self.cancel.load(Ordering::Acquire) {
            self.update(key, quality, JobState::Cancelled, false, None);
            self.set_status(LevelStatus::Cancelled, None);
            debug!("cancelled");
            return true;
        }
        false
    }

    async fn job(&self, quality: Quality, key: &str) -> Outcome {
        let shared = &self.shared;
        if self.cancelled(key, quality) {
            return Outcome::Stopped;
        }
        shared.metrics.queue_depth.fetch_add(1, Ordering::Relaxed);
        let permit = shared.pool.clone().acquire_owned().await;
        shared.metrics.queue_depth.fetch_sub(1, Ordering::Relaxed);
        let Ok(permit) = permit else {
            return Outcome::Stopped;
        };
        if self.cancelled(key, quality) {
            return Outcome::Stopped;
        }
        let key_digest: Digest = match key.parse() {
            Ok(d) => d,
            Err(_) => return Outcome::Stopped,
        };

        if !self.force {
            let store = shared.store.clone();
            let hit = tokio::task::spawn_blocking(move || cached_manifest(&store, &key_digest))
                .await
                .ok()
                .flatten();
            if let Some((manifest, manifest_digest)) = hit {
                drop(permit);
                self.update(key, quality, JobState::Finished, true, None);
                info!(manifest = %manifest_digest, "cache hit");
                return self
                    .publish(quality, Arc::new(manifest), manifest_digest)
                    .await;
            }
        }

        self.set_status(LevelStatus::Baking, None);
        self.update(key, quality, JobState::Running, false, None);
        let started = Instant::now();
        let ctx = self.context();
        let baker = shared.baker.clone();
        let store = shared.store.clone();
        let abs = self.abs.clone();
        let result = tokio::task::spawn_blocking(move || {
            let manifest = baker.bake(&abs, quality, &store, &ctx).map_err(|e| {
                let cancelled = *e.kind() == BakeErrorKind::Cancelled;
                (cancelled, e.to_string())
            })?;
            if ctx.is_cancelled() {
                return Err((true, "cancelled".to_string()));
            }
            let digest =
                store_result(&store, &key_digest, &manifest, started).map_err(|m| (false, m))?;
            Ok((manifest, digest))
        })
        .await;
        drop(permit);
        match result {
            Ok(Ok((manifest, digest))) => {
                if self.cancelled(key, quality) {
                    return Outcome::Stopped;
                }
                self.update(key, quality, JobState::Finished, false, None);
                info!(manifest = %digest, seconds = started.elapsed().as_secs_f64(), "baked");
                self.publish(quality, Arc::new(manifest), digest).await
            }
            Ok(Err((true, _))) => {
                self.update(key, quality, JobState::Cancelled, false, None);
                if !self.superseded() {
                    self.set_status(LevelStatus::Cancelled, None);
                }
                Outcome::Stopped
            }
            Ok(Err((false, message))) => self.fail(key, quality, message),
            Err(e) => self.fail(key, quality, format!("bake task failed: {e}")),
        }
    }

    fn fail(&self, key: &str, quality: Quality, message: String) -> Outcome {
        warn!(%message, "bake failed");
        self.update(key, quality, JobState::Failed, false, Some(message.clone()));
        self.set_status(LevelStatus::Failed, Some(message));
        Outcome::Stopped
    }

    fn superseded(&self) -> bool {
        let levels = lock(&self.shared.levels);
        levels
            .by_id
            .get(&self.id)
            .is_none_or(|l| l.generation != self.generation)
    }

    /// The context handed to the baker: this generation's cancel flag, and job events routed
    /// into the job table under this run.
    fn context(&self) -> BakeContext {
        job_context(&self.shared, self.run, self.cancel.clone(), self.id.clone())
    }

    /// Publishes `manifest` if this generation is still current.
    async fn publish(
        &self,
        quality: Quality,
        manifest: Arc<proto::Manifest>,
        digest: Digest,
    ) -> Outcome {
        let shared = &self.shared;
        let _serial = shared.publish.lock().await;
        if self.superseded() {
            debug!("superseded before publishing");
            return Outcome::Stopped;
        }
        let pointer = Pointer {
            id: self.id.clone(),
            path: self.rel.clone(),
            manifest_digest: digest.to_hex(),
            quality,
            inputs_digest: self.inputs.to_hex(),
        };
        let dir = shared.pointers.clone();
        let written = tokio::task::spawn_blocking(move || write_pointer(&dir, &pointer)).await;
        match written {
            Ok(Ok(())) => {}
            Ok(Err(m)) => {
                warn!(message = %m, "pointer file not written; the manifest is served but a restart will rebake")
            }
            Err(e) => warn!(error = %e, "pointer task failed"),
        }
        {
            let mut levels = lock(&shared.levels);
            let Some(level) = levels.by_id.get_mut(&self.id) else {
                return Outcome::Stopped;
            };
            if level.generation != self.generation {
                return Outcome::Stopped;
            }
            level.published = Some(Published {
                manifest,
                manifest_digest: digest,
                quality,
                inputs: self.inputs,
            });
        }
        shared.events.push(Event::LevelPublished {
            level: self.id.clone(),
            manifest_digest: digest.to_hex(),
            quality,
        });
        info!(manifest = %digest, quality = quality.as_str(), "published");
        Outcome::Published
    }
}

/// The context handed to a baker: `cancel`, and job events routed into the job table under
/// run `run` and the level (or grade) id `level`.
pub(crate) fn job_context(
    shared: &Arc<Shared>,
    run: u64,
    cancel: Arc<AtomicBool>,
    level: String,
) -> BakeContext {
    let shared = Arc::downgrade(shared);
    BakeContext::new(cancel.clone(), move |event: &JobEvent| {
        let Some(shared) = shared.upgrade() else {
            return;
        };
        // The one translation from the pipeline's events to the wire's job states.
        let mut worker = None;
        let (state, progress, cache_hit, error) = match &event.state {
            EventState::Started => (JobState::Running, None, false, None),
            EventState::Assigned(name) => {
                worker = Some(name.clone());
                (JobState::Running, None, false, None)
            }
            EventState::Progress(p) => (JobState::Running, Some(f64::from(*p)), false, None),
            EventState::Finished { cache_hit } => (JobState::Finished, None, *cache_hit, None),
            EventState::Failed(message) => (JobState::Failed, None, false, Some(message.clone())),
            EventState::Skipped => (
                JobState::Failed,
                None,
                false,
                Some("not run: a job it depends on failed".to_owned()),
            ),
            EventState::Cancelled => (JobState::Cancelled, None, false, None),
        };
        shared.job_update(
            run,
            &cancel,
            JobUpdate {
                key: event.key.clone(),
                level: level.clone(),
                kind: event.kind.clone(),
                label: event.label.clone(),
                state,
                progress,
                cache_hit,
                error,
                worker,
            },
        );
    })
}

/// The manifest recorded under job `key`, if the record and every blob it names are present.
fn cached_manifest(store: &cas::Store, key: &Digest) -> Option<(proto::Manifest, Digest)> {
    let record = store.get_action(key).ok()??;
    let digest = *record.outputs.get("manifest")?;
    let bytes = store.get(&digest).ok()?;
    let manifest: proto::Manifest = serde_json::from_slice(&bytes).ok()?;
    Some((manifest, digest))
}

/// Checks every layer of `manifest` is in the store, stores the manifest JSON and records the
/// action. Returns the manifest's digest.
fn store_result(
    store: &cas::Store,
    key: &Digest,
    manifest: &proto::Manifest,
    started: Instant,
) -> Result<Digest, String> {
    let mut outputs = std::collections::BTreeMap::new();
    for (name, file) in manifest.files() {
        let digest: Digest = file
            .blake3
            .parse()
            .map_err(|e| format!("file `{name}` has a bad digest: {e}"))?;
        if !store.contains(&digest) {
            return Err(format!(
                "the baker returned file `{name}` ({digest}) without putting it in the store"
            ));
        }
        outputs.insert(name, digest);
    }
    let json = serde_json::to_vec_pretty(manifest).map_err(|e| format!("manifest JSON: {e}"))?;
    let digest = store
        .put(&json)
        .map_err(|e| format!("storing the manifest: {e}"))?;
    outputs.insert("manifest".into(), digest);
    let record = ActionRecord {
        outputs,
        duration_ms: started.elapsed().as_millis() as u64,
        created_unix_ms: std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_millis() as u64)
            .unwrap_or(0),
        ..ActionRecord::default()
    };
    store
        .put_action(key, &record)
        .map_err(|e| format!("recording the bake: {e}"))?;
    Ok(digest)
}

/// Writes `dir/<id>.json` atomically (`formats::write_atomic`).
pub(crate) fn write_pointer(dir: &std::path::Path, pointer: &Pointer) -> Result<(), String> {
    write_json(dir, &pointer.id, pointer)
}

/// Writes `value` as `dir/<id>.json` through `formats::write_atomic`, the one atomic writer
/// (ARCHITECTURE.md): a reader sees the previous pointer or the complete new one.
pub(crate) fn write_json(
    dir: &std::path::Path,
    id: &str,
    value: &impl Serialize,
) -> Result<(), String> {
    let json = serde_json::to_vec_pretty(value).map_err(|e| e.to_string())?;
    formats::write_atomic(dir.join(format!("{id}.json")), &json)
        .map_err(|e| format!("writing pointer: {e}"))
}

/// Reads every pointer in `dir` whose manifest is in `store`: (pointer, manifest, digest).
pub(crate) fn read_pointers(
    dir: &std::path::Path,
    store: &cas::Store,
) -> Vec<(Pointer, proto::Manifest, Digest)> {
    fn fields(p: &Pointer) -> [&str; 3] {
        [&p.id, &p.path, &p.manifest_digest]
    }
    read_pointer_files(dir, store, fields, |_| true)
}

/// Reads every pointer file `dir/*.json` (in name order) whose manifest is in `store`:
/// (pointer, manifest, digest). `fields` gives a pointer's id, relative path and manifest
/// digest; a pointer whose id is not the one its path makes, or whose path is not of the
/// right `kind`, is ignored (never trust a path from disk).
pub(crate) fn read_pointer_files<P: DeserializeOwned, M: DeserializeOwned>(
    dir: &std::path::Path,
    store: &cas::Store,
    fields: fn(&P) -> [&str; 3],
    kind: fn(&std::path::Path) -> bool,
) -> Vec<(P, M, Digest)> {
    let mut out = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return out;
    };
    let mut paths: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    paths.sort();
    for path in paths {
        let parsed = std::fs::read(&path)
            .ok()
            .and_then(|b| serde_json::from_slice::<P>(&b).ok());
        let Some(pointer) = parsed else {
            warn!(path = %path.display(), "unreadable pointer file ignored");
            continue;
        };
        let [id, rel, digest] = fields(&pointer);
        let rel = PathBuf::from(rel);
        if level::level_id(&rel).as_deref() != Some(id) || !kind(&rel) {
            warn!(path = %path.display(), "pointer file with inconsistent id ignored");
            continue;
        }
        let Ok(digest) = digest.parse::<Digest>() else {
            continue;
        };
        let manifest = store
            .get(&digest)
            .ok()
            .and_then(|b| serde_json::from_slice::<M>(&b).ok());
        match manifest {
            Some(m) => out.push((pointer, m, digest)),
            None => {
                warn!(path = %path.display(), "published manifest missing from the cache; it will be made again")
            }
        }
    }
    out
}
