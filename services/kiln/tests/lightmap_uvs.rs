//! Issue 16, item 2, as a user meets it: a level whose meshes have no `TEXCOORD_1` bakes with
//! generated lightmap UVs, and the UVs are written out for the game.

use std::path::{Path, PathBuf};
use std::process::Command;

use scene::procedural::{GltfBuilder, NodeSpec, Primitive};

fn kiln() -> Command {
    Command::new(env!("CARGO_BIN_EXE_kiln"))
}

/// A level of one node without lightmap UVs under a uniform sky.
fn level(dir: &Path, name: &str, mut prim: Primitive, resolution: Option<u32>) -> PathBuf {
    prim.uv1 = None;
    let mut b = GltfBuilder::default();
    let m = b.add_mesh(name, prim);
    let node = NodeSpec::mesh(name, m);
    b.nodes.push(match resolution {
        Some(r) => node.resolution(r),
        None => node,
    });
    let path = dir.join(format!("{name}.gltf"));
    b.write(&path).unwrap();
    std::fs::write(
        dir.join(format!("{name}.kiln.toml")),
        "[sky]\nradiance = [0.8, 0.9, 1.0]\n[bake]\nsamples = 16\nbounces = 1\n",
    )
    .unwrap();
    path
}

fn bake(scene: &Path, out: &Path) -> serde_json::Value {
    let run = kiln()
        .arg("bake")
        .arg(scene)
        .arg("-o")
        .arg(out)
        .args(["--preset", "preview", "--json"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    assert!(
        !stderr.contains("TEXCOORD_1"),
        "no warning of missing UVs: {stderr}"
    );
    serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap()
}

/// A hard-edged cube without `TEXCOORD_1` bakes at `--preset preview` into one lightmap with
/// covered texels (the default `generate_lightmap_uvs = "missing"`); its generated UVs go to
/// `lightmap_uvs.json`, one primitive of 12 triangles over glTF vertices of the file.
#[test]
fn issue_16_a_cube_without_lightmap_uvs_bakes() {
    let dir = tempfile::tempdir().unwrap();
    let scene_path = level(dir.path(), "cube", scene::procedural::hard_box(), None);
    let out = dir.path().join("out");
    let manifest = bake(&scene_path, &out);
    let pages = manifest["lightmaps"].as_array().unwrap();
    assert_eq!(pages.len(), 1, "{manifest}");
    let covered = pages[0]["stats"]["covered_texels"].as_u64().unwrap_or(0);
    assert!(covered > 0, "{}", pages[0]["stats"]);
    assert_eq!(manifest["nodes_layout"].as_array().unwrap().len(), 1);

    // The manifest names the file, by digest (so the daemon serves it too).
    let entry = &manifest["lightmap_uvs"];
    assert_eq!(entry["file"], kiln::lightmap_uvs::FILE_NAME, "{manifest}");
    let written = out.join(kiln::lightmap_uvs::FILE_NAME);
    let bytes = std::fs::read(&written).unwrap();
    assert_eq!(entry["bytes"].as_u64(), Some(bytes.len() as u64));
    assert_eq!(entry["blake3"], blake3::hash(&bytes).to_hex().as_str());
    let uvs: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
    assert_eq!(uvs["format"], "kiln.lightmap_uvs.v1");
    let prim = &uvs["nodes"][0]["primitives"][0];
    assert_eq!(prim["indices"].as_array().unwrap().len(), 36);
    let n = prim["vertex_count"].as_u64().unwrap() as usize;
    assert_eq!(prim["xref"].as_array().unwrap().len(), n);
    assert_eq!(prim["uvs"].as_array().unwrap().len(), n);
    assert!(
        prim["xref"]
            .as_array()
            .unwrap()
            .iter()
            .all(|x| x.as_u64().unwrap() < 24)
    );

    // With generation off, nothing is baked and a stale file is removed.
    std::fs::write(
        dir.path().join("cube.kiln.toml"),
        "[import]\ngenerate_lightmap_uvs = \"never\"\n",
    )
    .unwrap();
    let run = kiln()
        .arg("bake")
        .arg(&scene_path)
        .arg("-o")
        .arg(&out)
        .args(["--preset", "preview", "--json"])
        .output()
        .unwrap();
    assert!(run.status.success());
    let manifest: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    assert!(manifest.get("lightmap_uvs").is_none(), "{manifest}");
    assert!(!written.exists());
}

/// A smooth sphere without `TEXCOORD_1` gets charts whose seams have smooth normals across
/// them: the bake stitches them, and the stitched seam error is below the unstitched one.
#[test]
fn issue_16_generated_seams_are_stitched() {
    let dir = tempfile::tempdir().unwrap();
    let mut sphere = scene::procedural::inward_sphere(16, 8);
    for t in sphere.indices.as_mut().unwrap().chunks_exact_mut(3) {
        t.swap(1, 2);
    }
    for n in sphere.normals.as_mut().unwrap() {
        *n = n.map(|x| -x);
    }
    let scene_path = level(dir.path(), "sphere", sphere, Some(64));
    let manifest = bake(&scene_path, &dir.path().join("out"));
    let stitch = &manifest["lightmaps"][0]["stats"]["stitch"];
    assert_eq!(stitch["scheduled"], true, "{stitch}");
    assert!(stitch["seam_edges"].as_u64().unwrap() > 0, "{stitch}");
    let l = &stitch["layers"]["ambient"];
    let (before, after) = (
        l["error_before"].as_f64().unwrap(),
        l["error_after"].as_f64().unwrap(),
    );
    assert!(after < before, "stitched {after} vs unstitched {before}");
}
