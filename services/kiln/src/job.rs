//! `kiln job run KEY --cache DIR`: one job of a planned graph, run in a fresh process from the
//! store alone. This is the unit a build-farm worker executes.
//!
//! Every job the runner executes leaves its description ([`proto::JobDescription`]: kind,
//! version, parameters, input digests) in the store, findable by the job's key ([`record`]).
//! `kiln job run` reads it back, rebuilds the job with its inputs as blobs, checks that the
//! rebuilt job has the same key (a description that does not match its key is refused), checks
//! that every input is in the store, and runs it through the same executor and action cache as a
//! bake: outputs go to the store, the action record is written last, and a job the cache already
//! answers is not run again.
//!
//! Where the description lives: a blob, named by an action record under the key
//! `BLAKE3("kiln.job-description\0" + KEY hex)`, so it shares the store's crash safety (the
//! record is written after the blob) and its eviction.

use std::collections::BTreeMap;
use std::path::PathBuf;

use anyhow::{Context as _, bail};
use cas::Digest;
use pipeline::{Graph, Input, JobKey, JobKind, JobSpec, Params};
use serde_json::{Value, json};

/// The format name of a stored job description.
pub const FORMAT: &str = "kiln.job";
/// Its version.
pub const VERSION: u32 = 1;

/// Where the description of the job `key` is recorded.
pub fn description_key(key: &JobKey) -> Digest {
    Digest::of(format!("kiln.job-description\0{}", key.to_hex()).as_bytes())
}

/// The description of `job`, whose inputs resolved to `inputs`, with key `key`.
pub fn describe(
    job: &JobSpec,
    inputs: &BTreeMap<String, Digest>,
    key: &JobKey,
) -> anyhow::Result<proto::JobDescription> {
    let inputs = job
        .inputs
        .iter()
        .map(|i| {
            let name = i.name();
            let digest = inputs
                .get(name)
                .with_context(|| format!("internal: input {name:?} unresolved"))?;
            Ok(proto::JobInput {
                name: name.to_owned(),
                digest: digest.to_hex(),
            })
        })
        .collect::<anyhow::Result<_>>()?;
    Ok(proto::JobDescription {
        format: FORMAT.to_owned(),
        version: VERSION,
        key: key.to_hex(),
        kind: job.kind.as_str().to_owned(),
        kind_version: job.kind.version(),
        label: job.label.clone(),
        params: serde_json::to_value(&job.params)?,
        inputs,
        outputs: job.outputs.clone(),
    })
}

/// Stores the description of `job` under its key, unless it is there already; the digest of
/// the description's JSON in `store`.
pub fn record(
    store: &cas::Store,
    job: &JobSpec,
    inputs: &BTreeMap<String, Digest>,
    key: &JobKey,
) -> anyhow::Result<Digest> {
    let at = description_key(key);
    if let Ok(Some(r)) = store.get_action(&at)
        && let Some(&d) = r.outputs.get("description")
        && store.contains(&d)
    {
        return Ok(d);
    }
    let bytes = serde_json::to_vec(&describe(job, inputs, key)?)?;
    let digest = store.put(&bytes)?;
    store.put_action(
        &at,
        &cas::ActionRecord {
            outputs: BTreeMap::from([("description".to_owned(), digest)]),
            stats: Value::Null,
            duration_ms: 0,
            created_unix_ms: 0,
        },
    )?;
    Ok(digest)
}

/// The description recorded for `key`, and its digest.
pub fn load(store: &cas::Store, key: &JobKey) -> anyhow::Result<(proto::JobDescription, Digest)> {
    let record = store.get_action(&description_key(key))?.with_context(|| {
        format!(
            "no job {key} in the cache at {}: it was never planned and run there, or was evicted",
            store.root().display()
        )
    })?;
    let digest = *record
        .outputs
        .get("description")
        .context("internal: a job description record without its blob")?;
    let bytes = store.get(&digest)?;
    let d: proto::JobDescription = serde_json::from_slice(&bytes)
        .with_context(|| format!("job {key}: the stored description is not valid"))?;
    Ok((d, digest))
}

/// The job a description describes, its inputs as blobs; checked against its key.
pub fn spec(d: &proto::JobDescription, key: &JobKey) -> anyhow::Result<JobSpec> {
    if (d.format.as_str(), d.version) != (FORMAT, VERSION) {
        bail!(
            "job {key}: a {} v{} description, expected {FORMAT} v{VERSION}",
            d.format,
            d.version
        );
    }
    let kind: JobKind = d
        .kind
        .parse()
        .map_err(|e: pipeline::Error| anyhow::anyhow!("job {key}: {}", e.message()))?;
    if d.kind_version != kind.version() {
        bail!(
            "job {key}: planned for {kind} v{}, but this kiln runs {kind} v{}; plan the level again \
             with this version",
            d.kind_version,
            kind.version()
        );
    }
    let params: Params = serde_json::from_value(d.params.clone())
        .with_context(|| format!("job {key}: invalid params"))?;
    let mut spec = JobSpec::new(kind, d.label.clone()).with_params(params);
    for i in &d.inputs {
        let digest: Digest = i
            .digest
            .parse()
            .map_err(|e| anyhow::anyhow!("job {key}: input {:?}: {e}", i.name))?;
        spec = spec.with_blob(i.name.clone(), digest);
    }
    spec.outputs = d.outputs.clone();
    let again = spec
        .blob_key()
        .context("internal: a job of blobs has a key")?;
    if again != *key {
        bail!("job {key}: its stored description gives key {again}; the description is corrupt");
    }
    Ok(spec)
}

/// What `kiln job run` is asked.
#[derive(Debug, Clone)]
pub struct RunRequest {
    /// The job's key (hex).
    pub key: String,
    /// The cache folder holding its description and inputs.
    pub cache: PathBuf,
    /// Worker threads (default: all cores).
    pub threads: Option<usize>,
}

/// Runs one job from the store (`kiln job run`); returns what it did as JSON.
pub fn run(req: &RunRequest) -> anyhow::Result<Value> {
    let key: JobKey = req
        .key
        .parse()
        .map_err(|e| anyhow::anyhow!("{:?} is not a job key: {e}", req.key))?;
    let store = cas::Store::open(&req.cache)
        .with_context(|| format!("cannot open the cache at {}", req.cache.display()))?;
    let (description, _) = load(&store, &key)?;
    let spec = spec(&description, &key)?;
    for i in &spec.inputs {
        if let Input::Blob { name, digest } = i
            && !store.contains(digest)
        {
            bail!("job {key}: input {name:?} ({digest}) is not in the cache");
        }
    }
    let threads = req
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .build()?;
    let memo = crate::artifact::Memo::default();
    let o = execute(&store, &pool, &memo, spec)?;
    Ok(json!({
        "key": key.to_hex(),
        "kind": description.kind,
        "label": description.label,
        "cache_hit": o.status == pipeline::JobStatus::CacheHit,
        "seconds": o.seconds,
        "outputs": o.outputs.iter().map(|(n, d)| (n.clone(), Value::from(d.to_hex()))).collect::<serde_json::Map<_, _>>(),
        "stats": o.stats,
    }))
}

/// Runs `spec` (a job of blobs, its inputs in `store`) through the local executor and the
/// store's action cache, as a bake runs it: outputs go to `store`, the action record last, and a
/// job the cache answers is not run again. A failed job is an error carrying its message.
pub fn execute(
    store: &cas::Store,
    pool: &rayon::ThreadPool,
    memo: &crate::artifact::Memo,
    spec: JobSpec,
) -> anyhow::Result<pipeline::JobOutcome> {
    let runner = crate::runner::JobRunner {
        store,
        pool,
        memo,
        level_dir: None,
        progress: &|_, _, _| {},
    };
    let mut graph = Graph::new();
    let id = graph.add(spec);
    let report = crate::cache::run_cached(&graph, &runner, store)?;
    report
        .jobs
        .into_iter()
        .nth(id.index())
        .context("internal: the executor reported no outcome")
}
