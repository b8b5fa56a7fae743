//! End to end, in process: the bundled example through the whole pipeline as `kiln bake` runs
//! it, checking what a studio's cache relies on.

use kiln::bake::{BakeRequest, Preset, bake};

fn request(scene: &std::path::Path, out: &std::path::Path, threads: usize) -> BakeRequest {
    BakeRequest {
        scene: scene.to_path_buf(),
        out: out.to_path_buf(),
        preset: Preset::Preview,
        samples: Some(16),
        bounces: Some(2),
        threads: Some(threads),
        progress: false,
        // A cache per output folder: the second bake must compute, not reuse the first's.
        cache: Some(out.join("cache")),
        confine: Default::default(),
    }
}

/// Every layer the manifest lists hashes to its recorded digest and size, and two bakes on
/// different thread counts into different folders give the same layers, byte for byte: what
/// makes content-addressed caching and the farm correct.
#[test]
fn example_bakes_deterministically_and_manifests_hash_true() {
    let dir = tempfile::tempdir().unwrap();
    kiln::example::write_project(dir.path()).unwrap();
    let scene = dir.path().join("cornell.gltf");
    let a = bake(&request(&scene, &dir.path().join("a"), 1)).unwrap();
    let b = bake(&request(&scene, &dir.path().join("b"), 2)).unwrap();
    assert_eq!(a.scene_digest, b.scene_digest);
    assert_eq!(a.lightmaps.len(), b.lightmaps.len());
    for (la, lb) in a.lightmaps.iter().zip(&b.lightmaps) {
        for (name, file) in &la.layers {
            let bytes = std::fs::read(dir.path().join("a").join(&file.file)).unwrap();
            assert_eq!(
                blake3::hash(&bytes).to_hex().as_str(),
                file.blake3,
                "{name}"
            );
            assert_eq!(bytes.len() as u64, file.bytes, "{name}");
            assert_eq!(
                lb.layers[name].blake3, file.blake3,
                "layer {name} differs between 1 and 2 threads"
            );
        }
    }
    // No temp files are left beside the outputs.
    for entry in walk(&dir.path().join("a")) {
        assert!(
            !entry
                .file_name()
                .unwrap()
                .to_string_lossy()
                .ends_with(".tmp"),
            "{}",
            entry.display()
        );
    }
}

fn walk(dir: &std::path::Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(walk(&p));
        } else {
            out.push(p);
        }
    }
    out
}
