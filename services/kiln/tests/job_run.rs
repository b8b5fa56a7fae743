//! Issue 14, "a job runs anywhere": every kind of job of a level's graph, run again alone by
//! `kiln job run` in a fresh process against a new cache that holds only the job's description
//! and its inputs, writes outputs with the same digests as the bake that planned it.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

use cas::Digest;
use kiln::level::{BakeOptions, Confine, Level};
use kiln::preset::Preset;
use pipeline::{JobKind, JobStatus};

/// The example Cornell box with a cut cylinder in it (a seam) that has an occlusion volume, its
/// buffer in a `.bin` file and a lat-long sky from an EXR file in a subfolder: import inputs
/// besides the level and its sidecar.
fn level(dir: &Path) -> std::path::PathBuf {
    let mut b = kiln::example::cornell_box();
    let mut prim = scene::procedural::cut_cylinder(16, 4);
    prim.material = Some(0);
    let m = b.add_mesh("cylinder", prim);
    let mut node = scene::procedural::NodeSpec::mesh("cylinder", m).resolution(32);
    node.translation = [0.3, 1.4, 0.2];
    node.scale = [0.2, 0.4, 0.2];
    node.extras = Some(
        serde_json::json!({"kiln": {"resolution": 32, "occlusion_volume": {"resolution": 4}}}),
    );
    b.nodes.push(node);
    let (mut root, bin) = b.build();
    root["extensionsUsed"] = serde_json::json!(["KHR_materials_emissive_strength"]);
    root["buffers"][0]["uri"] = serde_json::json!("cornell.bin");
    let path = dir.join("cornell.gltf");
    std::fs::write(&path, serde_json::to_vec(&root).unwrap()).unwrap();
    std::fs::write(dir.join("cornell.bin"), bin).unwrap();
    let (w, h) = (8, 4);
    let sky: Vec<f32> = (0..w * h)
        .flat_map(|i| [0.2 + 0.01 * i as f32, 0.3, 0.4])
        .collect();
    let img = formats::Image::from_data(w, h, &["R", "G", "B"], sky).unwrap();
    std::fs::create_dir_all(dir.join("skies")).unwrap();
    std::fs::write(
        dir.join("skies/day.exr"),
        formats::exr_to_bytes(&img, &formats::ExrOptions::f32()).unwrap(),
    )
    .unwrap();
    std::fs::write(
        dir.join("cornell.kiln.toml"),
        "[layout]\npage_size = 256\n[bake]\nsamples = 8\nbounces = 1\ntile_texels = 2048\n\
         [sky]\nexr = \"skies/day.exr\"\n[compress]\nquality = \"very_fast\"\n",
    )
    .unwrap();
    path
}

/// Copies the description of job `key` and its inputs (nothing else) from `from` to `to`.
fn copy_job(from: &cas::Store, to: &cas::Store, key: &pipeline::JobKey) {
    let (description, _) = kiln::job::load(from, key).unwrap();
    let spec = kiln::job::spec(&description, key).unwrap();
    let inputs: BTreeMap<String, Digest> = description
        .inputs
        .iter()
        .map(|i| (i.name.clone(), i.digest.parse().unwrap()))
        .collect();
    for d in inputs.values() {
        to.put(&from.get(d).unwrap()).unwrap();
    }
    kiln::job::record(to, &spec, &inputs, key).unwrap();
}

fn job_run(key: &str, cache: &Path) -> serde_json::Value {
    let out = Command::new(env!("CARGO_BIN_EXE_kiln"))
        .args(["job", "run", key, "--threads", "2", "--json", "--cache"])
        .arg(cache)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "kiln job run {key}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn every_job_kind_runs_alone_from_the_cache_with_the_same_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let path = level(dir.path());
    let store = cas::Store::open(dir.path().join("cas")).unwrap();
    let options = BakeOptions {
        preset: Preset::Preview,
        samples: None,
        bounces: None,
        threads: Some(2),
        confine: Confine::LevelFolder,
    };
    let level = Level::load(&path, &options, &store).unwrap();
    let (_, report) = kiln::bake::run_level(
        &level,
        &store,
        &pipeline::RunControl::new(),
        &pipeline::NoEvents,
        &|_| {},
    )
    .unwrap();
    // The first job of each kind, as it ran in process (the front jobs ran while loading).
    let mut first = BTreeMap::new();
    for o in level.front.jobs.iter().chain(&report.jobs) {
        assert!(o.status.is_success(), "{o:?}");
        if o.status == JobStatus::Executed {
            first.entry(o.kind).or_insert(o);
        }
    }
    let kinds: Vec<JobKind> = first.keys().copied().collect();
    // Every kind a level's graph has (the table and grade jobs are other commands' graphs).
    for kind in JobKind::ALL
        .into_iter()
        .filter(|k| !matches!(k, JobKind::OcclusionTable | JobKind::Grade))
    {
        assert!(
            kinds.contains(&kind),
            "the level has no {kind} job: {kinds:?}"
        );
    }
    for (kind, o) in first {
        let key = o.key.unwrap();
        let alone = tempfile::tempdir().unwrap();
        let cache = cas::Store::open(alone.path()).unwrap();
        copy_job(&store, &cache, &key);
        let run = job_run(&key.to_hex(), alone.path());
        assert_eq!(run["cache_hit"], false, "{kind}: {run}");
        let outputs: BTreeMap<String, String> =
            serde_json::from_value(run["outputs"].clone()).unwrap();
        let want: BTreeMap<String, String> = o
            .outputs
            .iter()
            .map(|(n, d)| (n.clone(), d.to_hex()))
            .collect();
        assert_eq!(outputs, want, "{kind} {:?}", o.label);
        for d in o.outputs.values() {
            assert_eq!(
                cache.get(d).unwrap(),
                store.get(d).unwrap(),
                "{kind}: output {d}"
            );
        }
        // Its action record is there now: the same job again is answered by the cache.
        let again = job_run(&key.to_hex(), alone.path());
        assert_eq!(again["cache_hit"], true, "{kind}: {again}");
    }
}

#[test]
fn a_job_missing_its_inputs_or_with_a_tampered_description_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = level(dir.path());
    let store = cas::Store::open(dir.path().join("cas")).unwrap();
    let options = BakeOptions {
        preset: Preset::Preview,
        samples: Some(1),
        bounces: Some(0),
        threads: Some(1),
        confine: Confine::LevelFolder,
    };
    let level = Level::load(&path, &options, &store).unwrap();
    let layout = level
        .front
        .jobs
        .iter()
        .find(|o| o.kind == JobKind::Layout)
        .unwrap();
    let key = layout.key.unwrap();

    // Only the description, not the scene it reads.
    let alone = tempfile::tempdir().unwrap();
    let cache = cas::Store::open(alone.path()).unwrap();
    let (description, _) = kiln::job::load(&store, &key).unwrap();
    let spec = kiln::job::spec(&description, &key).unwrap();
    let inputs: BTreeMap<String, Digest> = description
        .inputs
        .iter()
        .map(|i| (i.name.clone(), i.digest.parse().unwrap()))
        .collect();
    kiln::job::record(&cache, &spec, &inputs, &key).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_kiln"))
        .args(["job", "run", &key.to_hex(), "--cache"])
        .arg(alone.path())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("input \"scene\"") && stderr.contains("is not in the cache"),
        "{stderr}"
    );

    // A key nobody planned.
    let unknown = "00".repeat(32);
    let out = Command::new(env!("CARGO_BIN_EXE_kiln"))
        .args(["job", "run", &unknown, "--cache"])
        .arg(alone.path())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no job"));

    // A description whose parameters are not the ones its key was made of.
    let mut tampered = description.clone();
    tampered.params = serde_json::json!({"page": {"u64": 7}});
    let e = kiln::job::spec(&tampered, &key).unwrap_err().to_string();
    assert!(e.contains("description is corrupt"), "{e}");
}
