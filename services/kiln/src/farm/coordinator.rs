//! The coordinator of farm builds: [`Farm`] is one connection to the queue and the CAS,
//! shared by every build of a process (`kiln bake --farm` makes one for its build; `kiln
//! serve --farm` one for the daemon's life), and [`FarmRunner`] is a build's
//! [`pipeline::Runner`] on it. The level is planned and its front jobs run locally
//! (`Level::load`), then the rest of the graph runs through the local executor with the farm
//! runner in place of the local one: each ready job (its inputs complete) is uploaded and
//! published instead of run, and its thread waits for the job's completion.
//!
//! So scheduling, cache lookups and the report are the local bake's, job for job: a job the
//! local store answers is neither sent nor run, and the manifest and layers come out of the same
//! code ([`crate::bake::run_plan`]) with the same digests.
//!
//! ```text
//! ready job ─► record its description locally (so `kiln job run` works here too)
//!           ─► PUT description + inputs to the CAS (HEAD first; each digest once per process)
//!           ─► completion already `done` with outputs in the CAS? use it
//!           ─► else publish kiln.jobs.<kind>, Nats-Msg-Id = key; a duplicate whose message
//!              is gone (withdrawn, purged) and not done is published again under a fresh id
//!           ─► wait for kiln-results[key] (one KV watcher feeds every waiting thread; each
//!              also reads its key every few seconds, so a watch lost in a server restart
//!              loses no completion)
//!              running ─► the job event `assigned` names the worker
//!              done    ─► GET outputs (checked) into the local store ─► result (action record)
//!              failed  ─► the job fails with the worker's error
//!              cancelled build ─► the last build waiting on the key withdraws its message
//! MAX_DELIVERIES advisory for a job's sequence ─► fail it with the last error seen; delete the
//!              message (a work queue keeps it after its last delivery)
//! ```

use std::collections::{BTreeMap, BTreeSet};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use anyhow::Context as _;
use async_nats::jetstream;
use cas::Digest;
use futures_util::StreamExt as _;
use pipeline::{JobContext, JobError, JobResult, JobSpec};

use super::{
    CONSUMER, Cas, Completion, CompletionStatus, FarmOptions, JobMessage, Queue, STREAM,
    SUBJECT_PREFIX,
};

/// Jobs in flight at once per build (threads of the local executor, each waiting on one job).
pub const IN_FLIGHT: usize = 256;

/// How often a waiting job reads its completion itself, besides the watcher.
const POLL: Duration = Duration::from_secs(5);

/// How long jobs may wait with nothing published and no worker reporting before the farm
/// warns (once per period) that no worker seems to be up.
const STALL: Duration = Duration::from_secs(60);

/// How long a publish is retried while the server is away (restarting).
const PUBLISH_PATIENCE: Duration = Duration::from_secs(120);

/// A key this process waits on.
#[derive(Default)]
struct Waited {
    /// Builds waiting on it.
    waiters: usize,
    /// Stream sequence of its message, once published.
    sequence: Option<u64>,
    /// The worker running it and the delivery, from its `running` entry.
    running: Option<(String, i64)>,
    /// The last failed attempt's error.
    last_error: Option<String>,
    /// Its final completion (done or failed).
    finished: Option<Completion>,
}

/// Counters over every completion the watcher saw since the process connected (all
/// coordinators' jobs): the farm's metrics.
#[derive(Debug, Clone, Default)]
pub struct FarmTotals {
    /// Per worker: jobs done and their seconds.
    pub workers: BTreeMap<String, WorkerTotals>,
    /// Per kind: deliveries after the first (a worker died, hung or failed the job).
    pub redeliveries: BTreeMap<String, u64>,
    /// Per kind: failed attempts.
    pub attempt_failures: BTreeMap<String, u64>,
    /// Per kind: jobs failed for good.
    pub failures: BTreeMap<String, u64>,
}

/// What the threads waiting on jobs share.
#[derive(Default)]
struct Board {
    waited: BTreeMap<String, Waited>,
    totals: FarmTotals,
    /// When a job was last published or a completion entry last seen.
    last_news: Option<Instant>,
}

impl Board {
    /// One more build waits on `key`.
    fn wait_on(&mut self, key: &str) {
        self.waited.entry(key.to_owned()).or_default().waiters += 1;
    }

    /// One build less waits on `key`; once none does, forgets it and returns what it was.
    fn release(&mut self, key: &str) -> Option<Waited> {
        let w = self.waited.get_mut(key)?;
        w.waiters = w.waiters.saturating_sub(1);
        if w.waiters > 0 {
            return None;
        }
        self.waited.remove(key)
    }

    /// Takes in a completion entry.
    fn record(&mut self, c: Completion) {
        self.last_news = Some(Instant::now());
        let kind = if c.kind.is_empty() {
            "unknown".to_owned()
        } else {
            c.kind.clone()
        };
        let t = &mut self.totals;
        match c.status {
            CompletionStatus::Running if c.attempt > 1 => {
                *t.redeliveries.entry(kind).or_default() += 1;
            }
            CompletionStatus::Running => {}
            CompletionStatus::AttemptFailed => *t.attempt_failures.entry(kind).or_default() += 1,
            CompletionStatus::Failed => {
                *t.attempt_failures.entry(kind.clone()).or_default() += 1;
                *t.failures.entry(kind).or_default() += 1;
            }
            CompletionStatus::Done => {
                if !c.worker.is_empty() {
                    t.workers
                        .entry(c.worker.clone())
                        .or_default()
                        .count(c.seconds);
                }
            }
        }
        let Some(w) = self.waited.get_mut(&c.key) else {
            return;
        };
        match c.status {
            CompletionStatus::Running => w.running = Some((c.worker.clone(), c.attempt)),
            CompletionStatus::AttemptFailed => w.last_error = c.error.clone(),
            CompletionStatus::Done | CompletionStatus::Failed => w.finished = Some(c),
        }
    }
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// Per-worker totals.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct WorkerTotals {
    /// Jobs the worker reported done.
    pub jobs: u64,
    /// Their seconds on the worker.
    pub seconds: f64,
}

impl WorkerTotals {
    /// One more job of `seconds`.
    pub fn count(&mut self, seconds: f64) {
        self.jobs += 1;
        self.seconds += seconds;
    }

    /// Adds `other`'s jobs and seconds.
    pub fn add(&mut self, other: &WorkerTotals) {
        self.jobs += other.jobs;
        self.seconds += other.seconds;
    }
}

/// One process's connection to the farm: the queue, the CAS, the completions it follows.
pub struct Farm {
    rt: Option<tokio::runtime::Runtime>,
    queue: Arc<Queue>,
    cas: Cas,
    board: Arc<(Mutex<Board>, Condvar)>,
    /// Digests known to be in the CAS.
    uploaded: Mutex<BTreeSet<Digest>>,
    tasks: Vec<tokio::task::JoinHandle<()>>,
}

impl Farm {
    /// Connects to the queue of `opts` (creating the stream, bucket and consumer if missing),
    /// with `cas` as the farm's store, and starts following completions and max-deliveries
    /// advisories. `name` is the connection's name on the server.
    pub fn connect(opts: &FarmOptions, cas: Cas, name: &str) -> anyhow::Result<Farm> {
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .thread_name("kiln-farm")
            .enable_all()
            .build()?;
        let board: Arc<(Mutex<Board>, Condvar)> = Arc::default();
        let (queue, tasks) = rt.block_on(async {
            let queue = Arc::new(Queue::connect(opts, name).await?);
            // The consumer exists before the first publish, with these settings.
            queue.consumer(&opts.queue).await?;
            let watcher = tokio::spawn(watch_results(queue.clone(), board.clone()));
            let stalls = tokio::spawn(warn_of_stalls(queue.clone(), board.clone()));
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
                    if let Some(key) = give_up(&b, seq, deliveries) {
                        // A work queue keeps the message after its last delivery.
                        if let Err(e) = q.stream.delete_message(seq).await {
                            tracing::warn!(key = %key, seq, error = %e, "cannot delete an undeliverable job");
                        }
                    }
                }
            });
            anyhow::Ok((queue, vec![watcher, stalls, advisor]))
        })?;
        Ok(Farm {
            rt: Some(rt),
            queue,
            cas,
            board,
            uploaded: Mutex::default(),
            tasks,
        })
    }

    /// [`Farm::connect`] for `kiln bake --farm`: the CAS is the one `opts` names.
    pub fn for_bake(opts: &FarmOptions) -> anyhow::Result<Farm> {
        let cas = Cas::open(&opts.cas, opts.token_file.as_deref())?;
        Farm::connect(opts, cas, "kiln bake --farm")
    }

    fn block_on<F: std::future::Future>(&self, f: F) -> F::Output {
        self.rt
            .as_ref()
            .expect("the runtime lives as long as the farm")
            .block_on(f)
    }

    /// The farm's metrics in Prometheus text: the queue (from the server), this process's
    /// jobs in flight by worker, and the counters of every completion seen.
    pub fn metrics(&self) -> String {
        use std::fmt::Write as _;
        let (by_subject, consumer) = self.block_on(async {
            let mut by_subject = BTreeMap::new();
            let stream = self.queue.stream.clone();
            if let Ok(mut info) = stream
                .info_with_subjects(format!("{SUBJECT_PREFIX}.>"))
                .await
            {
                while let Some(Ok((subject, n))) = info.next().await {
                    let kind = subject
                        .strip_prefix(&format!("{SUBJECT_PREFIX}."))
                        .unwrap_or(&subject)
                        .to_owned();
                    by_subject.insert(kind, n as u64);
                }
            }
            (by_subject, self.queue.consumer_info().await)
        });
        let (in_flight, totals) = {
            let board = lock(&self.board.0);
            let mut in_flight: BTreeMap<String, u64> = BTreeMap::new();
            for w in board.waited.values() {
                if let (Some((worker, _)), None) = (&w.running, &w.finished) {
                    *in_flight.entry(worker.clone()).or_default() += 1;
                }
            }
            (in_flight, board.totals.clone())
        };
        let mut t = String::new();
        // One metric family: its help, type and samples (labelled by `label` unless empty).
        let mut family =
            |name: &str, kind: &str, help: &str, label: &str, rows: Vec<(String, String)>| {
                let _ = writeln!(t, "# HELP {name} {help}\n# TYPE {name} {kind}");
                for (l, v) in rows {
                    let _ = match label {
                        "" => writeln!(t, "{name} {v}"),
                        _ => writeln!(
                            t,
                            "{name}{{{label}=\"{}\"}} {v}",
                            daemon::prometheus_escape(&l)
                        ),
                    };
                }
            };
        let rows = |m: &BTreeMap<String, u64>| -> Vec<(String, String)> {
            m.iter().map(|(k, n)| (k.clone(), n.to_string())).collect()
        };
        family(
            "kiln_farm_queue_jobs",
            "gauge",
            "Jobs in the farm's queue (waiting or being run), by kind.",
            "kind",
            rows(&by_subject),
        );
        if let Some(c) = consumer {
            for (name, help, v) in [
                (
                    "kiln_farm_jobs_pending",
                    "Jobs not yet delivered to a worker.",
                    c.num_pending,
                ),
                (
                    "kiln_farm_jobs_unacked",
                    "Jobs delivered to a worker and not yet acknowledged.",
                    c.num_ack_pending as u64,
                ),
                (
                    "kiln_farm_jobs_redelivered_pending",
                    "Jobs in the queue delivered more than once.",
                    c.num_redelivered as u64,
                ),
                (
                    "kiln_farm_idle_workers",
                    "Workers waiting for a job (pull requests open on the consumer).",
                    c.num_waiting as u64,
                ),
            ] {
                family(
                    name,
                    "gauge",
                    help,
                    "",
                    vec![(String::new(), v.to_string())],
                );
            }
        }
        family(
            "kiln_farm_jobs_in_flight",
            "gauge",
            "This daemon's jobs running on the farm, by worker.",
            "worker",
            rows(&in_flight),
        );
        let per_worker = |f: fn(&WorkerTotals) -> String| -> Vec<(String, String)> {
            totals
                .workers
                .iter()
                .map(|(w, x)| (w.clone(), f(x)))
                .collect()
        };
        family(
            "kiln_farm_worker_jobs_total",
            "counter",
            "Jobs done, by worker.",
            "worker",
            per_worker(|x| x.jobs.to_string()),
        );
        family(
            "kiln_farm_worker_seconds_total",
            "counter",
            "Seconds of the jobs done, by worker.",
            "worker",
            per_worker(|x| x.seconds.to_string()),
        );
        for (name, help, map) in [
            (
                "kiln_farm_redeliveries_total",
                "Deliveries after a job's first, by kind.",
                &totals.redeliveries,
            ),
            (
                "kiln_farm_attempt_failures_total",
                "Failed attempts, by kind.",
                &totals.attempt_failures,
            ),
            (
                "kiln_farm_failures_total",
                "Jobs failed for good (after max_deliver), by kind.",
                &totals.failures,
            ),
        ] {
            family(name, "counter", help, "kind", rows(map));
        }
        t
    }

    /// Uploads what the job needs (its description, recorded in `store`, and its inputs), then
    /// publishes it unless its completion is recorded (returned then). The caller waits on
    /// the key from before this call, so no completion the watcher sees is lost.
    async fn submit(
        &self,
        store: &cas::Store,
        job: &JobSpec,
        inputs: &BTreeMap<String, Digest>,
        key: &pipeline::JobKey,
    ) -> anyhow::Result<Option<Completion>> {
        let hex = key.to_hex();
        let description_digest = crate::job::record(store, job, inputs, key)?;
        let needed = std::iter::once(("the job description", &description_digest))
            .chain(inputs.iter().map(|(name, d)| (name.as_str(), d)));
        for (name, d) in needed {
            if lock(&self.uploaded).contains(d) {
                continue;
            }
            self.cas
                .upload_from(store, d)
                .await
                .with_context(|| format!("uploading {name:?}"))?;
            lock(&self.uploaded).insert(*d);
        }
        let mut fresh_id = false;
        if let Some(c) = self.queue.completion(&hex).await? {
            match c.status {
                CompletionStatus::Done => {
                    if self.cas.has_result(&c).await? {
                        return Ok(Some(c));
                    }
                }
                // A failure of an earlier build: this build tries again, under a message id
                // of its own (the server would drop the key's within its de-dup window).
                CompletionStatus::Failed | CompletionStatus::AttemptFailed => {
                    self.queue.results.delete(&hex).await.ok();
                    fresh_id = true;
                }
                CompletionStatus::Running => {}
            }
        }
        let message = JobMessage {
            key: hex.clone(),
            kind: job.kind.as_str().to_owned(),
            label: job.label.clone(),
            description: description_digest,
        };
        let payload = serde_json::to_vec(&message)?;
        let mut ack = self.publish(job, &hex, &payload, fresh_id).await?;
        if ack.duplicate && !fresh_id {
            // The key's message of an earlier publish: still queued or running, done since, or
            // gone (a cancelled build withdrew it, or the stream lost it) and to be sent again.
            if let Some(c) = self.queue.completion(&hex).await?
                && self.cas.has_result(&c).await?
            {
                return Ok(Some(c));
            }
            if self
                .queue
                .stream
                .get_raw_message(ack.sequence)
                .await
                .is_err()
            {
                ack = self.publish(job, &hex, &payload, true).await?;
            }
        }
        let mut board = lock(&self.board.0);
        board.last_news = Some(Instant::now());
        if let Some(w) = board.waited.get_mut(&hex) {
            w.sequence = Some(ack.sequence);
        }
        Ok(None)
    }

    /// Publishes the job, under its key as message id or a fresh one, retrying while the
    /// server is away for up to [`PUBLISH_PATIENCE`].
    async fn publish(
        &self,
        job: &JobSpec,
        hex: &str,
        payload: &[u8],
        fresh_id: bool,
    ) -> anyhow::Result<jetstream::publish::PublishAck> {
        let id = if fresh_id {
            let now = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_nanos());
            format!("{hex}.retry.{now}")
        } else {
            hex.to_owned()
        };
        let t0 = Instant::now();
        loop {
            let sent = async {
                self.queue
                    .js
                    .send_publish(
                        super::subject(job.kind.as_str()),
                        jetstream::message::PublishMessage::build()
                            .payload(payload.to_vec().into())
                            .message_id(&id),
                    )
                    .await
                    .context("publishing the job")?
                    .await
                    .context("the job stream did not confirm the publish")
            }
            .await;
            match sent {
                Ok(ack) => return Ok(ack),
                Err(e) if t0.elapsed() < PUBLISH_PATIENCE => {
                    tracing::warn!(key = %hex, error = %format!("{e:#}"), "cannot publish; retrying");
                    tokio::time::sleep(Duration::from_secs(1)).await;
                }
                Err(e) => return Err(e),
            }
        }
    }

    /// Blocks until `key` is finished (or the build is cancelled: then the wait is released,
    /// and the last build waiting on the key withdraws its message from the queue).
    fn wait(&self, key: &str, ctx: &JobContext<'_>) -> Result<Completion, JobError> {
        let (m, cv) = &*self.board;
        let mut seen: Option<(String, i64)> = None;
        let mut polled = Instant::now();
        let mut board = lock(m);
        loop {
            let Some(w) = board.waited.get(key) else {
                return Err(JobError::failed(
                    "internal: the farm forgot a job it waits on",
                ));
            };
            if let Some(c) = &w.finished {
                let c = c.clone();
                board.release(key);
                return Ok(c);
            }
            if w.running != seen {
                seen = w.running.clone();
                if let Some((worker, _)) = &seen {
                    ctx.assigned(worker);
                }
            }
            if ctx.is_cancelled() {
                let withdrawn = board.release(key).and_then(|w| w.sequence);
                drop(board);
                if let Some(seq) = withdrawn {
                    // Still queued or running for nobody: take it off the queue. A worker
                    // running it finishes it (its result is cached under the key).
                    let _ = self.block_on(self.queue.stream.delete_message(seq));
                }
                return Err(JobError::cancelled());
            }
            if polled.elapsed() >= POLL {
                // The watcher may have missed it (a server restart ends a watch).
                drop(board);
                let c = self.block_on(self.queue.completion(key)).ok().flatten();
                board = lock(m);
                polled = Instant::now();
                if let Some(c) = c
                    && matches!(c.status, CompletionStatus::Done | CompletionStatus::Failed)
                    && let Some(w) = board.waited.get_mut(key)
                {
                    // Not `record`: the counters are the watcher's, which may have seen it.
                    w.finished.get_or_insert(c);
                }
                continue;
            }
            board = cv
                .wait_timeout(board, Duration::from_millis(250))
                .unwrap_or_else(|e| e.into_inner())
                .0;
        }
    }
}

/// Feeds every completion entry to the board, watching again when the watch ends.
async fn watch_results(queue: Arc<Queue>, board: Arc<(Mutex<Board>, Condvar)>) {
    loop {
        match queue.results.watch_all().await {
            Ok(mut watch) => {
                while let Some(entry) = watch.next().await {
                    let Ok(entry) = entry else { continue };
                    if entry.operation != jetstream::kv::Operation::Put {
                        continue;
                    }
                    let Ok(c) = serde_json::from_slice::<Completion>(&entry.value) else {
                        continue;
                    };
                    let (m, cv) = &*board;
                    lock(m).record(c);
                    cv.notify_all();
                }
                tracing::warn!("the results watch ended; watching again");
            }
            Err(e) => tracing::warn!(error = %e, "cannot watch the results bucket; retrying"),
        }
        tokio::time::sleep(Duration::from_secs(1)).await;
    }
}

/// Warns, once per [`STALL`], while jobs wait and for a whole period nothing was published
/// and no worker reported: the usual cause is that no worker is up.
async fn warn_of_stalls(queue: Arc<Queue>, board: Arc<(Mutex<Board>, Condvar)>) {
    let mut every = tokio::time::interval(STALL);
    every.tick().await;
    loop {
        every.tick().await;
        let waiting = {
            let b = lock(&board.0);
            let quiet = b.last_news.is_none_or(|t| t.elapsed() >= STALL);
            let waiting = b.waited.values().filter(|w| w.finished.is_none()).count();
            if !quiet || waiting == 0 {
                continue;
            }
            waiting
        };
        let idle = queue.consumer_info().await.map_or(0, |i| i.num_waiting);
        tracing::warn!(
            jobs = waiting,
            idle_workers = idle,
            "{waiting} farm jobs wait and no worker reported for {} s: is a `kiln worker` running against this NATS server?",
            STALL.as_secs()
        );
    }
}

/// The max-deliveries advisory for stream sequence `seq`: fails its job (if this process waits
/// on it and it is not finished) with the last error seen. The job's key when it did.
fn give_up(board: &(Mutex<Board>, Condvar), seq: u64, deliveries: u64) -> Option<String> {
    let (m, cv) = board;
    let mut board = lock(m);
    let (key, w) = board
        .waited
        .iter_mut()
        .find(|(_, w)| w.sequence == Some(seq) && w.finished.is_none())?;
    let key = key.clone();
    let last = w
        .last_error
        .clone()
        .unwrap_or_else(|| "no worker reported (each delivery's worker died or hung)".to_owned());
    w.finished = Some(Completion {
        error: Some(format!(
            "gave up after {deliveries} deliveries; last error: {last}"
        )),
        ..Completion::new(CompletionStatus::Failed, &key, "", "", deliveries as i64)
    });
    cv.notify_all();
    Some(key)
}

impl std::fmt::Debug for Farm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Farm").finish_non_exhaustive()
    }
}

impl Drop for Farm {
    fn drop(&mut self) {
        for t in &self.tasks {
            t.abort();
        }
        // A runtime may not be dropped where blocking is not allowed (the daemon's async
        // threads may drop the last reference).
        if let Some(rt) = self.rt.take() {
            rt.shutdown_background();
        }
    }
}

/// A build's [`pipeline::Runner`] on a [`Farm`]: every job goes to the farm.
pub struct FarmRunner<'a> {
    farm: &'a Farm,
    store: &'a cas::Store,
    /// What the workers did for this build, by worker name.
    pub workers: Mutex<BTreeMap<String, WorkerTotals>>,
    /// Jobs published (not answered by a completion already recorded).
    pub published: AtomicU64,
    /// Called after every finished job.
    pub on_finished: &'a (dyn Fn() + Sync),
}

impl<'a> FarmRunner<'a> {
    /// A build on `farm` whose local store is `store`.
    pub fn new(farm: &'a Farm, store: &'a cas::Store, on_finished: &'a (dyn Fn() + Sync)) -> Self {
        FarmRunner {
            farm,
            store,
            workers: Mutex::default(),
            published: AtomicU64::new(0),
            on_finished,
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
        // Waiting from before the submit, so no completion the watcher sees is lost; every
        // path below releases this wait once (`wait` releases its own).
        lock(&self.farm.board.0).wait_on(&hex);
        let submitted = self
            .farm
            .block_on(self.farm.submit(self.store, job, inputs, &key));
        let c = match submitted {
            Ok(Some(c)) => {
                lock(&self.farm.board.0).release(&hex);
                c
            }
            Ok(None) => {
                self.published.fetch_add(1, Ordering::Relaxed);
                self.farm.wait(&hex, ctx)?
            }
            Err(e) => {
                lock(&self.farm.board.0).release(&hex);
                return Err(fail(e));
            }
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
            self.farm
                .block_on(self.farm.cas.download_into(self.store, d))
                .with_context(|| format!("fetching output {name:?}"))
                .map_err(fail)?;
        }
        if !c.worker.is_empty() {
            lock(&self.workers)
                .entry(c.worker.clone())
                .or_default()
                .count(c.seconds);
        }
        (self.on_finished)();
        Ok(JobResult {
            outputs: c.outputs,
            stats: c.stats,
            seconds: c.seconds,
        })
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
