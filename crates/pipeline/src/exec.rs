//! Execution: the traits a caller implements (work, cache, events) and the local executor.
//!
//! # Protocol of one job
//!
//! ```text
//! wait until every upstream job has finished (executed or cache hit)
//! resolved = digest of every input, in spec order     (blob: its digest; job: upstream output)
//! key      = spec.key(resolved)                       -> Event Started { key }
//! cache.lookup(key) = Some(r) with every output a consumer reads
//!          -> outputs = r.outputs                     -> Event Finished { cache_hit: true }
//! else     -> r = runner.run(spec, inputs, ctx)       (ctx: key, progress, is_cancelled)
//!             cache.store(key, r)                     -> Event Finished { cache_hit: false }
//! runner error   -> Event Failed(msg); every transitive dependent -> Event Skipped
//! cancellation   -> no new job starts; running jobs see ctx.is_cancelled(); jobs not started
//!                   and dependents of cancelled jobs end Cancelled
//! ```
//!
//! # Determinism
//!
//! Which jobs run, their keys, outputs and statuses depend only on the graph, the runner's
//! results and the cache's contents, never on the thread count or on timing (except under
//! cancellation, whose moment is timing). Ready jobs start lowest id first. The only timing in a
//! [`RunReport`] is `seconds`; [`RunReport::clear_timings`] removes it for comparisons.
//!
//! # Why these traits?
//!
//! The crate does no IO: `kiln bake` passes a runner that calls the stage crates and a cache
//! backed by `cas::Store`; the daemon adds an event sink that feeds `/v1/events` and metrics and
//! cancels a level's [`RunControl`] on a newer save; a farm executor will implement [`Executor`]
//! by publishing the same specs and keys to a queue.

use std::collections::{BTreeMap, BTreeSet};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use digest::Digest;
use serde::{Deserialize, Serialize};

use crate::error::{Error, ErrorKind, ExecError, JobError};
use crate::graph::Graph;
use crate::key::JobKey;
use crate::kind::JobKind;
use crate::spec::{Input, JobId, JobSpec};

/// What a job produced: its outputs by name, free-form stats, and how long it took.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JobResult {
    /// Output name to the digest of its bytes (the caller stores the bytes in its CAS).
    pub outputs: BTreeMap<String, Digest>,
    /// Stats for the report and the manifest (sample counts, error metrics).
    pub stats: serde_json::Map<String, serde_json::Value>,
    /// Wall time of the run that computed this result, in seconds. [`LocalExecutor`] sets it to
    /// its own measurement of [`Runner::run`].
    pub seconds: f64,
}

/// The action cache: job key to result. Implementations decide persistence (a `cas::Store`'s
/// action records, memory, nothing). They must be safe to call from several threads.
pub trait ActionCache: Sync {
    /// The stored result of `key`, if any.
    fn lookup(&self, key: &JobKey) -> Option<JobResult>;
    /// Remembers the result of `key`. Failures to store are the implementation's to log: a lost
    /// entry only costs a rerun.
    fn store(&self, key: &JobKey, result: &JobResult);
}

/// A cache that never hits and forgets everything (`--no-cache`).
#[derive(Clone, Copy, Debug, Default)]
pub struct NoCache;

impl ActionCache for NoCache {
    fn lookup(&self, _key: &JobKey) -> Option<JobResult> {
        None
    }
    fn store(&self, _key: &JobKey, _result: &JobResult) {}
}

/// An in-memory action cache (tests, one daemon session without a folder).
#[derive(Debug, Default)]
pub struct MemoryCache {
    map: Mutex<BTreeMap<JobKey, JobResult>>,
}

impl MemoryCache {
    /// An empty cache.
    pub fn new() -> Self {
        Self::default()
    }

    /// Number of stored results.
    pub fn len(&self) -> usize {
        lock(&self.map).len()
    }

    /// Whether nothing is stored.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Forgets the result of `key`; returns whether there was one.
    pub fn remove(&self, key: &JobKey) -> bool {
        lock(&self.map).remove(key).is_some()
    }
}

impl ActionCache for MemoryCache {
    fn lookup(&self, key: &JobKey) -> Option<JobResult> {
        lock(&self.map).get(key).cloned()
    }
    fn store(&self, key: &JobKey, result: &JobResult) {
        lock(&self.map).insert(*key, result.clone());
    }
}

/// Cancellation of a run: a cloneable token over one shared flag. Keep a clone to cancel from
/// elsewhere (the daemon, on a newer save of the same level).
#[derive(Clone, Debug, Default)]
pub struct RunControl {
    cancelled: Arc<AtomicBool>,
}

impl RunControl {
    /// A token that is not cancelled.
    pub fn new() -> Self {
        Self::default()
    }

    /// Cancels the run: no new job starts; running jobs see [`JobContext::is_cancelled`].
    pub fn cancel(&self) {
        self.cancelled.store(true, Ordering::SeqCst);
    }

    /// Whether [`RunControl::cancel`] was called on this token or a clone.
    pub fn is_cancelled(&self) -> bool {
        self.cancelled.load(Ordering::SeqCst)
    }
}

/// What happened to a job, as it happens.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EventState {
    /// The job's inputs are resolved and its key is known; cache lookup or run follows.
    Started,
    /// The runner reported progress, a fraction in `[0, 1]`.
    Progress(f32),
    /// A farm worker of this name took the job (again, on a redelivery): the job runs there.
    Assigned(String),
    /// The job finished; `cache_hit` says whether the runner was skipped.
    Finished {
        /// Whether the result came from the action cache.
        cache_hit: bool,
    },
    /// The job failed with this message.
    Failed(String),
    /// The job was cancelled while running, or never started because the run was cancelled.
    Cancelled,
    /// The job never ran because a job it depends on failed.
    Skipped,
}

/// One event of a run, for logs, progress bars and the daemon's event stream.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Event {
    /// The job.
    pub job: JobId,
    /// Its key, once its inputs are resolved (`None` for jobs that never started).
    pub key: Option<JobKey>,
    /// Its kind.
    pub kind: JobKind,
    /// Its label.
    pub label: String,
    /// What happened.
    pub state: EventState,
}

/// Receives events from any executor thread. Keep it quick (push to a channel or a buffer).
pub trait EventSink: Sync {
    /// Called once per event.
    fn event(&self, event: Event);
}

/// Drops every event.
#[derive(Clone, Copy, Debug, Default)]
pub struct NoEvents;

impl EventSink for NoEvents {
    fn event(&self, _event: Event) {}
}

/// Keeps every event in arrival order (tests, `kiln bake --events`).
#[derive(Debug, Default)]
pub struct EventLog {
    events: Mutex<Vec<Event>>,
}

impl EventLog {
    /// An empty log.
    pub fn new() -> Self {
        Self::default()
    }

    /// A copy of the events so far.
    pub fn events(&self) -> Vec<Event> {
        lock(&self.events).clone()
    }
}

impl EventSink for EventLog {
    fn event(&self, event: Event) {
        lock(&self.events).push(event);
    }
}

/// What a runner sees of the run while it works on one job.
pub struct JobContext<'a> {
    id: JobId,
    key: JobKey,
    spec: &'a JobSpec,
    control: &'a RunControl,
    events: &'a dyn EventSink,
}

impl<'a> JobContext<'a> {
    /// A context for running `spec` (id `id`, key `key`) outside an executor: a farm worker
    /// that received one spec, or a test.
    pub fn new(
        id: JobId,
        key: JobKey,
        spec: &'a JobSpec,
        control: &'a RunControl,
        events: &'a dyn EventSink,
    ) -> Self {
        Self {
            id,
            key,
            spec,
            control,
            events,
        }
    }

    /// The job's id in its graph.
    pub fn id(&self) -> JobId {
        self.id
    }

    /// The job's key (name temporary files, label spans and logs with it).
    pub fn key(&self) -> JobKey {
        self.key
    }

    /// Reports progress as a fraction in `[0, 1]` (clamped; NaN reads as 0).
    pub fn progress(&self, fraction: f32) {
        let f = if fraction.is_nan() {
            0.0
        } else {
            fraction.clamp(0.0, 1.0)
        };
        self.events.event(Event {
            job: self.id,
            key: Some(self.key),
            kind: self.spec.kind,
            label: self.spec.label.clone(),
            state: EventState::Progress(f),
        });
    }

    /// Reports that the farm worker `worker` took the job (a runner that sends jobs elsewhere).
    pub fn assigned(&self, worker: &str) {
        self.events.event(Event {
            job: self.id,
            key: Some(self.key),
            kind: self.spec.kind,
            label: self.spec.label.clone(),
            state: EventState::Assigned(worker.to_owned()),
        });
    }

    /// Whether the run was cancelled; long jobs check it now and then and return
    /// [`JobError::cancelled`].
    pub fn is_cancelled(&self) -> bool {
        self.control.is_cancelled()
    }
}

/// Does the work of one job. `inputs` maps every input name of `job` to its digest; the runner
/// fetches the bytes from its CAS, writes its outputs there and returns their digests.
pub trait Runner: Sync {
    /// Runs `job`. Must be a function of `job` (minus its label) and the input bytes, or the
    /// cache will return stale results.
    fn run(
        &self,
        job: &JobSpec,
        inputs: &BTreeMap<String, Digest>,
        ctx: &JobContext<'_>,
    ) -> Result<JobResult, JobError>;
}

/// Any `Fn(&JobSpec, &BTreeMap<String, Digest>, &JobContext) -> Result<JobResult, JobError>`
/// is a runner.
impl<F> Runner for F
where
    F: Fn(&JobSpec, &BTreeMap<String, Digest>, &JobContext<'_>) -> Result<JobResult, JobError>
        + Sync,
{
    fn run(
        &self,
        job: &JobSpec,
        inputs: &BTreeMap<String, Digest>,
        ctx: &JobContext<'_>,
    ) -> Result<JobResult, JobError> {
        self(job, inputs, ctx)
    }
}

/// How a job ended.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JobStatus {
    /// The runner ran it and it succeeded.
    Executed,
    /// Its result came from the action cache; the runner was not called.
    CacheHit,
    /// It failed (the runner's message, or why the executor rejected its result).
    Failed(String),
    /// It did not run because a job it depends on failed.
    Skipped,
    /// It was cancelled while running, or never started because the run was cancelled.
    Cancelled,
}

impl JobStatus {
    /// Whether the job has outputs (executed or cache hit).
    pub fn is_success(&self) -> bool {
        matches!(self, JobStatus::Executed | JobStatus::CacheHit)
    }
}

/// The end of one job in a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JobOutcome {
    /// The job.
    pub job: JobId,
    /// Its kind.
    pub kind: JobKind,
    /// Its label.
    pub label: String,
    /// Its key, if its inputs were resolved.
    pub key: Option<JobKey>,
    /// How it ended.
    pub status: JobStatus,
    /// Its outputs (empty unless it succeeded).
    pub outputs: BTreeMap<String, Digest>,
    /// Its stats (from the runner or the cache).
    pub stats: serde_json::Map<String, serde_json::Value>,
    /// Wall time of the run that computed the result (for a hit: the original run's).
    pub seconds: f64,
}

/// The result of a run: one outcome per job, in [`JobId`] order, and counts.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunReport {
    /// Every job's outcome, indexed by [`JobId::index`].
    pub jobs: Vec<JobOutcome>,
    /// Jobs the runner ran successfully.
    pub executed: usize,
    /// Jobs answered by the cache.
    pub cache_hits: usize,
    /// Jobs that failed.
    pub failed: usize,
    /// Jobs skipped because something they depend on failed.
    pub skipped: usize,
    /// Whether the run was cancelled (some jobs may then be [`JobStatus::Cancelled`]).
    pub cancelled: bool,
}

impl RunReport {
    /// Builds the counts from outcomes in id order.
    pub fn from_outcomes(jobs: Vec<JobOutcome>, cancelled: bool) -> Self {
        let count = |f: fn(&JobStatus) -> bool| jobs.iter().filter(|o| f(&o.status)).count();
        Self {
            executed: count(|s| *s == JobStatus::Executed),
            cache_hits: count(|s| *s == JobStatus::CacheHit),
            failed: count(|s| matches!(s, JobStatus::Failed(_))),
            skipped: count(|s| *s == JobStatus::Skipped),
            jobs,
            cancelled,
        }
    }

    /// Whether every job succeeded and the run was not cancelled.
    pub fn is_success(&self) -> bool {
        !self.cancelled && self.jobs.iter().all(|o| o.status.is_success())
    }

    /// Jobs actually run, by kind (the daemon's `kiln_jobs_executed_total{kind}`).
    pub fn executed_by_kind(&self) -> BTreeMap<JobKind, usize> {
        self.count_by_kind(|s| *s == JobStatus::Executed)
    }

    /// Cache hits by kind.
    pub fn cache_hits_by_kind(&self) -> BTreeMap<JobKind, usize> {
        self.count_by_kind(|s| *s == JobStatus::CacheHit)
    }

    fn count_by_kind(&self, f: impl Fn(&JobStatus) -> bool) -> BTreeMap<JobKind, usize> {
        let mut m = BTreeMap::new();
        for o in self.jobs.iter().filter(|o| f(&o.status)) {
            *m.entry(o.kind).or_insert(0) += 1;
        }
        m
    }

    /// One line per failed job: `job #3 (bake "page0"): message`.
    pub fn failures(&self) -> Vec<String> {
        self.jobs
            .iter()
            .filter_map(|o| match &o.status {
                JobStatus::Failed(m) => {
                    Some(format!("job {} ({} {:?}): {m}", o.job, o.kind, o.label))
                }
                _ => None,
            })
            .collect()
    }

    /// The outputs of job `id`, if it succeeded.
    pub fn outputs(&self, id: JobId) -> Option<&BTreeMap<String, Digest>> {
        self.jobs
            .get(id.index())
            .filter(|o| o.status.is_success())
            .map(|o| &o.outputs)
    }

    /// Sets every `seconds` to 0, leaving only what is deterministic (for comparisons).
    pub fn clear_timings(&mut self) {
        for o in &mut self.jobs {
            o.seconds = 0.0;
        }
    }
}

/// Runs a graph: the local pool now, a farm later.
pub trait Executor {
    /// Validates `graph`, then runs it with `runner`, answering from `cache` where possible,
    /// reporting to `events` and honouring `control`. Job failures are in the report; `Err`
    /// means the graph was invalid or the executor itself failed.
    fn execute(
        &self,
        graph: &Graph,
        runner: &dyn Runner,
        cache: &dyn ActionCache,
        control: &RunControl,
        events: &dyn EventSink,
    ) -> Result<RunReport, ExecError>;
}

/// Runs ready jobs on `threads` OS threads of this process (the calling thread is one of them).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LocalExecutor {
    /// Worker threads; 0 means the machine's available parallelism.
    pub threads: usize,
}

impl LocalExecutor {
    /// An executor with `threads` workers (0: one per available core).
    pub fn new(threads: usize) -> Self {
        Self { threads }
    }

    fn worker_count(&self, jobs: usize) -> usize {
        let t = if self.threads == 0 {
            std::thread::available_parallelism().map_or(1, |n| n.get())
        } else {
            self.threads
        };
        t.clamp(1, jobs.max(1))
    }
}

impl Default for LocalExecutor {
    fn default() -> Self {
        Self::new(0)
    }
}

/// Mutable state of a run, behind one mutex.
struct State {
    /// Unfinished distinct upstream jobs per job.
    waiting_on: Vec<usize>,
    /// Jobs whose inputs are all available, lowest id first.
    ready: BTreeSet<JobId>,
    outcomes: Vec<Option<JobOutcome>>,
    running: usize,
    finished: usize,
}

/// Everything the workers share.
struct Run<'a> {
    graph: &'a Graph,
    runner: &'a dyn Runner,
    cache: &'a dyn ActionCache,
    control: &'a RunControl,
    events: &'a dyn EventSink,
    dependents: Vec<Vec<JobId>>,
    /// Per job: the output names some consumer reads (a result must have them).
    required: Vec<BTreeSet<String>>,
    state: Mutex<State>,
    wake: Condvar,
}

/// Locks, ignoring poisoning: every critical section leaves the data consistent (runner panics
/// are caught outside the lock).
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl Executor for LocalExecutor {
    fn execute(
        &self,
        graph: &Graph,
        runner: &dyn Runner,
        cache: &dyn ActionCache,
        control: &RunControl,
        events: &dyn EventSink,
    ) -> Result<RunReport, ExecError> {
        graph.validate()?;
        let n = graph.len();
        let mut required = vec![BTreeSet::new(); n];
        let mut waiting_on = vec![0; n];
        for (j, spec) in graph.jobs().iter().enumerate() {
            waiting_on[j] = graph.upstream(spec).len();
            for input in &spec.inputs {
                if let Input::Job { job, output, .. } = input {
                    required[job.index()].insert(output.clone());
                }
            }
        }
        let ready = graph
            .ids()
            .filter(|id| waiting_on[id.index()] == 0)
            .collect();
        let run = Run {
            graph,
            runner,
            cache,
            control,
            events,
            dependents: graph.all_dependents(),
            required,
            state: Mutex::new(State {
                waiting_on,
                ready,
                outcomes: vec![None; n],
                running: 0,
                finished: 0,
            }),
            wake: Condvar::new(),
        };
        let workers = self.worker_count(n);
        std::thread::scope(|s| {
            for w in 1..workers {
                // A worker that cannot be spawned only makes the run narrower, never wrong.
                let _ = std::thread::Builder::new()
                    .name(format!("kiln-job-{w}"))
                    .spawn_scoped(s, || run.worker());
            }
            run.worker();
        });
        let state = run.state.into_inner().unwrap_or_else(|e| e.into_inner());
        let mut outcomes = Vec::with_capacity(n);
        for (j, o) in state.outcomes.into_iter().enumerate() {
            match o {
                Some(o) => outcomes.push(o),
                None if control.is_cancelled() => {
                    let spec = &graph.jobs()[j];
                    let id = JobId(j as u32);
                    events.event(event(id, None, spec, EventState::Cancelled));
                    outcomes.push(outcome(id, None, spec, JobStatus::Cancelled));
                }
                None => {
                    return Err(Error::new(
                        ErrorKind::Executor,
                        format!(
                            "job #{j} ({}) never became ready; this is a bug in the executor",
                            graph.jobs()[j].describe()
                        ),
                    ));
                }
            }
        }
        Ok(RunReport::from_outcomes(outcomes, control.is_cancelled()))
    }
}

fn event(id: JobId, key: Option<JobKey>, spec: &JobSpec, state: EventState) -> Event {
    Event {
        job: id,
        key,
        kind: spec.kind,
        label: spec.label.clone(),
        state,
    }
}

fn outcome(id: JobId, key: Option<JobKey>, spec: &JobSpec, status: JobStatus) -> JobOutcome {
    JobOutcome {
        job: id,
        kind: spec.kind,
        label: spec.label.clone(),
        key,
        status,
        outputs: BTreeMap::new(),
        stats: serde_json::Map::new(),
        seconds: 0.0,
    }
}

impl Run<'_> {
    /// Takes ready jobs until the run is over.
    fn worker(&self) {
        let mut st = lock(&self.state);
        loop {
            if st.finished == self.graph.len() {
                break;
            }
            let cancelled = self.control.is_cancelled();
            if !cancelled && let Some(id) = st.ready.pop_first() {
                st.running += 1;
                let resolved = self.resolve(&st, id);
                drop(st);
                let done = self.run_job(id, resolved);
                st = lock(&self.state);
                let pending = self.finish(&mut st, id, done);
                drop(st);
                for e in pending {
                    self.events.event(e);
                }
                self.wake.notify_all();
                st = lock(&self.state);
                continue;
            }
            if st.running == 0 && (cancelled || st.ready.is_empty()) {
                // Cancelled and idle, or nothing can become ready any more.
                break;
            }
            // Cancellation is a plain flag, so wake up now and then to notice it.
            st = self
                .wake
                .wait_timeout(st, Duration::from_millis(20))
                .map(|(g, _)| g)
                .unwrap_or_else(|e| e.into_inner().0);
        }
        drop(st);
        self.wake.notify_all();
    }

    /// The digest of every input of `id`, in spec order (its upstream jobs have finished).
    fn resolve(&self, st: &State, id: JobId) -> Result<Vec<Digest>, String> {
        let spec = &self.graph.jobs()[id.index()];
        spec.inputs
            .iter()
            .map(|input| match input {
                Input::Blob { digest, .. } => Ok(*digest),
                Input::Job {
                    name, job, output, ..
                } => st.outcomes[job.index()]
                    .as_ref()
                    .and_then(|o| o.outputs.get(output))
                    .copied()
                    .ok_or_else(|| {
                        format!("input {name:?}: output {output:?} of job {job} is missing")
                    }),
            })
            .collect()
    }

    /// Keys, looks up and maybe runs one job, outside the lock.
    fn run_job(&self, id: JobId, resolved: Result<Vec<Digest>, String>) -> JobOutcome {
        let spec = &self.graph.jobs()[id.index()];
        let resolved = match resolved {
            Ok(r) => r,
            Err(msg) => return self.failed(id, None, spec, msg),
        };
        let key = match spec.key(&resolved) {
            Ok(k) => k,
            Err(e) => return self.failed(id, None, spec, e.to_string()),
        };
        self.events
            .event(event(id, Some(key), spec, EventState::Started));
        let required = &self.required[id.index()];
        let complete = |r: &JobResult| required.iter().find(|o| !r.outputs.contains_key(*o));

        let looked_up = catch_unwind(AssertUnwindSafe(|| self.cache.lookup(&key)));
        if let Ok(Some(hit)) = looked_up
            && complete(&hit).is_none()
        {
            self.events.event(event(
                id,
                Some(key),
                spec,
                EventState::Finished { cache_hit: true },
            ));
            return done(id, key, spec, JobStatus::CacheHit, hit);
        }

        let inputs: BTreeMap<String, Digest> = spec
            .inputs
            .iter()
            .map(|i| i.name().to_owned())
            .zip(resolved)
            .collect();
        let ctx = JobContext::new(id, key, spec, self.control, self.events);
        let start = Instant::now();
        let ran = catch_unwind(AssertUnwindSafe(|| self.runner.run(spec, &inputs, &ctx)));
        let seconds = start.elapsed().as_secs_f64();
        match ran {
            Ok(Ok(mut result)) => {
                if let Some(missing) = complete(&result) {
                    let msg = format!(
                        "the runner returned no output {missing:?}, which a later job reads (it returned [{}])",
                        result
                            .outputs
                            .keys()
                            .cloned()
                            .collect::<Vec<_>>()
                            .join(", ")
                    );
                    return self.failed(id, Some(key), spec, msg);
                }
                result.seconds = seconds;
                // A panicking store loses one cache entry, not the result.
                let _ = catch_unwind(AssertUnwindSafe(|| self.cache.store(&key, &result)));
                self.events.event(event(
                    id,
                    Some(key),
                    spec,
                    EventState::Finished { cache_hit: false },
                ));
                done(id, key, spec, JobStatus::Executed, result)
            }
            Ok(Err(e)) if e.is_cancelled() => {
                self.events
                    .event(event(id, Some(key), spec, EventState::Cancelled));
                outcome(id, Some(key), spec, JobStatus::Cancelled)
            }
            Ok(Err(e)) => self.failed(id, Some(key), spec, e.message().to_owned()),
            Err(panic) => {
                let what = panic
                    .downcast_ref::<&str>()
                    .map(|s| (*s).to_owned())
                    .or_else(|| panic.downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "a non-string payload".to_owned());
                self.failed(id, Some(key), spec, format!("the runner panicked: {what}"))
            }
        }
    }

    fn failed(&self, id: JobId, key: Option<JobKey>, spec: &JobSpec, msg: String) -> JobOutcome {
        self.events
            .event(event(id, key, spec, EventState::Failed(msg.clone())));
        outcome(id, key, spec, JobStatus::Failed(msg))
    }

    /// Records `o` and releases or skips dependents; returns the events to send after unlocking.
    fn finish(&self, st: &mut State, id: JobId, o: JobOutcome) -> Vec<Event> {
        let mut pending = Vec::new();
        let success = o.status.is_success();
        // Dependents of a cancelled job are cancelled too; of a failed job, skipped.
        let downstream = if o.status == JobStatus::Cancelled {
            JobStatus::Cancelled
        } else {
            JobStatus::Skipped
        };
        st.outcomes[id.index()] = Some(o);
        st.finished += 1;
        st.running -= 1;
        if success {
            for &d in &self.dependents[id.index()] {
                st.waiting_on[d.index()] -= 1;
                if st.waiting_on[d.index()] == 0 && st.outcomes[d.index()].is_none() {
                    st.ready.insert(d);
                }
            }
            return pending;
        }
        let mut stack = self.dependents[id.index()].clone();
        while let Some(d) = stack.pop() {
            if st.outcomes[d.index()].is_some() {
                continue;
            }
            let spec = &self.graph.jobs()[d.index()];
            let state = if downstream == JobStatus::Cancelled {
                EventState::Cancelled
            } else {
                EventState::Skipped
            };
            pending.push(event(d, None, spec, state));
            st.outcomes[d.index()] = Some(outcome(d, None, spec, downstream.clone()));
            st.finished += 1;
            stack.extend(self.dependents[d.index()].iter().copied());
        }
        pending
    }
}

fn done(id: JobId, key: JobKey, spec: &JobSpec, status: JobStatus, r: JobResult) -> JobOutcome {
    JobOutcome {
        job: id,
        kind: spec.kind,
        label: spec.label.clone(),
        key: Some(key),
        status,
        outputs: r.outputs,
        stats: r.stats,
        seconds: r.seconds,
    }
}
