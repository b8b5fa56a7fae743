//! Graph validation, queries, pruning and the JSON description.

use digest::Digest;
use pipeline::{ErrorKind, Graph, JobId, JobKind, JobSpec, OutputRef, Params};

fn err_of(g: &Graph) -> (ErrorKind, String) {
    let e = g.validate().unwrap_err();
    (e.kind(), e.to_string())
}

/// Each invariant violation is rejected with its kind and a message naming the job (id, kind and
/// label) and the offending name.
#[test]
fn validate_rejects_bad_graphs() {
    // Forward reference (to itself).
    let mut g = Graph::new();
    g.add(JobSpec::new(JobKind::Bake, "page0").with_input("scene", JobId(0), "scene"));
    let (k, m) = err_of(&g);
    assert_eq!(k, ErrorKind::ForwardReference);
    assert!(
        m.contains("job #0 (bake \"page0\")") && m.contains("\"scene\""),
        "{m}"
    );

    // Unknown output of the producer.
    let mut g = Graph::new();
    let i = g.add(JobSpec::new(JobKind::Import, "lvl"));
    g.add(JobSpec::new(JobKind::Bake, "page0").with_input("scene", i, "mesh"));
    let (k, m) = err_of(&g);
    assert_eq!(k, ErrorKind::UnknownOutput);
    assert!(
        m.contains("\"mesh\"") && m.contains("[scene, sky]") && m.contains("import \"lvl\""),
        "{m}"
    );

    // Duplicate input names.
    let mut g = Graph::new();
    g.add(
        JobSpec::new(JobKind::Import, "lvl")
            .with_blob("gltf", Digest::of(b"a"))
            .with_blob("gltf", Digest::of(b"b")),
    );
    let (k, m) = err_of(&g);
    assert_eq!(k, ErrorKind::DuplicateInputName);
    assert!(m.contains("\"gltf\""), "{m}");

    // Duplicate job.
    let mut g = Graph::new();
    let spec = JobSpec::new(JobKind::Import, "lvl").with_params(Params::new().with_u64("q", 1));
    g.add(spec.clone());
    g.add(spec);
    let (k, m) = err_of(&g);
    assert_eq!(k, ErrorKind::DuplicateJob);
    assert!(m.contains("job #1") && m.contains("job #0"), "{m}");

    // Empty names.
    let mut g = Graph::new();
    g.add(JobSpec::new(JobKind::Import, "lvl").with_params(Params::new().with_bool("", true)));
    assert_eq!(err_of(&g).0, ErrorKind::EmptyName);
    let mut g = Graph::new();
    g.add(JobSpec::new(JobKind::Import, "lvl").with_blob("", Digest::of(b"")));
    assert_eq!(err_of(&g).0, ErrorKind::EmptyName);

    // Extra output repeating the kind's own.
    let mut g = Graph::new();
    g.add(JobSpec::new(JobKind::Stitch, "s").with_output("stitched"));
    assert_eq!(err_of(&g).0, ErrorKind::DuplicateOutputName);

    // Same kind and label but different params is fine (two quality passes of one level).
    let mut g = Graph::new();
    g.add(JobSpec::new(JobKind::Import, "lvl").with_params(Params::new().with_u64("q", 1)));
    g.add(JobSpec::new(JobKind::Import, "lvl").with_params(Params::new().with_u64("q", 2)));
    g.validate().unwrap();
}

/// Extra outputs declared in the spec can be read (a stitch with per-page outputs).
#[test]
fn spec_outputs_are_declared() {
    let mut g = Graph::new();
    let s = g.add(JobSpec::new(JobKind::Stitch, "s").with_output("page0"));
    g.add(JobSpec::new(JobKind::Compress, "c0").with_input("p", s, "page0"));
    g.add(JobSpec::new(JobKind::Compress, "c1").with_input("p", s, "stitched"));
    g.validate().unwrap();
    assert!(Graph::from_specs(g.jobs().to_vec()).is_ok());
}

fn chain() -> (Graph, [JobId; 5]) {
    // import -> bake0 -> project0 ; import -> bake1 ; occlusion volume (independent)
    let mut g = Graph::new();
    let i = g.add(JobSpec::new(JobKind::Import, "lvl"));
    let b0 = g.add(JobSpec::new(JobKind::Bake, "b0").with_input("scene", i, "scene"));
    let b1 = g.add(JobSpec::new(JobKind::Bake, "b1").with_input("scene", i, "scene"));
    let p0 = g.add(
        JobSpec::new(JobKind::Project, "p0")
            .with_input("r", b0, "radiance")
            .with_input("r2", b0, "radiance"),
    );
    let v = g.add(JobSpec::new(JobKind::OcclusionVolume, "statue"));
    g.validate().unwrap();
    (g, [i, b0, b1, p0, v])
}

/// Dependents are direct, ascending and listed once even when a job reads two outputs of the
/// same producer; the topological order is the id order.
#[test]
fn dependents_and_order() {
    let (g, [i, b0, b1, p0, v]) = chain();
    assert_eq!(g.dependents(i), vec![b0, b1]);
    assert_eq!(g.dependents(b0), vec![p0]);
    assert!(g.dependents(v).is_empty());
    assert!(g.dependents(JobId(99)).is_empty());
    assert_eq!(g.topological_order().unwrap(), vec![i, b0, b1, p0, v]);
}

/// Pruning to project0's output keeps exactly import, bake0 and project0, renumbered 0..3 with
/// inputs rewritten; the map says where each old job went.
#[test]
fn prune_keeps_only_what_is_needed() {
    let (g, [i, b0, b1, p0, v]) = chain();
    let pruned = g
        .prune(&[OutputRef {
            job: p0,
            output: "projected".into(),
        }])
        .unwrap();
    assert_eq!(pruned.graph.len(), 3);
    pruned.graph.validate().unwrap();
    assert_eq!(pruned.map[i.index()], Some(JobId(0)));
    assert_eq!(pruned.map[b0.index()], Some(JobId(1)));
    assert_eq!(pruned.map[b1.index()], None);
    assert_eq!(pruned.map[p0.index()], Some(JobId(2)));
    assert_eq!(pruned.map[v.index()], None);
    assert_eq!(pruned.graph.dependents(JobId(1)), vec![JobId(2)]);
    // Keys are unaffected by renumbering (ids are not hashed): same spec modulo ids.
    assert_eq!(pruned.graph.jobs()[2].label, "p0");

    let e = g
        .prune(&[OutputRef {
            job: v,
            output: "nope".into(),
        }])
        .unwrap_err();
    assert_eq!(e.kind(), ErrorKind::UnknownOutput);
    let e = g
        .prune(&[OutputRef {
            job: JobId(42),
            output: "scene".into(),
        }])
        .unwrap_err();
    assert_eq!(e.kind(), ErrorKind::UnknownJob);
    assert!(g.prune(&[]).unwrap().graph.is_empty());
}

/// The JSON description lists every job with kind name, version, declared outputs and
/// dependents.
#[test]
fn json_description() {
    let (g, _) = chain();
    let j = g.to_json();
    let jobs = j["jobs"].as_array().unwrap();
    assert_eq!(jobs.len(), 5);
    assert_eq!(jobs[0]["kind"], "import");
    assert_eq!(jobs[0]["version"], JobKind::Import.version());
    assert_eq!(jobs[0]["dependents"], serde_json::json!([1, 2]));
    assert_eq!(jobs[1]["outputs"], serde_json::json!(["radiance"]));
    assert_eq!(jobs[1]["inputs"][0]["from"], "job");
    assert_eq!(jobs[4]["kind"], "occlusion_volume");
}
