//! A level's build on the farm: its planned graph run by the local executor with a
//! [`FarmRunner`] on a [`Farm`] (`kiln bake --farm`, one level or a batch: [`run_level`]; `kiln
//! serve --farm`: [`run_level_on`]), and the summary of what the farm did.

use std::collections::BTreeMap;
use std::sync::atomic::Ordering;
use std::time::Instant;

use super::coordinator::{Farm, FarmRunner, IN_FLIGHT, WorkerTotals};

/// What a farm build did besides its manifest.
#[derive(Debug, Clone, Default, serde::Serialize)]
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

/// Runs a loaded level's planned graph on `farm`: the manifest (as
/// [`crate::bake::run_level`] gives it) and what the farm did. `on_finished` is called after
/// every job the farm finished; at most `in_flight` jobs wait on the farm at once.
pub fn run_level(
    farm: &Farm,
    level: &crate::level::Level,
    plan: &crate::plan::Plan,
    store: &cas::Store,
    on_finished: &(dyn Fn() + Sync),
    in_flight: usize,
    t0: Instant,
) -> anyhow::Result<(proto::Manifest, FarmSummary)> {
    let runner = FarmRunner::new(farm, store, on_finished);
    let t = Instant::now();
    let (manifest, report) = crate::bake::run_plan(
        level,
        store,
        plan,
        &pipeline::LocalExecutor::new(in_flight),
        &runner,
        &pipeline::RunControl::new(),
        &pipeline::NoEvents,
        t0,
    )?;
    let summary = FarmSummary {
        jobs: report.jobs.len(),
        cache_hits: report.cache_hits,
        farm_jobs: report.executed,
        published: runner.published.load(Ordering::Relaxed),
        workers: runner
            .workers
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone(),
        seconds: t.elapsed().as_secs_f64(),
    };
    Ok((manifest, summary))
}

impl FarmSummary {
    /// The summary on stderr: jobs, cache hits, jobs published, each worker's jobs and seconds.
    pub fn print(&self) {
        eprintln!(
            "farm: {} jobs, {} from the cache, {} on the farm ({} published) in {:.1} s",
            self.jobs, self.cache_hits, self.farm_jobs, self.published, self.seconds
        );
        for (name, w) in &self.workers {
            eprintln!("  worker {name}: {} jobs, {:.1} s", w.jobs, w.seconds);
        }
    }

    /// Adds `other` (another level of the same batch) to this one; seconds are wall time, so
    /// the batch's is set by its caller.
    pub fn add(&mut self, other: &FarmSummary) {
        self.jobs += other.jobs;
        self.cache_hits += other.cache_hits;
        self.farm_jobs += other.farm_jobs;
        self.published += other.published;
        for (name, w) in &other.workers {
            self.workers.entry(name.clone()).or_default().add(w);
        }
    }
}

/// A daemon's bake of a loaded level on `farm`, as [`crate::bake::run_level`] runs it locally:
/// the same events (plus each job's worker) and cancellation.
pub fn run_level_on(
    farm: &Farm,
    level: &crate::level::Level,
    store: &cas::Store,
    control: &pipeline::RunControl,
    events: &dyn pipeline::EventSink,
) -> anyhow::Result<(proto::Manifest, pipeline::RunReport)> {
    let plan = crate::plan::plan(level);
    let runner = FarmRunner::new(farm, store, &|| {});
    crate::bake::run_plan(
        level,
        store,
        &plan,
        &pipeline::LocalExecutor::new(IN_FLIGHT),
        &runner,
        control,
        events,
        Instant::now(),
    )
}
