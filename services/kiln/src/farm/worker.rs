//! `kiln worker`: pulls jobs from the farm's queue and runs them, one at a time, as
//! `kiln job run` does.
//!
//! One loop, each step a function whose error names the step and the digest (the shape of a
//! remote-execution worker):
//!
//! ```text
//! fetch 1 message ─► already done? (completion + outputs in the CAS) ─► ack
//!                 ─► fetch description (BLAKE3 checked), rebuild the job, check its key
//!                 ─► fetch inputs (checked) into the worker's own store
//!                 ─► run (progress acks every ack_wait/4)
//!                 ─► upload outputs ─► record `done` ─► ack
//! failure         ─► record `attempt_failed` and nak, or on the last delivery `failed` and ack
//! ```
//!
//! Stdout is the worker's log, one line per event: `worker NAME ready`, then per job `start KIND
//! KEY attempt N`, and `done KIND KEY SECONDS` or `failed KIND KEY attempt N`.
//!
//! SIGTERM or Ctrl-C: no new job is fetched; the current one finishes, is reported and acked,
//! then the worker exits 0.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::Context as _;
use async_nats::jetstream::{self, AckKind};
use futures_util::StreamExt as _;
use pipeline::{Input, JobKey};

use super::{Cas, Completion, CompletionStatus, FarmOptions, JobMessage, Queue};

/// What `kiln worker` is asked.
#[derive(Debug, Clone)]
pub struct WorkerRequest {
    /// Where the farm is.
    pub farm: FarmOptions,
    /// Threads per job (default: every core).
    pub threads: Option<usize>,
    /// The worker's name in reports (default: `HOST-PID`).
    pub name: Option<String>,
    /// The worker's own store (default: a temporary folder, removed on exit).
    pub cache: Option<PathBuf>,
    /// Exit after this many jobs (tests, benchmarks).
    pub max_jobs: Option<u64>,
    /// A file written once the worker is connected and the queue's consumer exists, removed
    /// when it stops: what a readiness probe tests.
    pub ready_file: Option<PathBuf>,
}

/// Where a worker keeps blobs: a store of its own (`kiln worker`), or the daemon's own store
/// and decoded artifacts (`kiln serve --local-workers`, so nothing is copied).
#[derive(Clone)]
pub enum Storage {
    /// The request's `cache` folder or a temporary one, the CAS reached through `farm.cas`.
    Own,
    /// The daemon's store, which is also the CAS.
    Shared {
        /// The store.
        store: cas::Store,
        /// The daemon's decoded artifacts.
        memo: Arc<crate::artifact::Memo>,
    },
}

/// What the worker needs for every job.
struct Worker {
    name: String,
    queue: Queue,
    cas: Cas,
    store: cas::Store,
    pool: Arc<rayon::ThreadPool>,
    memo: Arc<crate::artifact::Memo>,
    ack_wait: Duration,
    max_deliver: i64,
}

/// Runs the worker until SIGTERM or Ctrl-C (or `max_jobs`).
pub fn run(req: &WorkerRequest) -> anyhow::Result<()> {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    let stop = Arc::new(AtomicBool::new(false));
    rt.block_on(async {
        let flag = stop.clone();
        let mut term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())?;
        tokio::spawn(async move {
            tokio::select! {
                _ = term.recv() => {}
                _ = tokio::signal::ctrl_c() => {}
            }
            flag.store(true, Ordering::SeqCst);
        });
        serve(req, Storage::Own, &stop).await
    })
}

/// Starts `count` workers inside this process on `store` (the daemon's `--local-workers`),
/// each on a thread of its own, until `stop` is set. The handles end when their workers do.
pub fn spawn_local(
    req: &WorkerRequest,
    count: usize,
    store: &cas::Store,
    memo: &Arc<crate::artifact::Memo>,
    stop: &Arc<AtomicBool>,
) -> Vec<std::thread::JoinHandle<()>> {
    (0..count)
        .map(|i| {
            let mut req = req.clone();
            req.name = Some(format!("{}-local{i}", req.name.as_deref().unwrap_or("daemon")));
            let storage = Storage::Shared {
                store: store.clone(),
                memo: memo.clone(),
            };
            let stop = stop.clone();
            std::thread::spawn(move || {
                let run = tokio::runtime::Builder::new_current_thread()
                    .enable_all()
                    .build()
                    .map_err(anyhow::Error::from)
                    .and_then(|rt| rt.block_on(serve(&req, storage, &stop)));
                if let Err(e) = run {
                    tracing::error!(worker = ?req.name, error = %format!("{e:#}"), "local worker stopped");
                }
            })
        })
        .collect()
}

fn default_name() -> String {
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|h| h.trim().to_owned())
        .unwrap_or_else(|_| "worker".to_owned());
    format!("{host}-{}", std::process::id())
}

/// Removes the ready file when the worker stops, however it stops.
struct ReadyFile(Option<PathBuf>);

impl Drop for ReadyFile {
    fn drop(&mut self) {
        if let Some(p) = &self.0 {
            let _ = std::fs::remove_file(p);
        }
    }
}

async fn serve(req: &WorkerRequest, storage: Storage, stop: &AtomicBool) -> anyhow::Result<()> {
    let name = req.name.clone().unwrap_or_else(default_name);
    let mut _tmp = None;
    let (store, cas, memo) = match storage {
        Storage::Own => {
            let dir = match &req.cache {
                Some(d) => d.clone(),
                None => {
                    let t = tempfile::tempdir()?;
                    let d = t.path().to_path_buf();
                    _tmp = Some(t);
                    d
                }
            };
            let store = cas::Store::open(&dir)
                .with_context(|| format!("cannot open the worker's store at {}", dir.display()))?;
            let cas = Cas::open(&req.farm.cas, req.farm.token_file.as_deref())?;
            (store, cas, Arc::new(crate::artifact::Memo::default()))
        }
        Storage::Shared { store, memo } => (store.clone(), Cas::Dir(store), memo),
    };
    let queue = Queue::connect(&req.farm, &format!("kiln-worker {name}")).await?;
    let consumer = queue.consumer(&req.farm.queue).await?;
    let cfg = &consumer.cached_info().config;
    let (ack_wait, max_deliver) = (cfg.ack_wait, cfg.max_deliver);
    let threads = req
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let pool = Arc::new(
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads.max(1))
            .build()?,
    );
    let worker = Worker {
        name,
        queue,
        cas,
        store,
        pool,
        memo,
        ack_wait,
        max_deliver,
    };
    let _ready = ReadyFile(req.ready_file.clone());
    if let Some(p) = &req.ready_file {
        formats::write_atomic(p, worker.name.as_bytes())
            .with_context(|| format!("cannot write the ready file {}", p.display()))?;
    }
    tracing::info!(worker = %worker.name, nats = %req.farm.nats, cas = %req.farm.cas, threads, "worker ready");
    // The line tests and scripts wait for.
    println!("worker {} ready", worker.name);
    let mut done = 0u64;
    while !stop.load(Ordering::SeqCst) && req.max_jobs.is_none_or(|m| done < m) {
        let batch = consumer
            .fetch()
            .max_messages(1)
            .expires(Duration::from_secs(1))
            .messages()
            .await;
        let mut batch = match batch {
            Ok(b) => b,
            Err(e) => {
                // The server is away (restarting): the client reconnects by itself.
                tracing::warn!(error = %e, "cannot fetch a job; retrying");
                tokio::time::sleep(Duration::from_millis(500)).await;
                continue;
            }
        };
        while let Some(msg) = batch.next().await {
            match msg {
                Ok(msg) => {
                    worker.handle(msg).await;
                    done += 1;
                }
                Err(e) => {
                    tracing::warn!(error = %e, "fetching a job");
                    tokio::time::sleep(Duration::from_millis(200)).await;
                }
            }
        }
    }
    tracing::info!(worker = %worker.name, jobs = done, "worker stopping");
    Ok(())
}

impl Worker {
    /// One delivered job, to its ack or nak. Never fails: every outcome is reported.
    async fn handle(&self, msg: jetstream::Message) {
        let attempt = msg.info().map_or(1, |i| i.delivered);
        let job: JobMessage = match serde_json::from_slice(&msg.payload) {
            Ok(j) => j,
            Err(e) => {
                // Not ours to run, ever: drop it from the queue.
                tracing::error!(error = %e, subject = %msg.subject, "not a kiln job; terminating it");
                let _ = msg.ack_with(AckKind::Term).await;
                return;
            }
        };
        let t0 = Instant::now();
        println!("start {} {} attempt {attempt}", job.kind, job.key);
        let msg = Arc::new(msg);
        // Progress acks while the job runs, so a live worker keeps its job.
        let heartbeat = {
            let msg = msg.clone();
            let every = (self.ack_wait / 4).max(Duration::from_millis(100));
            tokio::spawn(async move {
                loop {
                    tokio::time::sleep(every).await;
                    if let Err(e) = msg.ack_with(AckKind::Progress).await {
                        tracing::warn!(error = %e, "progress ack");
                    }
                }
            })
        };
        let result = self.execute(&job, attempt).await;
        heartbeat.abort();
        match result {
            Ok(c) => {
                // Outputs are in the CAS; record, then ack. A failure to record leaves the job
                // unacked: it is redelivered and answered from the CAS.
                if let Err(e) = self.queue.report(&c).await {
                    tracing::warn!(key = %job.key, error = %format!("{e:#}"), "cannot report; the job will be redelivered");
                    let _ = msg.ack_with(AckKind::Nak(None)).await;
                    return;
                }
                if let Err(e) = msg.double_ack().await {
                    tracing::warn!(key = %job.key, error = %e, "ack not confirmed; a redelivery will find the result");
                }
                println!(
                    "done {} {} {:.3}",
                    job.kind,
                    job.key,
                    t0.elapsed().as_secs_f64()
                );
            }
            Err(e) => {
                let error = format!("{e:#}");
                let last = attempt >= self.max_deliver && self.max_deliver > 0;
                tracing::warn!(worker = %self.name, key = %job.key, kind = %job.kind, attempt, last, error = %error, "job failed");
                println!("failed {} {} attempt {attempt}", job.kind, job.key);
                let status = if last {
                    CompletionStatus::Failed
                } else {
                    CompletionStatus::AttemptFailed
                };
                let c = Completion {
                    seconds: t0.elapsed().as_secs_f64(),
                    error: Some(error),
                    ..Completion::new(status, &job.key, &job.kind, &self.name, attempt)
                };
                let reported = self.queue.report(&c).await.is_ok();
                let ack = if last && reported {
                    AckKind::Ack
                } else {
                    AckKind::Nak(Some(Duration::from_millis(500)))
                };
                let _ = msg.ack_with(ack).await;
            }
        }
    }

    /// Fetch, verify, run and upload; the completion to record.
    async fn execute(&self, job: &JobMessage, attempt: i64) -> anyhow::Result<Completion> {
        let key: JobKey = job
            .key
            .parse()
            .map_err(|e| anyhow::anyhow!("{:?} is not a job key: {e}", job.key))?;
        // Already done (a worker died between reporting and acking, or the same job was
        // published again after the de-duplication window)?
        if let Some(c) = self.queue.completion(&job.key).await?
            && self.cas.has_result(&c).await?
        {
            tracing::info!(key = %job.key, "already done; acking");
            return Ok(Completion { attempt, ..c });
        }
        // Who runs it, for the coordinator's job list; a lost report loses only that.
        let running = Completion::new(
            CompletionStatus::Running,
            &job.key,
            &job.kind,
            &self.name,
            attempt,
        );
        if let Err(e) = self.queue.report(&running).await {
            tracing::warn!(key = %job.key, error = %format!("{e:#}"), "cannot report the start");
        }
        let bytes = self
            .cas
            .get(&job.description)
            .await
            .context("fetching the job description")?;
        let description: proto::JobDescription = serde_json::from_slice(&bytes)
            .with_context(|| format!("job {key}: the description is not valid JSON"))?;
        let spec = crate::job::spec(&description, &key)?;
        for i in &spec.inputs {
            if let Input::Blob { name, digest } = i {
                self.cas
                    .download_into(&self.store, digest)
                    .await
                    .with_context(|| format!("job {key}: fetching input {name:?}"))?;
            }
        }
        let (store, pool, memo) = (self.store.clone(), self.pool.clone(), self.memo.clone());
        let outcome =
            tokio::task::spawn_blocking(move || crate::job::execute(&store, &pool, &memo, spec))
                .await
                .context("internal: the job's thread panicked")??;
        for (name, d) in &outcome.outputs {
            self.cas
                .upload_from(&self.store, d)
                .await
                .with_context(|| format!("job {key}: uploading output {name:?}"))?;
        }
        Ok(Completion {
            outputs: outcome.outputs,
            stats: outcome.stats,
            seconds: outcome.seconds,
            ..Completion::new(
                CompletionStatus::Done,
                &job.key,
                &job.kind,
                &self.name,
                attempt,
            )
        })
    }
}
