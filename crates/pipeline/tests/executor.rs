//! The local executor on small graphs with an in-memory cache and a counting runner.

use std::collections::BTreeMap;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

use digest::Digest;
use pipeline::{
    ActionCache, ErrorKind, EventLog, EventState, Executor, Graph, JobContext, JobError, JobId,
    JobKind, JobResult, JobSpec, JobStatus, LocalExecutor, MemoryCache, NoCache, NoEvents, Params,
    RunControl, RunReport, Runner,
};

/// A runner whose outputs are a pure function of (kind, params, input digests), like a real
/// stage, and that counts its calls per job label. Params named `fail` make it fail; the
/// `constant` param makes its outputs ignore everything but the kind (an upstream that writes the
/// same bytes whatever its settings, for early cutoff).
#[derive(Default)]
struct Counting {
    calls: Mutex<BTreeMap<String, usize>>,
    total: AtomicUsize,
}

impl Counting {
    fn calls(&self, label: &str) -> usize {
        self.calls.lock().unwrap().get(label).copied().unwrap_or(0)
    }
    fn total(&self) -> usize {
        self.total.load(Ordering::SeqCst)
    }
}

impl Runner for Counting {
    fn run(
        &self,
        job: &JobSpec,
        inputs: &BTreeMap<String, Digest>,
        ctx: &JobContext<'_>,
    ) -> Result<JobResult, JobError> {
        *self
            .calls
            .lock()
            .unwrap()
            .entry(job.label.clone())
            .or_insert(0) += 1;
        self.total.fetch_add(1, Ordering::SeqCst);
        ctx.progress(0.5);
        if job.params.get_bool("fail") == Some(true) {
            return Err(JobError::failed(format!("{} refused", job.label)));
        }
        let mut content = job.kind.as_str().to_owned();
        if job.params.get_bool("constant") != Some(true) {
            content.push_str(&serde_json::to_string(&job.params).unwrap());
            for (name, d) in inputs {
                content.push_str(&format!("|{name}={d}"));
            }
        }
        let mut r = JobResult::default();
        for out in job.declared_outputs() {
            r.outputs.insert(
                out.to_owned(),
                Digest::of(format!("{content}/{out}").as_bytes()),
            );
        }
        r.stats.insert("label".into(), job.label.clone().into());
        Ok(r)
    }
}

/// import -> {bake a, bake b} -> package (a diamond), plus the ids.
fn diamond(bake_a_samples: u64, import_params: Params) -> (Graph, [JobId; 4]) {
    let mut g = Graph::new();
    let import = g.add(
        JobSpec::new(JobKind::Import, "import")
            .with_params(import_params)
            .with_blob("gltf", Digest::of(b"level bytes")),
    );
    let a = g.add(
        JobSpec::new(JobKind::Bake, "bake a")
            .with_params(Params::new().with_u64("samples", bake_a_samples))
            .with_input("scene", import, "scene"),
    );
    let b = g.add(
        JobSpec::new(JobKind::Bake, "bake b")
            .with_params(Params::new().with_u64("samples", 8).with_u64("page", 1))
            .with_input("scene", import, "scene"),
    );
    let p = g.add(
        JobSpec::new(JobKind::Package, "package")
            .with_input("a", a, "radiance")
            .with_input("b", b, "radiance"),
    );
    g.validate().unwrap();
    (g, [import, a, b, p])
}

fn run(g: &Graph, runner: &dyn Runner, cache: &dyn ActionCache, threads: usize) -> RunReport {
    LocalExecutor::new(threads)
        .execute(g, runner, cache, &RunControl::new(), &NoEvents)
        .unwrap()
}

/// First run executes all 4 jobs; the second finds all 4 in the cache and never calls the runner;
/// outputs and keys are identical between the two.
#[test]
fn second_run_is_all_cache_hits() {
    let (g, _) = diamond(8, Params::new());
    let cache = MemoryCache::new();
    let runner = Counting::default();
    let first = run(&g, &runner, &cache, 2);
    assert!(first.is_success(), "{:?}", first.failures());
    assert_eq!((first.executed, first.cache_hits), (4, 0));
    assert_eq!(cache.len(), 4);
    assert_eq!(runner.total(), 4);

    let second = run(&g, &runner, &cache, 2);
    assert_eq!((second.executed, second.cache_hits), (0, 4));
    assert_eq!(runner.total(), 4, "the runner must not be called on hits");
    for (a, b) in first.jobs.iter().zip(&second.jobs) {
        assert_eq!(a.key, b.key);
        assert_eq!(a.outputs, b.outputs);
        assert_eq!(b.status, JobStatus::CacheHit);
    }
    assert_eq!(second.cache_hits_by_kind()[&JobKind::Bake], 2);
    assert!(second.executed_by_kind().is_empty());
}

/// Changing a param of bake a reruns bake a and the package (its dependent) only: import and bake
/// b are hits.
#[test]
fn param_change_reruns_only_the_job_and_its_dependents() {
    let cache = MemoryCache::new();
    let runner = Counting::default();
    let (g, _) = diamond(8, Params::new());
    run(&g, &runner, &cache, 2);
    let (g2, [import, a, b, p]) = diamond(16, Params::new());
    let r = run(&g2, &runner, &cache, 2);
    assert_eq!(r.jobs[import.index()].status, JobStatus::CacheHit);
    assert_eq!(r.jobs[b.index()].status, JobStatus::CacheHit);
    assert_eq!(r.jobs[a.index()].status, JobStatus::Executed);
    assert_eq!(r.jobs[p.index()].status, JobStatus::Executed);
    assert_eq!(runner.calls("import"), 1);
    assert_eq!(runner.calls("bake b"), 1);
    assert_eq!(runner.calls("bake a"), 2);
    assert_eq!(runner.calls("package"), 2);
    assert_eq!(
        r.executed_by_kind(),
        BTreeMap::from([(JobKind::Bake, 1), (JobKind::Package, 1)])
    );
}

/// Early cutoff: an import whose params change reruns, but writes the same output digest (the
/// `constant` runner mode), so both bakes and the package are cache hits.
#[test]
fn early_cutoff_when_upstream_output_is_unchanged() {
    let cache = MemoryCache::new();
    let runner = Counting::default();
    let (g, _) = diamond(8, Params::new().with_bool("constant", true));
    run(&g, &runner, &cache, 2);
    let (g2, [import, a, b, p]) = diamond(
        8,
        Params::new()
            .with_bool("constant", true)
            .with_str("note", "re-saved"),
    );
    let r = run(&g2, &runner, &cache, 2);
    assert_eq!(r.jobs[import.index()].status, JobStatus::Executed);
    for id in [a, b, p] {
        assert_eq!(r.jobs[id.index()].status, JobStatus::CacheHit, "job {id}");
    }
    assert_eq!(runner.calls("import"), 2);
    assert_eq!(runner.calls("package"), 1);
}

/// A failing bake: the package (its dependent) is skipped and never run; the other bake and the
/// import still succeed; the failure message names the job.
#[test]
fn failure_skips_dependents_only() {
    let mut g = Graph::new();
    let import = g.add(JobSpec::new(JobKind::Import, "import"));
    let bad = g.add(
        JobSpec::new(JobKind::Bake, "bad")
            .with_params(Params::new().with_bool("fail", true))
            .with_input("scene", import, "scene"),
    );
    let good = g.add(JobSpec::new(JobKind::Bake, "good").with_input("scene", import, "scene"));
    let proj = g.add(JobSpec::new(JobKind::Project, "proj bad").with_input("r", bad, "radiance"));
    let pkg = g.add(
        JobSpec::new(JobKind::Package, "pkg")
            .with_input("p", proj, "projected")
            .with_input("g", good, "radiance"),
    );
    let runner = Counting::default();
    let log = EventLog::new();
    let r = LocalExecutor::new(3)
        .execute(&g, &runner, &NoCache, &RunControl::new(), &log)
        .unwrap();
    assert_eq!(
        r.jobs[bad.index()].status,
        JobStatus::Failed("bad refused".into())
    );
    assert_eq!(r.jobs[proj.index()].status, JobStatus::Skipped);
    assert_eq!(r.jobs[pkg.index()].status, JobStatus::Skipped);
    assert_eq!(r.jobs[good.index()].status, JobStatus::Executed);
    assert_eq!(r.jobs[import.index()].status, JobStatus::Executed);
    assert_eq!((r.executed, r.failed, r.skipped), (2, 1, 2));
    assert!(!r.is_success() && !r.cancelled);
    assert_eq!(
        r.failures(),
        vec![r#"job #1 (bake "bad"): bad refused"#.to_string()]
    );
    assert_eq!(runner.calls("pkg") + runner.calls("proj bad"), 0);
    let events = log.events();
    let skipped: Vec<JobId> = events
        .iter()
        .filter(|e| e.state == EventState::Skipped)
        .map(|e| e.job)
        .collect();
    assert_eq!(skipped.len(), 2);
    assert!(
        events
            .iter()
            .any(|e| e.job == bad && matches!(e.state, EventState::Failed(_)))
    );
    assert!(events.iter().any(|e| e.state == EventState::Progress(0.5)));
}

/// A failed job is not stored, so the next run retries it (and only it and its dependents).
#[test]
fn failures_are_not_cached() {
    let cache = MemoryCache::new();
    let runner = Counting::default();
    let mut g = Graph::new();
    g.add(JobSpec::new(JobKind::Import, "x").with_params(Params::new().with_bool("fail", true)));
    run(&g, &runner, &cache, 1);
    assert!(cache.is_empty());
    run(&g, &runner, &cache, 1);
    assert_eq!(runner.calls("x"), 2);
}

/// Cancelling from inside the first job: the running job sees `is_cancelled` and stops; no other
/// job starts; every job ends Cancelled and the report says so. One thread makes "no other job
/// started" exact.
#[test]
fn cancellation_stops_new_jobs() {
    let control = RunControl::new();
    let started = AtomicUsize::new(0);
    let runner = |_job: &JobSpec, _i: &BTreeMap<String, Digest>, ctx: &JobContext<'_>| {
        started.fetch_add(1, Ordering::SeqCst);
        control.cancel();
        while !ctx.is_cancelled() {
            std::thread::sleep(Duration::from_millis(1));
        }
        Err(JobError::cancelled())
    };
    let (g, _) = diamond(8, Params::new());
    let r = LocalExecutor::new(1)
        .execute(&g, &runner, &NoCache, &control, &NoEvents)
        .unwrap();
    assert!(r.cancelled);
    assert_eq!(started.load(Ordering::SeqCst), 1);
    assert!(r.jobs.iter().all(|o| o.status == JobStatus::Cancelled));
    assert_eq!((r.executed, r.failed, r.skipped), (0, 0, 0));
}

/// Cancelled before start: nothing runs, on any thread count.
#[test]
fn cancelled_before_start_runs_nothing() {
    let control = RunControl::new();
    control.cancel();
    let runner = Counting::default();
    let (g, _) = diamond(8, Params::new());
    for threads in [1, 4] {
        let r = LocalExecutor::new(threads)
            .execute(&g, &runner, &NoCache, &control, &NoEvents)
            .unwrap();
        assert!(r.cancelled && r.jobs.iter().all(|o| o.status == JobStatus::Cancelled));
    }
    assert_eq!(runner.total(), 0);
}

/// A wider graph (an import, 12 pages of bake -> project -> compress, one stitch, a package, one
/// failing page) gives the same report on 1 and 4 threads, timings aside.
#[test]
fn report_does_not_depend_on_thread_count() {
    let mut g = Graph::new();
    let import = g.add(JobSpec::new(JobKind::Import, "import").with_blob("gltf", Digest::of(b"x")));
    let mut stitch = JobSpec::new(JobKind::Stitch, "stitch");
    for page in 0..12u64 {
        let bake = g.add(
            JobSpec::new(JobKind::Bake, format!("bake {page}"))
                .with_params(
                    Params::new()
                        .with_u64("page", page)
                        .with_bool("fail", page == 7),
                )
                .with_input("scene", import, "scene"),
        );
        let proj = g.add(
            JobSpec::new(JobKind::Project, format!("project {page}"))
                .with_input("radiance", bake, "radiance"),
        );
        if page != 7 {
            stitch = stitch
                .with_input(format!("page{page}"), proj, "projected")
                .with_output(format!("page{page}"));
        }
        let comp = g.add(
            JobSpec::new(JobKind::Compress, format!("compress {page}")).with_input(
                "projected",
                proj,
                "projected",
            ),
        );
        let _ = comp;
    }
    let stitch = g.add(stitch);
    g.add(JobSpec::new(JobKind::Package, "package").with_input("stitched", stitch, "page3"));
    g.validate().unwrap();

    let reports: Vec<RunReport> = [1, 4]
        .into_iter()
        .map(|t| {
            let mut r = run(&g, &Counting::default(), &MemoryCache::new(), t);
            r.clear_timings();
            r
        })
        .collect();
    assert_eq!(reports[0], reports[1]);
    // bake 7 fails; project 7 and compress 7 are skipped; everything else runs.
    assert_eq!((reports[0].failed, reports[0].skipped), (1, 2));
    assert_eq!(reports[0].executed, g.len() - 3);
}

/// A runner that forgets an output a consumer reads fails that job (with a message saying which
/// output), and a cache entry that lacks it is treated as a miss.
#[test]
fn missing_outputs_fail_the_producer() {
    let mut g = Graph::new();
    let s = g.add(JobSpec::new(JobKind::Stitch, "stitch").with_output("page0"));
    g.add(JobSpec::new(JobKind::Package, "pkg").with_input("p", s, "page0"));
    let forgetful = |job: &JobSpec, _i: &BTreeMap<String, Digest>, _c: &JobContext<'_>| {
        let mut r = JobResult::default();
        r.outputs
            .insert(job.kind.outputs()[0].to_owned(), Digest::of(b"x"));
        Ok::<_, JobError>(r)
    };
    let cache = MemoryCache::new();
    let r = run(&g, &forgetful, &cache, 1);
    match &r.jobs[0].status {
        JobStatus::Failed(m) => assert!(m.contains("\"page0\""), "{m}"),
        other => panic!("expected a failure, got {other:?}"),
    }
    assert_eq!(r.jobs[1].status, JobStatus::Skipped);

    // Plant an incomplete entry under the stitch's key: it must not count as a hit.
    let key = r.jobs[0].key.unwrap();
    let mut partial = JobResult::default();
    partial.outputs.insert("stitched".into(), Digest::of(b"x"));
    cache.store(&key, &partial);
    let runner = Counting::default();
    let r = run(&g, &runner, &cache, 1);
    assert_eq!(r.jobs[0].status, JobStatus::Executed);
    assert_eq!(runner.total(), 2);
}

/// A panicking runner fails its job with the panic message instead of taking the run down.
#[test]
fn runner_panic_is_a_job_failure() {
    let mut g = Graph::new();
    g.add(JobSpec::new(JobKind::Import, "boom"));
    g.add(JobSpec::new(JobKind::Import, "fine"));
    let runner = |job: &JobSpec, _i: &BTreeMap<String, Digest>, _c: &JobContext<'_>| {
        if job.label == "boom" {
            panic!("index out of bounds");
        }
        let mut r = JobResult::default();
        r.outputs.insert("scene".into(), Digest::of(b"s"));
        Ok(r)
    };
    let r = run(&g, &runner, &NoCache, 2);
    assert_eq!(
        r.jobs[0].status,
        JobStatus::Failed("the runner panicked: index out of bounds".into())
    );
    assert_eq!(r.jobs[1].status, JobStatus::Executed);
}

/// An invalid graph is refused before anything runs.
#[test]
fn invalid_graph_is_an_error() {
    let mut g = Graph::new();
    g.add(JobSpec::new(JobKind::Bake, "orphan").with_input("scene", JobId(5), "scene"));
    let runner = Counting::default();
    let e = LocalExecutor::new(1)
        .execute(&g, &runner, &NoCache, &RunControl::new(), &NoEvents)
        .unwrap_err();
    assert_eq!(e.kind(), ErrorKind::ForwardReference);
    assert_eq!(runner.total(), 0);
}

/// An empty graph is a successful, empty run.
#[test]
fn empty_graph() {
    let r = run(&Graph::new(), &Counting::default(), &NoCache, 0);
    assert!(r.is_success() && r.jobs.is_empty());
}
