//! The coordinator of a farm build (`kiln bake --farm`): the level is planned and its front
//! jobs run locally (`Level::load`), then the rest of the graph runs through the local executor
//! with [`FarmRunner`] in place of the local runner: each ready job (its inputs complete) is
//! uploaded and published instead of run, and its thread waits for the job's completion.
//!
//! So scheduling, cache lookups and the report are the local bake's, job for job: a job the
//! local store answers is neither sent nor run, and the manifest and layers come out of the same
//! code ([`crate::bake::run_plan`]) with the same digests.
//!
//! ```text
//! ready job ─► record its description locally (so `kiln job run` works here too)
//!           ─► PUT description + inputs to the CAS (HEAD first; each digest once per build)
//!           ─► completion already `done` with outputs in the CAS? use it
//!           ─► else publish kiln.jobs.<kind>, Nats-Msg-Id = key
//!           ─► wait for kiln-results[key] (one KV watcher feeds every waiting thread)
//!              done   ─► GET outputs (checked) into the local store ─► result (action record)
//!              failed ─► the job fails with the worker's error
//! MAX_DELIVERIES advisory for a job's sequence ─► fail it with the last error seen; delete the
//!              message (a work queue keeps it after its last delivery)
//! ```

use std::collections::{BTreeMap, BTreeSet};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use anyhow::Context as _;
use async_nats::jetstream;
use cas::Digest;
use futures_util::StreamExt as _;
use pipeline::{JobContext, JobError, JobResult, JobSpec};

use super::{CONSUMER, Cas, Completion, CompletionStatus, FarmOptions, JobMessage, Queue, STREAM};

/// Jobs in flight at once (threads of the local executor, each waiting on one job).
pub const IN_FLIGHT: usize = 256;

/// What the threads waiting on jobs share.
#[derive(Default)]
struct Board {
    /// Final completions (done or failed), by key.
    finished: BTreeMap<String, Completion>,
    /// The last failed attempt's error, by key.
    last_error: BTreeMap<String, String>,
    /// Stream sequence of each published job.
    by_sequence: BTreeMap<u64, String>,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// Per-worker totals of one build.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct WorkerTotals {
    /// Jobs the worker reported done.
    pub jobs: u64,
    /// Their seconds on the worker.
    pub seconds: f64,
}

/// A [`pipeline::Runner`] that sends every job to the farm.
pub struct FarmRunner<'a> {
    rt: &'a tokio::runtime::Runtime,
    queue: Arc<Queue>,
    cas: Cas,
    store: &'a cas::Store,
    board: Arc<(Mutex<Board>, Condvar)>,
    uploaded: Mutex<BTreeSet<Digest>>,
    /// What the workers did, by worker name.
    pub workers: Mutex<BTreeMap<String, WorkerTotals>>,
    /// Jobs published (not answered by a completion already recorded).
    pub published: Mutex<u64>,
    /// Called after every finished job.
    pub on_finished: &'a (dyn Fn() + Sync),
    tasks: Vec<tokio::task::JoinHandle<()>>,
}

impl<'a> FarmRunner<'a> {
    /// Connects, and starts following completions and max-deliveries advisories.
    pub fn connect(
        rt: &'a tokio::runtime::Runtime,
        opts: &FarmOptions,
        store: &'a cas::Store,
        on_finished: &'a (dyn Fn() + Sync),
    ) -> anyhow::Result<FarmRunner<'a>> {
        let cas = Cas::open(&opts.cas, opts.token_file.as_deref())?;
        let board: Arc<(Mutex<Board>, Condvar)> = Arc::default();
        let (queue, tasks) = rt.block_on(async {
            let queue = Arc::new(Queue::connect(opts, "kiln bake --farm").await?);
            // The consumer exists before the first publish, with this build's settings.
            queue.consumer(&opts.queue).await?;
            let mut watch = queue
                .results
                .watch_all()
                .await
                .context("cannot watch the results bucket")?;
            let b = board.clone();
            let watcher = tokio::spawn(async move {
                while let Some(entry) = watch.next().await {
                    let Ok(entry) = entry else { continue };
                    if entry.operation != jetstream::kv::Operation::Put {
                        continue;
                    }
                    let Ok(c) = serde_json::from_slice::<Completion>(&entry.value) else {
                        continue;
                    };
                    let (m, cv) = &*b;
                    let mut board = lock(m);
                    match c.status {
                        CompletionStatus::AttemptFailed => {
                            if let Some(e) = &c.error {
                                board.last_error.insert(c.key.clone(), e.clone());
                            }
                        }
                        CompletionStatus::Done | CompletionStatus::Failed => {
                            board.finished.insert(c.key.clone(), c);
                        }
                    }
                    cv.notify_all();
                }
            });
            let mut advisories = queue
                .client
                .subscribe(format!(
                    "$JS.EVENT.ADVISORY.CONSUMER.MAX_DELIVERIES.{STREAM}.{CONSUMER}"
                ))
                .await
                .context("cannot follow the queue's advisories")?;
            let b = board.clone();
            let q = queue.clone();
            let advisor = tokio::spawn(async move {
                while let Some(m) = advisories.next().await {
                    let Ok(v) = serde_json::from_slice::<serde_json::Value>(&m.payload) else {
                        continue;
                    };
                    let Some(seq) = v["stream_seq"].as_u64() else {
                        continue;
                    };
                    let deliveries = v["deliveries"].as_u64().unwrap_or(0);
                    let key = {
                        let (m, cv) = &*b;
                        let mut board = lock(m);
                        let Some(key) = board.by_sequence.get(&seq).cloned() else {
                            continue;
                        };
                        if board.finished.contains_key(&key) {
                            continue;
                        }
                        let last = board.last_error.get(&key).cloned().unwrap_or_else(|| {
                            "no worker reported (each delivery's worker died or hung)".to_owned()
                        });
                        board.finished.insert(
                            key.clone(),
                            Completion {
                                status: CompletionStatus::Failed,
                                key: key.clone(),
                                worker: String::new(),
                                attempt: deliveries as i64,
                                outputs: Default::default(),
                                stats: Default::default(),
                                seconds: 0.0,
                                error: Some(format!(
                                    "gave up after {deliveries} deliveries; last error: {last}"
                                )),
                            },
                        );
                        cv.notify_all();
                        key
                    };
                    // A work queue keeps the message after its last delivery.
                    if let Err(e) = q.stream.delete_message(seq).await {
                        tracing::warn!(key = %key, seq, error = %e, "cannot delete an undeliverable job");
                    }
                }
            });
            anyhow::Ok((queue, vec![watcher, advisor]))
        })?;
        Ok(FarmRunner {
            rt,
            queue,
            cas,
            store,
            board,
            uploaded: Mutex::default(),
            workers: Mutex::default(),
            published: Mutex::new(0),
            on_finished,
            tasks,
        })
    }

    /// Upload what the job needs, then publish it unless its completion is recorded.
    async fn submit(
        &self,
        job: &JobSpec,
        inputs: &BTreeMap<String, Digest>,
        key: &pipeline::JobKey,
    ) -> anyhow::Result<Option<Completion>> {
        let hex = key.to_hex();
        crate::job::record(self.store, job, inputs, key)?;
        let description = serde_json::to_vec(&crate::job::describe(job, inputs, key)?)?;
        let description_digest = Digest::of(&description);
        if !lock(&self.uploaded).contains(&description_digest) {
            if !self.cas.contains(&description_digest).await? {
                self.cas
                    .put(&description_digest, description)
                    .await
                    .context("uploading the job description")?;
            }
            lock(&self.uploaded).insert(description_digest);
        }
        for (name, d) in inputs {
            if lock(&self.uploaded).contains(d) {
                continue;
            }
            self.cas
                .upload_from(self.store, d)
                .await
                .with_context(|| format!("uploading input {name:?}"))?;
            lock(&self.uploaded).insert(*d);
        }
        let mut message_id = hex.clone();
        if let Some(c) = self.queue.completion(&hex).await? {
            match c.status {
                CompletionStatus::Done => {
                    let mut all = true;
                    for d in c.outputs.values() {
                        all &= self.cas.contains(d).await?;
                    }
                    if all {
                        return Ok(Some(c));
                    }
                }
                // A failure of an earlier build: this build tries again, under a message id
                // of its own (the server would drop the key's within its de-dup window).
                CompletionStatus::Failed | CompletionStatus::AttemptFailed => {
                    self.queue.results.delete(&hex).await.ok();
                    let now = std::time::SystemTime::now()
                        .duration_since(std::time::UNIX_EPOCH)
                        .map_or(0, |d| d.as_millis());
                    message_id = format!("{hex}.retry.{now}");
                }
            }
        }
        lock(&self.board.0).finished.remove(&hex);
        let message = JobMessage {
            key: hex.clone(),
            kind: job.kind.as_str().to_owned(),
            label: job.label.clone(),
            description: description_digest,
        };
        let ack = self
            .queue
            .js
            .send_publish(
                super::subject(job.kind.as_str()),
                jetstream::message::PublishMessage::build()
                    .payload(serde_json::to_vec(&message)?.into())
                    .message_id(&message_id),
            )
            .await
            .context("publishing the job")?
            .await
            .context("the job stream did not confirm the publish")?;
        lock(&self.board.0).by_sequence.insert(ack.sequence, hex);
        *lock(&self.published) += 1;
        Ok(None)
    }

    /// Blocks until `key` is finished (or the run is cancelled).
    fn wait(&self, key: &str, ctx: &JobContext<'_>) -> Result<Completion, JobError> {
        let (m, cv) = &*self.board;
        let mut board = lock(m);
        loop {
            if let Some(c) = board.finished.get(key) {
                return Ok(c.clone());
            }
            if ctx.is_cancelled() {
                return Err(JobError::cancelled());
            }
            board = cv
                .wait_timeout(board, Duration::from_millis(250))
                .unwrap_or_else(|e| e.into_inner())
                .0;
        }
    }

    fn run_job(
        &self,
        job: &JobSpec,
        inputs: &BTreeMap<String, Digest>,
        ctx: &JobContext<'_>,
    ) -> Result<JobResult, JobError> {
        let key = ctx.key();
        let hex = key.to_hex();
        let fail = |e: anyhow::Error| JobError::failed(format!("farm: {e:#}"));
        let known = self
            .rt
            .block_on(self.submit(job, inputs, &key))
            .map_err(fail)?;
        let c = match known {
            Some(c) => c,
            None => self.wait(&hex, ctx)?,
        };
        if c.status != CompletionStatus::Done {
            return Err(JobError::failed(format!(
                "on worker {:?} (attempt {}): {}",
                c.worker,
                c.attempt,
                c.error.as_deref().unwrap_or("no error given")
            )));
        }
        for (name, d) in &c.outputs {
            self.rt
                .block_on(self.cas.download_into(self.store, d))
                .with_context(|| format!("fetching output {name:?}"))
                .map_err(fail)?;
        }
        if !c.worker.is_empty() {
            let mut w = lock(&self.workers);
            let t = w.entry(c.worker.clone()).or_default();
            t.jobs += 1;
            t.seconds += c.seconds;
        }
        (self.on_finished)();
        Ok(JobResult {
            outputs: c.outputs,
            stats: c.stats,
            seconds: c.seconds,
        })
    }
}

impl Drop for FarmRunner<'_> {
    fn drop(&mut self) {
        for t in &self.tasks {
            t.abort();
        }
    }
}

impl pipeline::Runner for FarmRunner<'_> {
    fn run(
        &self,
        job: &JobSpec,
        inputs: &BTreeMap<String, Digest>,
        ctx: &JobContext<'_>,
    ) -> Result<JobResult, JobError> {
        self.run_job(job, inputs, ctx)
    }
}

/// What a farm build did besides its manifest.
#[derive(Debug, Clone, serde::Serialize)]
pub struct FarmSummary {
    /// Jobs of the graph.
    pub jobs: usize,
    /// Jobs answered by the local store.
    pub cache_hits: usize,
    /// Jobs run on the farm (or answered by a completion recorded there).
    pub farm_jobs: usize,
    /// Jobs published to the queue.
    pub published: u64,
    /// By worker.
    pub workers: BTreeMap<String, WorkerTotals>,
    /// Wall seconds of the graph's run.
    pub seconds: f64,
}

/// Runs a loaded level's graph on the farm: the manifest (as [`crate::bake::run_level`] gives
/// it) and what the farm did.
pub fn run_level(
    level: &crate::level::Level,
    store: &cas::Store,
    opts: &FarmOptions,
    progress: bool,
    t0: Instant,
) -> anyhow::Result<(proto::Manifest, FarmSummary)> {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    let plan = crate::plan::plan(level);
    let bar = crate::progress::Bar::new(progress, plan.graph.len() as u64, "farm jobs");
    let finished = std::sync::atomic::AtomicU64::new(0);
    let on_finished = || {
        let n = finished.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        bar.set(n);
    };
    let runner = FarmRunner::connect(&rt, opts, store, &on_finished)?;
    let t = Instant::now();
    let (manifest, report) = crate::bake::run_plan(
        level,
        store,
        &plan,
        &pipeline::LocalExecutor::new(IN_FLIGHT),
        &runner,
        &pipeline::RunControl::new(),
        &pipeline::NoEvents,
        t0,
    )?;
    bar.finish();
    let summary = FarmSummary {
        jobs: report.jobs.len(),
        cache_hits: report.cache_hits,
        farm_jobs: report.executed,
        published: *lock(&runner.published),
        workers: lock(&runner.workers).clone(),
        seconds: t.elapsed().as_secs_f64(),
    };
    Ok((manifest, summary))
}
