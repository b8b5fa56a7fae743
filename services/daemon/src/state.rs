//! The daemon's shared state: levels, jobs, the event log and the metrics counters.
//!
//! Everything is behind `std::sync::Mutex`es that are never held across an `.await`, and all
//! maps are `BTreeMap`s, so listings come out in a fixed order.

use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};

use cas::Digest;
use proto::api::{Event, JobInfo, JobState, LevelStatus, LevelSummary, Quality};
use tokio::sync::{Semaphore, broadcast};

use crate::baker::Baker;

/// Finished jobs kept for `/v1/jobs` before the oldest are dropped.
pub(crate) const MAX_FINISHED_JOBS: usize = 1024;

/// Locks a mutex, recovering the data if a panicking thread poisoned it (the state is updated
/// in single assignments, so it stays consistent).
pub(crate) fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// A manifest being served.
#[derive(Debug, Clone)]
pub(crate) struct Published {
    pub manifest: Arc<proto::Manifest>,
    pub manifest_digest: Digest,
    pub quality: Quality,
    pub inputs: Digest,
}

/// One level.
#[derive(Debug)]
pub(crate) struct LevelState {
    pub id: String,
    pub rel: String,
    pub abs: PathBuf,
    /// Bumped by every schedule; work of an older generation is stale.
    pub generation: u64,
    /// Inputs digest last hashed (and scheduled).
    pub inputs: Option<Digest>,
    pub deps: Vec<PathBuf>,
    /// Cancellation flag of the current generation's work.
    pub cancel: Arc<AtomicBool>,
    pub status: LevelStatus,
    pub error: Option<String>,
    pub published: Option<Published>,
    /// What the last `level_changed` event said (status, error), to send each change once.
    pub notified: Option<(LevelStatus, Option<String>)>,
}

impl LevelState {
    pub fn new(id: String, rel: String, abs: PathBuf) -> Self {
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

    pub fn summary(&self) -> LevelSummary {
        LevelSummary {
            id: self.id.clone(),
            path: self.rel.clone(),
            status: self.status,
            manifest_digest: self.published.as_ref().map(|p| p.manifest_digest.to_hex()),
            quality: self.published.as_ref().map(|p| p.quality),
            inputs_digest: self.inputs.map(|d| d.to_hex()),
            error: self.error.clone(),
        }
    }
}

/// All levels, and which levels each dependency file belongs to.
#[derive(Debug, Default)]
pub(crate) struct Levels {
    pub by_id: BTreeMap<String, LevelState>,
    pub by_dep: BTreeMap<PathBuf, BTreeSet<String>>,
}

impl Levels {
    /// Replaces the dependency list of level `id`.
    pub fn set_deps(&mut self, id: &str, deps: Vec<PathBuf>) {
        if let Some(level) = self.by_id.get_mut(id) {
            reindex(&mut self.by_dep, id, &mut level.deps, deps);
        }
    }

    /// Forgets level `id`, returning it.
    pub fn remove(&mut self, id: &str) -> Option<LevelState> {
        self.set_deps(id, Vec::new());
        self.by_id.remove(id)
    }
}

/// Replaces `current` (the dependencies of `id`) by `deps` in `current` and in the index
/// `by_dep` (dependency -> ids that read it).
pub(crate) fn reindex(
    by_dep: &mut BTreeMap<PathBuf, BTreeSet<String>>,
    id: &str,
    current: &mut Vec<PathBuf>,
    deps: Vec<PathBuf>,
) {
    for old in std::mem::take(current) {
        if let Some(set) = by_dep.get_mut(&old) {
            set.remove(id);
            if set.is_empty() {
                by_dep.remove(&old);
            }
        }
    }
    for dep in &deps {
        by_dep
            .entry(dep.clone())
            .or_default()
            .insert(id.to_string());
    }
    *current = deps;
}

/// One job in the table.
#[derive(Debug)]
pub(crate) struct JobRecord {
    pub info: JobInfo,
    /// The run that owns the record; updates from older runs of the same key are ignored.
    pub run: u64,
    pub cancel: Arc<AtomicBool>,
    /// When the owning run reported the job started (for `JobInfo::elapsed_s`).
    pub started: Option<std::time::Instant>,
}

/// Jobs by key, with the order in which they reached a final state (for pruning).
#[derive(Debug, Default)]
pub(crate) struct Jobs {
    pub by_key: BTreeMap<String, JobRecord>,
    finished: VecDeque<(String, u64)>,
}

/// A job state change, as the scheduler and the baker's context report it.
#[derive(Debug, Clone)]
pub(crate) struct JobUpdate {
    pub key: String,
    pub level: String,
    pub kind: String,
    pub label: String,
    pub state: JobState,
    pub progress: Option<f64>,
    pub cache_hit: bool,
    pub error: Option<String>,
    /// The farm worker that took the job, on the update that says so.
    pub worker: Option<String>,
}

/// Server-sent events: a bounded ring for resuming plus a broadcast for live subscribers.
pub(crate) struct EventLog {
    ring: Mutex<Ring>,
    capacity: usize,
    tx: broadcast::Sender<(u64, Arc<Event>)>,
}

/// An event with its id.
type Numbered = (u64, Arc<Event>);

/// The retained events and the next id to give.
struct Ring {
    next_id: u64,
    events: VecDeque<Numbered>,
}

/// What a new subscriber gets: the retained events after its `Last-Event-ID`, whether some were
/// lost (with the oldest retained id), and a receiver for everything after.
pub(crate) struct Subscription {
    pub backlog: Vec<(u64, Arc<Event>)>,
    pub lagged: Option<u64>,
    pub rx: broadcast::Receiver<(u64, Arc<Event>)>,
}

impl EventLog {
    pub fn new(capacity: usize) -> Self {
        let capacity = capacity.max(1);
        Self {
            ring: Mutex::new(Ring {
                next_id: 1,
                events: VecDeque::with_capacity(capacity),
            }),
            capacity,
            tx: broadcast::channel(capacity).0,
        }
    }

    /// Appends an event, giving it the next id (ids start at 1 and increase by 1).
    pub fn push(&self, event: Event) -> u64 {
        let mut ring = lock(&self.ring);
        let id = ring.next_id;
        ring.next_id += 1;
        let event = Arc::new(event);
        ring.events.push_back((id, event.clone()));
        while ring.events.len() > self.capacity {
            ring.events.pop_front();
        }
        // Sent under the lock, so a subscriber sees backlog and live events without a gap.
        let _ = self.tx.send((id, event));
        id
    }

    /// Subscribes, replaying what was retained after `last_id` (nothing when `None`).
    pub fn subscribe(&self, last_id: Option<u64>) -> Subscription {
        let ring = lock(&self.ring);
        // Without a Last-Event-ID a client starts live: nothing is replayed.
        let after = last_id.unwrap_or(ring.next_id - 1);
        let backlog: Vec<_> = ring
            .events
            .iter()
            .filter(|(id, _)| *id > after)
            .cloned()
            .collect();
        let oldest = ring.events.front().map(|(id, _)| *id);
        let lagged = match (last_id, oldest) {
            (Some(last), Some(oldest)) if last + 1 < oldest => Some(oldest),
            _ => None,
        };
        Subscription {
            backlog,
            lagged,
            rx: self.tx.subscribe(),
        }
    }
}

/// Counters behind `/metrics`.
#[derive(Debug, Default)]
pub(crate) struct Metrics {
    pub executed: Mutex<BTreeMap<String, u64>>,
    pub cache_hits: AtomicU64,
    pub cache_misses: AtomicU64,
    pub queue_depth: AtomicU64,
    /// Blobs removed by the background eviction since start.
    pub evicted_blobs: AtomicU64,
    /// On-disk bytes those evictions freed.
    pub evicted_bytes: AtomicU64,
    /// Eviction passes run.
    pub eviction_runs: AtomicU64,
}

/// Everything the HTTP handlers, the watcher and the scheduler share.
pub(crate) struct Shared {
    /// Canonical project folder.
    pub project: PathBuf,
    /// `.kiln/levels/`: published-manifest pointers.
    pub pointers: PathBuf,
    pub store: cas::Store,
    pub baker: Arc<dyn Baker>,
    /// `Config::follow_symlinks`.
    pub follow_symlinks: bool,
    /// `Config::max_input_bytes`.
    pub max_input_bytes: u64,
    pub token: Option<String>,
    pub max_upload_bytes: u64,
    pub levels: Mutex<Levels>,
    /// Colour grade files (module `grades`). Never locked while `levels` is held.
    pub grades: Mutex<crate::grades::Grades>,
    /// `.kiln/grades/`: published-grade pointers.
    pub grade_pointers: PathBuf,
    pub jobs: Mutex<Jobs>,
    pub events: EventLog,
    pub metrics: Metrics,
    /// Worker permits: one per concurrently running bake.
    pub pool: Arc<Semaphore>,
    /// Serializes publishing, so pointer files and memory change in generation order.
    pub publish: tokio::sync::Mutex<()>,
    run_counter: AtomicU64,
}

impl Shared {
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        project: PathBuf,
        pointers: PathBuf,
        store: cas::Store,
        baker: Arc<dyn Baker>,
        token: Option<String>,
        max_upload_bytes: u64,
        workers: usize,
        event_buffer: usize,
    ) -> Self {
        let grade_pointers = pointers
            .parent()
            .map_or_else(|| pointers.join("grades"), |kiln| kiln.join("grades"));
        Self {
            project,
            pointers,
            grade_pointers,
            grades: Mutex::new(Default::default()),
            store,
            baker,
            follow_symlinks: false,
            max_input_bytes: 2 << 30,
            token,
            max_upload_bytes,
            levels: Mutex::new(Levels::default()),
            jobs: Mutex::new(Jobs::default()),
            events: EventLog::new(event_buffer),
            metrics: Metrics::default(),
            pool: Arc::new(Semaphore::new(workers.max(1))),
            publish: tokio::sync::Mutex::new(()),
            run_counter: AtomicU64::new(1),
        }
    }

    /// Sends a `level_changed` event when `level`'s status or error differs from the last one
    /// sent: every state change (queued, baking, ready, failed, cancelled, recovered) is seen by
    /// event clients exactly once.
    pub fn level_changed(&self, level: &mut LevelState) {
        let now = (level.status, level.error.clone());
        if level.notified.as_ref() == Some(&now) {
            return;
        }
        level.notified = Some(now);
        self.events.push(Event::LevelChanged {
            level: level.summary(),
        });
    }

    /// A fresh run id (increasing).
    pub fn next_run(&self) -> u64 {
        self.run_counter.fetch_add(1, Ordering::Relaxed)
    }

    /// Records a job state change from run `run`: updates the table, the metrics and the event
    /// log. Ignored when a newer run owns the key.
    pub fn job_update(&self, run: u64, cancel: &Arc<AtomicBool>, update: JobUpdate) {
        let info = {
            let mut jobs = lock(&self.jobs);
            let record = jobs
                .by_key
                .entry(update.key.clone())
                .or_insert_with(|| JobRecord {
                    info: JobInfo {
                        key: update.key.clone(),
                        level: update.level.clone(),
                        kind: update.kind.clone(),
                        label: update.label.clone(),
                        state: JobState::Queued,
                        progress: 0.0,
                        cache_hit: false,
                        error: None,
                        worker: None,
                        elapsed_s: None,
                    },
                    run,
                    cancel: cancel.clone(),
                    started: None,
                });
            if record.run > run {
                return;
            }
            let was_final = is_final(record.info.state) && record.run == run;
            if was_final {
                // A job reports one final state per run; later reports are noise.
                return;
            }
            if record.run < run {
                record.run = run;
                record.cancel = cancel.clone();
                record.info.progress = 0.0;
                record.info.cache_hit = false;
                record.info.error = None;
                record.info.worker = None;
                record.info.elapsed_s = None;
                record.started = None;
            }
            if update.state == JobState::Running && record.started.is_none() {
                record.started = Some(std::time::Instant::now());
            }
            if let Some(started) = record.started {
                record.info.elapsed_s = Some(started.elapsed().as_secs_f64());
            }
            record.info.level = update.level;
            record.info.kind = update.kind;
            record.info.label = update.label;
            record.info.state = update.state;
            if let Some(p) = update.progress {
                record.info.progress = if p.is_finite() {
                    p.clamp(0.0, 1.0)
                } else {
                    0.0
                };
            }
            if update.state == JobState::Finished {
                record.info.progress = 1.0;
                record.info.cache_hit = update.cache_hit;
            }
            record.info.error = update.error;
            if update.worker.is_some() {
                record.info.worker = update.worker.clone();
            }
            let info = record.info.clone();
            if is_final(info.state) {
                jobs.finished.push_back((info.key.clone(), run));
                while jobs.finished.len() > MAX_FINISHED_JOBS {
                    if let Some((key, r)) = jobs.finished.pop_front()
                        && jobs
                            .by_key
                            .get(&key)
                            .is_some_and(|j| j.run == r && is_final(j.info.state))
                    {
                        jobs.by_key.remove(&key);
                    }
                }
            }
            info
        };
        if info.state == JobState::Finished {
            if info.cache_hit {
                self.metrics.cache_hits.fetch_add(1, Ordering::Relaxed);
            } else {
                self.metrics.cache_misses.fetch_add(1, Ordering::Relaxed);
                *lock(&self.metrics.executed)
                    .entry(info.kind.clone())
                    .or_default() += 1;
            }
        }
        let event = match info.state {
            JobState::Queued => return,
            JobState::Running if update.worker.is_some() => Event::JobAssigned { job: info },
            JobState::Running if update.progress.is_some() => Event::JobProgress { job: info },
            JobState::Running => Event::JobStarted { job: info },
            JobState::Finished => Event::JobFinished { job: info },
            JobState::Failed => Event::JobFailed { job: info },
            JobState::Cancelled => Event::JobCancelled { job: info },
        };
        self.events.push(event);
    }
}

/// Whether a job in `state` is done for good.
pub(crate) fn is_final(state: JobState) -> bool {
    matches!(
        state,
        JobState::Finished | JobState::Failed | JobState::Cancelled
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn events_resume_after_last_id_and_report_loss() {
        let log = EventLog::new(3);
        for i in 0..5 {
            log.push(Event::Lagged { oldest_retained: i });
        }
        // Ids 1..=5 were pushed and the ring keeps the last 3 (3, 4, 5).
        let sub = log.subscribe(Some(3));
        assert_eq!(
            sub.backlog.iter().map(|e| e.0).collect::<Vec<_>>(),
            vec![4, 5]
        );
        assert_eq!(sub.lagged, None);
        // Resuming from 1 means 2 was lost: the oldest retained is 3.
        let sub = log.subscribe(Some(1));
        assert_eq!(sub.lagged, Some(3));
        assert_eq!(sub.backlog.len(), 3);
        // Without a Last-Event-ID nothing is replayed.
        assert!(log.subscribe(None).backlog.is_empty());
    }
}
