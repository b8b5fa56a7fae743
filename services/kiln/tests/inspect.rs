//! `kiln inspect` as a user runs it: the real binary on the outside corpora.

use std::path::{Path, PathBuf};
use std::process::Command;

fn kiln() -> Command {
    Command::new(env!("CARGO_BIN_EXE_kiln"))
}

fn corpus(sub: &str) -> Vec<PathBuf> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        let mut entries: Vec<_> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        entries.sort();
        for p in entries {
            if p.is_dir() {
                walk(&p, out);
            } else if p.extension().is_some_and(|e| e == "gltf" || e == "glb") {
                out.push(p);
            }
        }
    }
    let mut out = Vec::new();
    walk(
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../../shared/data/gltf")
            .join(sub),
        &mut out,
    );
    out
}

const KEYS: [&str; 9] = [
    "scene",
    "digest",
    "nodes",
    "meshes",
    "triangles",
    "lights",
    "lightmaps",
    "nodes_layout",
    "warnings",
];

/// Every sample model, the Draco-compressed variants included: exit 0 and exactly one JSON
/// object with the contract's keys.
#[test]
fn khronos_samples_inspect_as_json() {
    for f in corpus("khronos") {
        let out = kiln()
            .arg("inspect")
            .arg("--json")
            .arg(&f)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}: {}",
            f.display(),
            String::from_utf8_lossy(&out.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&out.stdout)
            .unwrap_or_else(|e| panic!("{}: stdout is not one JSON object: {e}", f.display()));
        for k in KEYS {
            assert!(v.get(k).is_some(), "{}: missing key {k}", f.display());
        }
        assert_eq!(v["digest"].as_str().unwrap().len(), 64);
        for lm in v["lightmaps"].as_array().unwrap() {
            for k in ["id", "width", "height", "charts", "covered_texels"] {
                assert!(lm.get(k).is_some(), "{}: lightmap without {k}", f.display());
            }
        }
    }
}

/// Every validator edge case: exit 0 or 1, never a crash (101) or a signal.
#[test]
fn validator_files_never_crash_the_cli() {
    for f in corpus("validator") {
        let out = kiln()
            .arg("inspect")
            .arg("--json")
            .arg(&f)
            .output()
            .unwrap();
        let code = out.status.code();
        assert!(
            matches!(code, Some(0) | Some(1)),
            "{}: exit {code:?}: {}",
            f.display(),
            String::from_utf8_lossy(&out.stderr)
        );
        if code == Some(1) {
            let err = String::from_utf8_lossy(&out.stderr);
            assert!(
                err.contains(&*f.file_name().unwrap().to_string_lossy()),
                "the error names the file: {err}"
            );
        }
    }
}

/// Writes `dir/name`: one cut cylinder (16 segments, 4 rings) at resolution 32, no light.
fn write_cylinder(dir: &Path, name: &str) -> PathBuf {
    let path = dir.join(name);
    let mut b = scene::procedural::GltfBuilder::default();
    let m = b.add_mesh("cylinder", scene::procedural::cut_cylinder(16, 4));
    b.nodes
        .push(scene::procedural::NodeSpec::mesh("cylinder", m).resolution(32));
    b.write(&path).unwrap();
    path
}

/// The procedural cylinder through the CLI: the numbers derived by hand.
#[test]
fn procedural_cylinder_summary() {
    let dir = tempfile::tempdir().unwrap();
    let path = write_cylinder(dir.path(), "cylinder.glb");
    let out = kiln()
        .arg("inspect")
        .arg("--json")
        .arg(&path)
        .output()
        .unwrap();
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["triangles"], 16 * 4 * 2);
    assert_eq!(v["lightmaps"][0]["covered_texels"], 512);
    // Utilization: covered over the page's texels.
    let (w, h) = (
        v["lightmaps"][0]["width"].as_f64().unwrap(),
        v["lightmaps"][0]["height"].as_f64().unwrap(),
    );
    assert_eq!(
        v["lightmaps"][0]["utilization"].as_f64(),
        Some(512.0 / (w * h))
    );
    assert_eq!(v["lightmaps"][0]["charts"], 1);
    // The cylinder's UVs fill v in [0, 0.5]: its region, and so its page, is 32 x 16 texels
    // (the part of the UV square the chart uses), which the chart covers entirely.
    assert_eq!((w, h), (32.0, 16.0));
    assert_eq!(v["lightmaps"][0]["utilization"].as_f64(), Some(1.0));
    assert_eq!(
        v["nodes_layout"][0]["scale_offset"],
        serde_json::json!([1.0, 2.0, 0.0, 0.0])
    );
    // The readable form names the page and the node.
    let text = kiln().arg("inspect").arg(&path).output().unwrap();
    let text = String::from_utf8(text.stdout).unwrap();
    assert!(
        text.contains("lm0") && text.contains("cylinder") && text.contains("512 covered texels"),
        "{text}"
    );
}

/// Usage mistakes exit 2 (clap); a missing file exits 1 with its name.
#[test]
fn exit_codes() {
    assert_eq!(
        kiln().arg("inspect").output().unwrap().status.code(),
        Some(2)
    );
    let out = kiln()
        .args(["inspect", "no-such-level.gltf"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no-such-level.gltf"));
}

/// A level where nothing emits light (no lights, no emissive material, the default black sky)
/// is told so before its bake; a constant sky in the sidecar silences it.
#[test]
fn a_level_without_light_is_warned() {
    let dir = tempfile::tempdir().unwrap();
    let path = write_cylinder(dir.path(), "dark.glb");
    let warnings = |path: &Path| -> Vec<String> {
        let out = kiln()
            .arg("inspect")
            .arg("--json")
            .arg(path)
            .output()
            .unwrap();
        assert!(out.status.success());
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        serde_json::from_value(v["warnings"].clone()).unwrap()
    };
    let dark = warnings(&path);
    assert!(
        dark.iter()
            .any(|w| w.contains("nothing in the level emits light")),
        "{dark:?}"
    );
    std::fs::write(
        dir.path().join("dark.kiln.toml"),
        "[sky]\nradiance = [0.5, 0.5, 0.5]\n",
    )
    .unwrap();
    let lit = warnings(&path);
    assert!(!lit.iter().any(|w| w.contains("emits light")), "{lit:?}");
}
