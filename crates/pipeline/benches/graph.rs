//! Overheads of the job graph itself, which every save of a level pays before any real work.
//!
//! Run: `CARGO_TARGET_DIR=/work/targets/pipeline cargo bench -p pipeline --bench graph`.

use std::collections::BTreeMap;

use digest::Digest;
use pipeline::{
    Executor, Graph, JobContext, JobError, JobKind, JobResult, JobSpec, LocalExecutor, MemoryCache,
    NoEvents, Params, RunControl,
};

fn main() {
    divan::main();
}

/// A level of `pages` pages: import, then bake -> project -> compress per page, one stitch over
/// all projected pages, one package.
fn level(pages: u64) -> Graph {
    let mut g = Graph::new();
    let import = g.add(JobSpec::new(JobKind::Import, "lvl").with_blob("gltf", Digest::of(b"x")));
    let mut stitch = JobSpec::new(JobKind::Stitch, "stitch");
    let mut package = JobSpec::new(JobKind::Package, "package");
    for page in 0..pages {
        let params = Params::new()
            .with_u64("page", page)
            .with_u64("samples", 1024)
            .with_f64("ray_bias", 1e-4)
            .with_str("basis", "sh2");
        let bake = g.add(
            JobSpec::new(JobKind::Bake, format!("page{page}"))
                .with_params(params)
                .with_input("scene", import, "scene"),
        );
        let proj = g.add(
            JobSpec::new(JobKind::Project, format!("page{page}"))
                .with_input("radiance", bake, "radiance"),
        );
        stitch = stitch
            .with_input(format!("page{page}"), proj, "projected")
            .with_output(format!("page{page}"));
    }
    let stitch_id = g.add(stitch);
    for page in 0..pages {
        let comp = g.add(
            JobSpec::new(JobKind::Compress, format!("page{page}")).with_input(
                "stitched",
                stitch_id,
                format!("page{page}"),
            ),
        );
        package = package.with_input(format!("page{page}"), comp, "compressed");
    }
    g.add(package);
    g
}

fn trivial(
    job: &JobSpec,
    _inputs: &BTreeMap<String, Digest>,
    ctx: &JobContext<'_>,
) -> Result<JobResult, JobError> {
    let mut r = JobResult::default();
    for o in job.declared_outputs() {
        r.outputs.insert(
            o.to_owned(),
            Digest::of(format!("{}{o}", ctx.key()).as_bytes()),
        );
    }
    Ok(r)
}

/// Key of one bake job with four params and one input: the per-job hashing cost.
#[divan::bench]
fn key_of_one_job(b: divan::Bencher) {
    let g = level(1);
    let spec = g.jobs()[1].clone();
    let resolved = [Digest::of(b"scene")];
    b.bench(|| spec.key(divan::black_box(&resolved)));
}

/// `validate()` of a 64-page level (194 jobs): runs before every execution.
#[divan::bench]
fn validate_64_pages(b: divan::Bencher) {
    let g = level(64);
    b.bench(|| g.validate());
}

/// A no-op re-save: a 64-page level whose every job is a cache hit (in-memory cache), on 1 and 4
/// threads. This is the floor of the daemon's reaction time to an unchanged save.
#[divan::bench(args = [1, 4])]
fn all_hits_64_pages(b: divan::Bencher, threads: usize) {
    let g = level(64);
    let cache = MemoryCache::new();
    let exec = LocalExecutor::new(threads);
    exec.execute(&g, &trivial, &cache, &RunControl::new(), &NoEvents)
        .ok();
    b.bench(|| exec.execute(&g, &trivial, &cache, &RunControl::new(), &NoEvents));
}
