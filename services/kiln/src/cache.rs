//! The pipeline's action cache on a `cas::Store`: a job key names an action record holding the
//! job's output digests and stats. A record is written only after its outputs are stored, and
//! a record whose outputs are gone is a miss, so a crash at any point leaves the cache
//! consistent.

use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use pipeline::{JobKey, JobResult};

/// The default cache folder of a project: `PROJECT/.kiln/cache`.
pub fn default_dir(project: &Path) -> PathBuf {
    project.join(".kiln").join("cache")
}

/// Opens the cache at `cache`, or by default beside the level at `level`
/// (`.kiln/cache` in its folder), naming the folder when it cannot.
pub fn open_for_level(level: &Path, cache: Option<&Path>) -> anyhow::Result<cas::Store> {
    use anyhow::Context as _;
    let dir = cache.map_or_else(
        || default_dir(level.parent().unwrap_or(Path::new("."))),
        Path::to_path_buf,
    );
    cas::Store::open(&dir).with_context(|| format!("cannot open the cache at {}", dir.display()))
}

/// A store for a command that reads a level without baking it (`kiln inspect`, `kiln
/// stitch`): `cache` when given; else the level's default cache when it exists (a level baked
/// before answers from it, importing nothing); else a temporary one, removed when the returned
/// folder guard drops, so that inspecting a level writes nothing beside it.
pub fn open_for_reading(
    level: &Path,
    cache: Option<&Path>,
) -> anyhow::Result<(cas::Store, Option<tempfile::TempDir>)> {
    let default = default_dir(level.parent().unwrap_or(Path::new(".")));
    if cache.is_some() || default.is_dir() {
        return Ok((open_for_level(level, cache)?, None));
    }
    let dir = tempfile::tempdir()?;
    Ok((cas::Store::open(dir.path())?, Some(dir)))
}

/// [`pipeline::ActionCache`] over a store.
pub struct StoreCache<'a> {
    /// The store.
    pub store: &'a cas::Store,
}

impl pipeline::ActionCache for StoreCache<'_> {
    fn lookup(&self, key: &JobKey) -> Option<JobResult> {
        match self.store.get_action(key.digest()) {
            Ok(Some(r)) => Some(JobResult {
                outputs: r.outputs,
                stats: match r.stats {
                    serde_json::Value::Object(m) => m,
                    _ => Default::default(),
                },
                seconds: r.duration_ms as f64 / 1000.0,
            }),
            Ok(None) => None,
            Err(e) => {
                tracing::warn!(key = %key, error = %e, "action record unreadable; rerunning the job");
                None
            }
        }
    }

    fn store(&self, key: &JobKey, result: &JobResult) {
        let record = cas::ActionRecord {
            outputs: result.outputs.clone(),
            stats: serde_json::Value::Object(result.stats.clone()),
            duration_ms: (result.seconds * 1000.0).round() as u64,
            created_unix_ms: SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .map_or(0, |d| d.as_millis() as u64),
        };
        if let Err(e) = self.store.put_action(key.digest(), &record) {
            tracing::warn!(key = %key, error = %e, "cannot record the job's result; it will rerun");
        }
    }
}

/// `kiln cache stats`: what the store holds, as JSON.
pub fn stats(store: &cas::Store) -> anyhow::Result<serde_json::Value> {
    let s = store.stats()?;
    Ok(serde_json::json!({
        "root": store.root().display().to_string(),
        "blobs": s.blob_count,
        "stored_bytes": s.stored_bytes,
        "uncompressed_bytes": s.uncompressed_bytes,
        "actions": s.action_count,
        "action_bytes": s.action_bytes,
        "temp_files": s.temp_files,
        "quarantined_files": s.quarantined_files,
    }))
}

/// `kiln cache verify`: re-hashes every blob and parses every record; corrupt entries are
/// quarantined (so the next bake recomputes them). Returns the report and whether it is clean.
pub fn verify(store: &cas::Store) -> anyhow::Result<(serde_json::Value, bool)> {
    let r = store.verify()?;
    let corrupt = |v: &[cas::CorruptEntry]| -> Vec<serde_json::Value> {
        v.iter()
            .map(|c| serde_json::json!({"digest": c.digest.to_hex(), "reason": c.reason}))
            .collect()
    };
    Ok((
        serde_json::json!({
            "blobs_checked": r.blobs_checked,
            "bytes_checked": r.bytes_checked,
            "corrupt_blobs": corrupt(&r.corrupt_blobs),
            "actions_checked": r.actions_checked,
            "corrupt_actions": corrupt(&r.corrupt_actions),
            "dangling_actions": r.dangling_actions.len(),
            "clean": r.is_clean(),
        }),
        r.is_clean(),
    ))
}

/// `kiln cache gc`: evicts least recently used entries past `max_bytes`, never what a
/// published level manifest of `project` references (the daemon's `.kiln/levels/`).
pub fn gc(store: &cas::Store, project: &Path, max_bytes: u64) -> anyhow::Result<serde_json::Value> {
    let pins = daemon::pinned_digests(project, store);
    let pinned = pins.len();
    let r = store.gc(&cas::GcOptions {
        max_bytes,
        pins,
        ..Default::default()
    })?;
    Ok(serde_json::json!({
        "blobs_removed": r.blobs_removed(),
        "actions_removed": r.actions_removed,
        "bytes_freed": r.bytes_freed,
        "temps_cleaned": r.temps_cleaned,
        "bytes_after": r.bytes_after,
        "pinned_digests": pinned,
        "pinned_bytes": r.pinned_bytes,
    }))
}

/// Runs `graph` (a command's own small graph: one grading fit, one occlusion table) on this
/// thread with `runner`, answering from `store`'s action cache, and returns its report; a job
/// that failed is the error, with its message.
pub fn run_cached(
    graph: &pipeline::Graph,
    runner: &dyn pipeline::Runner,
    store: &cas::Store,
) -> anyhow::Result<pipeline::RunReport> {
    run_cached_with(
        graph,
        runner,
        store,
        &pipeline::RunControl::new(),
        &pipeline::NoEvents,
    )
}

/// [`run_cached`] under `control` (the daemon's cancellation) with its job events sent to
/// `events` (the daemon's job table). A cancelled run is an error saying so.
pub fn run_cached_with(
    graph: &pipeline::Graph,
    runner: &dyn pipeline::Runner,
    store: &cas::Store,
    control: &pipeline::RunControl,
    events: &dyn pipeline::EventSink,
) -> anyhow::Result<pipeline::RunReport> {
    use pipeline::Executor as _;
    let report = pipeline::LocalExecutor::new(1)
        .execute(graph, runner, &StoreCache { store }, control, events)
        .map_err(|e| anyhow::anyhow!("internal: {}", e.message()))?;
    if let Some(f) = report.failures().first() {
        anyhow::bail!("{f}");
    }
    if report.cancelled {
        anyhow::bail!("the run was cancelled");
    }
    Ok(report)
}
