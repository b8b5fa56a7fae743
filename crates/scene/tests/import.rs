//! Import, digest and layout tests on procedural levels written as real glTF files.

use std::path::{Path, PathBuf};

use scene::procedural::{self, GltfBuilder, NodeSpec};
use scene::{ErrorKind, import};
use serde_json::{Value, json};

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

/// Writes `v` with object keys in reversed order and odd whitespace: same content, other bytes.
fn reserialize(v: &Value, out: &mut String) {
    match v {
        Value::Object(m) => {
            out.push_str("{\n   ");
            let mut keys: Vec<&String> = m.keys().collect();
            keys.reverse();
            for (i, k) in keys.iter().enumerate() {
                if i > 0 {
                    out.push_str(" ,\t");
                }
                out.push_str(&serde_json::to_string(k).unwrap());
                out.push_str(" :  ");
                reserialize(&m[*k], out);
            }
            out.push_str("\n}");
        }
        Value::Array(a) => {
            out.push('[');
            for (i, x) in a.iter().enumerate() {
                if i > 0 {
                    out.push_str(", ");
                }
                reserialize(x, out);
            }
            out.push(']');
        }
        other => out.push_str(&other.to_string()),
    }
}

fn sample_level() -> GltfBuilder {
    let mut b = procedural::open_quad(16);
    b.materials.push(procedural::material(
        "grey",
        [0.5, 0.5, 0.5],
        [0.0; 3],
        false,
    ));
    b.meshes[0].1[0].material = Some(0);
    let box_mesh = b.add_mesh("box", procedural::hard_box());
    let mut n = NodeSpec::mesh("box", box_mesh).resolution(48);
    n.translation = [0.0, 0.5, 0.0];
    b.nodes.push(n);
    b.lights
        .push(json!({"type": "directional", "intensity": 3.0, "color": [1.0, 0.9, 0.8]}));
    b.nodes.push(NodeSpec {
        name: "sun".into(),
        mesh: None,
        light: Some(0),
        ..NodeSpec::mesh("sun", 0)
    });
    b
}

#[test]
fn digest_ignores_how_the_file_was_saved() {
    let dir = tempfile::tempdir().unwrap();
    let b = sample_level();
    let embedded = write(dir.path(), "a.gltf", &b.to_gltf_embedded());
    let glb = write(dir.path(), "b.glb", &b.to_glb());
    let root: Value = serde_json::from_slice(&b.to_gltf_embedded()).unwrap();
    let mut text = String::new();
    reserialize(&root, &mut text);
    let reordered = write(dir.path(), "c.gltf", text.as_bytes());
    // External .bin buffer instead of a data URI.
    let (mut json_ext, bin) = b.build();
    json_ext["buffers"][0]["uri"] = json!("c%20d.bin");
    write(dir.path(), "c d.bin", &bin);
    let external = write(
        dir.path(),
        "d.gltf",
        &serde_json::to_vec(&json_ext).unwrap(),
    );

    let digests: Vec<String> = [&embedded, &glb, &reordered, &external]
        .iter()
        .map(|p| scene::digest(&import(p).unwrap()).level)
        .collect();
    assert!(digests.windows(2).all(|w| w[0] == w[1]), "{digests:?}");
}

#[test]
fn digest_changes_with_anything_that_affects_lighting() {
    let dir = tempfile::tempdir().unwrap();
    let digest_of = |b: &GltfBuilder, sidecar: Option<&str>, name: &str| {
        let p = write(dir.path(), &format!("{name}.gltf"), &b.to_gltf_embedded());
        if let Some(s) = sidecar {
            write(dir.path(), &format!("{name}.kiln.toml"), s.as_bytes());
        }
        scene::digest(&import(&p).unwrap())
    };
    let base = digest_of(&sample_level(), None, "base");
    let mut changes: Vec<(&str, GltfBuilder, Option<&str>)> = Vec::new();
    let mut b = sample_level();
    b.materials[0]["pbrMetallicRoughness"]["baseColorFactor"] = json!([0.5, 0.5, 0.6, 1.0]);
    changes.push(("albedo", b, None));
    let mut b = sample_level();
    b.nodes[1].translation[1] = 0.51;
    changes.push(("position", b, None));
    let mut b = sample_level();
    b.lights[0]["intensity"] = json!(3.5);
    changes.push(("light", b, None));
    let mut b = sample_level();
    b.materials[0]["emissiveFactor"] = json!([0.0, 0.0, 0.1]);
    changes.push(("emission", b, None));
    let mut b = sample_level();
    b.nodes[1].extras = Some(json!({"kiln": {"resolution": 64}}));
    changes.push(("resolution", b, None));
    changes.push((
        "bake setting",
        sample_level(),
        Some("[bake]\nsamples = 128\n"),
    ));
    changes.push((
        "layout setting",
        sample_level(),
        Some("[layout]\npadding = 8\n"),
    ));
    changes.push((
        "light override",
        sample_level(),
        Some("[lights.sun]\nmode = \"indirect\"\n"),
    ));
    for (what, b, sidecar) in changes {
        let d = digest_of(&b, sidecar, what.replace(' ', "_").as_str());
        assert_ne!(
            d.level, base.level,
            "changing the {what} must change the level digest"
        );
    }
    // Changing one node changes its digest and no other node's.
    let mut b = sample_level();
    b.nodes[1].translation[0] = 0.25;
    let moved = digest_of(&b, None, "moved");
    assert_eq!(moved.nodes[0], base.nodes[0]);
    assert_ne!(moved.nodes[1], base.nodes[1]);

    // A later stage's setting and a node's name do not change the lighting.
    assert_eq!(
        digest_of(
            &sample_level(),
            Some("[stitch]\nstrength = 2.0\n"),
            "stitch"
        )
        .level,
        base.level
    );
    let mut b = sample_level();
    b.nodes[0].name = "renamed".into();
    assert_eq!(digest_of(&b, None, "renamed").level, base.level);
}

#[test]
fn world_transforms_and_mirroring() {
    let dir = tempfile::tempdir().unwrap();
    let mut b = procedural::open_quad(16);
    // Mirror along X: the winding must flip so that the front face still faces +Y.
    b.nodes[0].scale = [-2.0, 1.0, 1.0];
    b.nodes[0].translation = [0.0, 1.0, 0.0];
    let level = import(&write(dir.path(), "m.gltf", &b.to_gltf_embedded())).unwrap();
    let n = &level.nodes[0];
    for t in &n.indices {
        let [a, b, c] = t.map(|i| n.positions[i as usize]);
        let face = (b - a).cross(c - a).normalize();
        assert!((face - glam::Vec3::Y).length() < 1e-6, "face normal {face}");
    }
    assert!(n.positions.iter().all(|p| p.y == 1.0 && p.x.abs() <= 1.0));
    assert!(
        n.normals
            .iter()
            .all(|v| (*v - glam::Vec3::Y).length() < 1e-6)
    );
}

#[test]
fn flat_normals_when_missing_and_non_indexed_triangles() {
    let dir = tempfile::tempdir().unwrap();
    let mut b = GltfBuilder::default();
    let mut p = procedural::quad();
    p.normals = None;
    let idx = p.indices.take().unwrap();
    p.positions = idx.iter().map(|&i| p.positions[i as usize]).collect();
    p.uv1 = Some(
        idx.iter()
            .map(|&i| p.uv1.as_ref().unwrap()[i as usize])
            .collect(),
    );
    p.uv0 = None;
    let m = b.add_mesh("q", p);
    b.nodes.push(NodeSpec::mesh("q", m));
    let level = import(&write(dir.path(), "f.gltf", &b.to_gltf_embedded())).unwrap();
    assert_eq!(level.nodes[0].indices.len(), 2);
    assert!(
        level.nodes[0]
            .normals
            .iter()
            .all(|v| (*v - glam::Vec3::Y).length() < 1e-6)
    );
}

#[test]
fn bad_geometry_gets_named_warnings() {
    let dir = tempfile::tempdir().unwrap();
    let mut b = GltfBuilder::default();
    let mut p = procedural::quad();
    // A third triangle with a NaN corner, a fourth with zero area.
    p.positions.push([f32::NAN, 0.0, 0.0]);
    p.positions.push([2.0, 0.0, 2.0]);
    {
        let v = p.normals.as_mut().unwrap();
        v.extend([[0.0, 1.0, 0.0]; 2]);
    }
    for uv in [p.uv0.as_mut().unwrap(), p.uv1.as_mut().unwrap()] {
        uv.extend([[0.5, 0.5]; 2]);
    }
    p.indices.as_mut().unwrap().extend([0, 4, 1, 0, 0, 5]);
    let m = b.add_mesh("q", p);
    b.nodes.push(NodeSpec::mesh("broken", m));
    let mut no_uv = procedural::quad();
    no_uv.uv1 = None;
    let m2 = b.add_mesh("plain", no_uv);
    b.nodes.push(NodeSpec::mesh("no_uvs", m2));
    let level = import(&write(dir.path(), "w.gltf", &b.to_gltf_embedded())).unwrap();
    let text: Vec<String> = level.warnings.iter().map(|w| w.to_string()).collect();
    let has = |needle: &str| text.iter().any(|w| w.contains(needle));
    assert!(
        has("node \"broken\": 1 triangle(s) with NaN or infinite positions dropped"),
        "{text:?}"
    );
    assert!(
        has("node \"broken\": 1 degenerate (zero-area) triangle(s) dropped"),
        "{text:?}"
    );
    assert_eq!(level.nodes[0].indices.len(), 2);
    // By default a node without lightmap UVs gets them generated (issue 16; `tests/unwrap.rs`
    // has `"never"`, which keeps the warning and bakes no region).
    assert!(level.nodes[1].generated_lightmap_uvs);
    let layout = atlas::layout(&level);
    assert!(
        layout.regions[1].is_some(),
        "a node without lightmap UVs gets them generated and is baked"
    );
}

#[test]
fn bad_files_get_errors_naming_file_and_object() {
    let dir = tempfile::tempdir().unwrap();
    let b = procedural::open_quad(8);
    let (root, bin) = b.build();

    let mut missing = root.clone();
    missing["buffers"][0]["uri"] = json!("nowhere.bin");
    let e = import(&write(
        dir.path(),
        "missing.gltf",
        &serde_json::to_vec(&missing).unwrap(),
    ))
    .unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Io);
    assert_eq!(e.pointer(), Some("/buffers/0/uri"));
    assert!(
        e.to_string().contains("missing.gltf") && e.to_string().contains("nowhere.bin"),
        "{e}"
    );

    let mut short = root.clone();
    write(dir.path(), "short.bin", &bin[..bin.len() / 2]);
    short["buffers"][0]["uri"] = json!("short.bin");
    let e = import(&write(
        dir.path(),
        "short.gltf",
        &serde_json::to_vec(&short).unwrap(),
    ))
    .unwrap_err();
    assert_eq!(
        (e.kind(), e.pointer()),
        (ErrorKind::OutOfBounds, Some("/buffers/0"))
    );

    let mut reach = root.clone();
    write(dir.path(), "ok.bin", &bin);
    reach["buffers"][0]["uri"] = json!("ok.bin");
    reach["accessors"][0]["byteOffset"] = json!(4);
    reach["accessors"][0]["count"] = json!(1000);
    let e = import(&write(
        dir.path(),
        "reach.gltf",
        &serde_json::to_vec(&reach).unwrap(),
    ))
    .unwrap_err();
    assert_eq!(
        (e.kind(), e.pointer()),
        (ErrorKind::OutOfBounds, Some("/accessors/0")),
        "{e}"
    );
    assert!(
        e.to_string()
            .contains("via /meshes/0/primitives/0/attributes/POSITION"),
        "{e}"
    );

    let mut ext = root.clone();
    ext["buffers"][0]["uri"] = json!("ok.bin");
    ext["extensionsUsed"] = json!(["EXT_meshopt_compression"]);
    ext["extensionsRequired"] = json!(["EXT_meshopt_compression"]);
    let e = import(&write(
        dir.path(),
        "meshopt.gltf",
        &serde_json::to_vec(&ext).unwrap(),
    ))
    .unwrap_err();
    assert_eq!(
        (e.kind(), e.pointer()),
        (
            ErrorKind::UnsupportedExtension,
            Some("/extensionsRequired/0")
        )
    );
    assert!(e.to_string().contains("EXT_meshopt_compression"));

    let e = import(&write(
        dir.path(),
        "trunc.gltf",
        b"{\"asset\": {\"version\": \"2.0\"",
    ))
    .unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Malformed);

    let mut bad_ref = root.clone();
    bad_ref["buffers"][0]["uri"] = json!("ok.bin");
    bad_ref["nodes"][0]["mesh"] = json!(9);
    let e = import(&write(
        dir.path(),
        "ref.gltf",
        &serde_json::to_vec(&bad_ref).unwrap(),
    ))
    .unwrap_err();
    assert_eq!(
        (e.kind(), e.pointer()),
        (ErrorKind::Malformed, Some("/nodes/0/mesh")),
        "{e}"
    );

    let mut bad_extras = root.clone();
    bad_extras["buffers"][0]["uri"] = json!("ok.bin");
    bad_extras["nodes"][0]["extras"] = json!({"kiln": {"resolution": -3}});
    let e = import(&write(
        dir.path(),
        "extras.gltf",
        &serde_json::to_vec(&bad_extras).unwrap(),
    ))
    .unwrap_err();
    assert_eq!(
        (e.kind(), e.pointer()),
        (ErrorKind::Settings, Some("/nodes/0/extras/kiln")),
        "{e}"
    );

    write(
        dir.path(),
        "side.kiln.toml",
        b"[layout]\npage_size = 1000\n",
    );
    let e = import(&write(dir.path(), "side.gltf", &b.to_gltf_embedded())).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Settings);
    assert!(
        e.to_string().contains("side.kiln.toml") && e.to_string().contains("page_size"),
        "{e}"
    );

    let e = import(&dir.path().join("absent.glb")).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Io);
}

#[test]
fn layout_gives_each_instance_its_own_region() {
    let dir = tempfile::tempdir().unwrap();
    let mut b = procedural::open_quad(32);
    let mut second = NodeSpec::mesh("quad2", 0).resolution(32);
    second.translation = [2.0, 0.0, 0.0];
    b.nodes.push(second);
    let mut lonely = NodeSpec::mesh("alone", 0);
    lonely.extras = Some(json!({"kiln": {"resolution": 50, "lightmap": "hero"}}));
    b.nodes.push(lonely);
    let level = import(&write(dir.path(), "l.gltf", &b.to_gltf_embedded())).unwrap();
    let layout = atlas::layout(&level);
    layout
        .validate(
            level.settings.layout.page_size,
            level.settings.layout.padding,
        )
        .unwrap();
    let (a, c) = (
        layout.regions[0].as_ref().unwrap(),
        layout.regions[1].as_ref().unwrap(),
    );
    assert_eq!(a.page, c.page);
    assert_ne!(
        (a.x, a.y),
        (c.x, c.y),
        "two instances of one mesh never share texels"
    );
    // 32 + padding 4 + 32 = 68 wide -> a 128x32 page.
    assert_eq!(
        (layout.pages[a.page].width, layout.pages[a.page].height),
        (128, 32)
    );
    let hero = layout.regions[2].as_ref().unwrap();
    let page = &layout.pages[hero.page];
    assert_eq!(
        (page.id.as_str(), page.width, page.height),
        ("hero", 64, 64)
    );
    assert_eq!(
        hero.scale_offset,
        [1.0, 1.0, 0.0, 0.0],
        "a node alone in a named page gets all of it"
    );
}

#[test]
fn texel_density_sets_region_size() {
    let dir = tempfile::tempdir().unwrap();
    let mut b = procedural::open_quad(0);
    // A 3 m quad at 10 texels per unit: 30 texels, rounded up to 32 (a multiple of 4).
    b.nodes[0].scale = [3.0, 1.0, 3.0];
    b.nodes[0].extras = Some(json!({"kiln": {"texels_per_unit": 10.0}}));
    let level = import(&write(dir.path(), "d.gltf", &b.to_gltf_embedded())).unwrap();
    assert_eq!(
        atlas::layout(&level).regions[0].as_ref().unwrap().scale,
        32.0
    );
}

/// Issue 16: `KHR_texture_transform`, even as a required extension, is read and applied: on
/// Khronos' BoxTextured with a transform (offset (0.5, 0.25), rotation pi/2, scale (2, 3),
/// texCoord 0) on its base colour texture, the import succeeds, the material's texture holds
/// the spec's matrix (translation * rotation * scale) and maps (1, 0) to (0.5, -1.75) and (0, 1)
/// to (3.5, 0.25); the level's digest differs from the untransformed box's.
#[test]
fn issue_16_required_texture_transform_is_applied() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data/gltf/khronos/BoxTextured/glTF-Embedded/BoxTextured.gltf");
    let plain: Value = serde_json::from_slice(&std::fs::read(&src).unwrap()).unwrap();
    let mut doc = plain.clone();
    doc["extensionsUsed"] = json!(["KHR_texture_transform"]);
    doc["extensionsRequired"] = json!(["KHR_texture_transform"]);
    doc["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"]["extensions"] = json!({
        "KHR_texture_transform": {
            "offset": [0.5, 0.25],
            "rotation": std::f32::consts::FRAC_PI_2,
            "scale": [2.0, 3.0],
            "texCoord": 0
        }
    });
    let dir = tempfile::tempdir().unwrap();
    let level = |v: &Value, name: &str| {
        import(&write(dir.path(), name, &serde_json::to_vec(v).unwrap())).unwrap()
    };
    let scene = level(&doc, "transformed.gltf");
    let tex = scene.materials[0]
        .base_color_texture
        .expect("a base colour texture");
    assert_eq!(tex.tex_coord, 0);
    for (uv, want) in [
        ((1.0, 0.0), (0.5, -1.75)),
        ((0.0, 1.0), (3.5, 0.25)),
        ((0.0, 0.0), (0.5, 0.25)),
    ] {
        let got = tex.apply(glam::Vec2::new(uv.0, uv.1));
        assert!(
            (got - glam::Vec2::new(want.0, want.1)).length() < 1e-6,
            "{uv:?} -> {got}, want {want:?}"
        );
    }
    let untransformed = level(&plain, "plain.gltf");
    let plain_tex = untransformed.materials[0].base_color_texture.unwrap();
    assert_eq!(plain_tex.transform, scene::TextureRef::IDENTITY);
    assert_ne!(
        scene::digest(&scene).level,
        scene::digest(&untransformed).level
    );
}

/// Issue 16 item 3: `EXT_mesh_gpu_instancing` on Khronos' SimpleInstancing (one node, a unit
/// cube drawn 125 times with TRANSLATION, ROTATION and SCALE). Every instance is a node of its
/// own, named `<node>#<i>`, whose world positions are the cube under `T_i R_i S_i` (checked at
/// the cube's centre against the accessors read here from the `.bin`), with no "ignored
/// extension" warning; the file also imports when it requires the extension; attributes of
/// different counts are an error naming the attribute.
#[test]
fn issue_16_gpu_instancing_expands_into_instances() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data/gltf/khronos/SimpleInstancing/glTF");
    let gltf = dir.join("SimpleInstancing.gltf");
    let s = import(&gltf).unwrap();
    assert_eq!(s.nodes.len(), 125);
    assert!(
        s.warnings
            .iter()
            .all(|w| !w.message.contains("EXT_mesh_gpu_instancing")),
        "{:?}",
        s.warnings
    );
    let doc: Value = serde_json::from_slice(&std::fs::read(&gltf).unwrap()).unwrap();
    let bin = std::fs::read(dir.join("SimpleInstancing_data.bin")).unwrap();
    let attrs = &doc["nodes"][0]["extensions"]["EXT_mesh_gpu_instancing"]["attributes"];
    let floats = |attr: &str, n: usize, i: usize| -> Vec<f64> {
        let acc = &doc["accessors"][attrs[attr].as_u64().unwrap() as usize];
        let view = &doc["bufferViews"][acc["bufferView"].as_u64().unwrap() as usize];
        let at = view["byteOffset"].as_u64().unwrap_or(0) as usize
            + acc["byteOffset"].as_u64().unwrap_or(0) as usize
            + i * n * 4;
        (0..n)
            .map(|c| f32::from_le_bytes(bin[at + 4 * c..at + 4 * c + 4].try_into().unwrap()) as f64)
            .collect()
    };
    for (i, node) in s.nodes.iter().enumerate() {
        assert_eq!(node.name, format!("node0#{i}"));
        let (t, r, sc) = (
            floats("TRANSLATION", 3, i),
            floats("ROTATION", 4, i),
            floats("SCALE", 3, i),
        );
        let q = glam::DQuat::from_xyzw(r[0], r[1], r[2], r[3]).normalize();
        let want =
            glam::DVec3::new(t[0], t[1], t[2]) + q * (glam::DVec3::new(sc[0], sc[1], sc[2]) * 0.5);
        let n = node.positions.len() as f64;
        let got = node
            .positions
            .iter()
            .fold(glam::DVec3::ZERO, |a, p| a + p.as_dvec3() / n);
        assert!(
            (got - want).length() < 1e-4,
            "instance {i}: {got} vs {want}"
        );
    }
    // Required: still imports.
    let tmp = tempfile::tempdir().unwrap();
    std::fs::copy(
        dir.join("SimpleInstancing_data.bin"),
        tmp.path().join("SimpleInstancing_data.bin"),
    )
    .unwrap();
    let mut required = doc.clone();
    required["extensionsRequired"] = json!(["EXT_mesh_gpu_instancing"]);
    let path = write(
        tmp.path(),
        "required.gltf",
        &serde_json::to_vec(&required).unwrap(),
    );
    assert_eq!(import(&path).unwrap().nodes.len(), 125);
    // SCALE pointing at the cube's 24 positions: the counts differ.
    let mut bad = doc.clone();
    bad["nodes"][0]["extensions"]["EXT_mesh_gpu_instancing"]["attributes"]["SCALE"] =
        doc["meshes"][0]["primitives"][0]["attributes"]["POSITION"].clone();
    let path = write(tmp.path(), "bad.gltf", &serde_json::to_vec(&bad).unwrap());
    let e = import(&path).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Malformed, "{e}");
    assert!(
        e.to_string()
            .contains("/nodes/0/extensions/EXT_mesh_gpu_instancing/attributes/SCALE"),
        "{e}"
    );
}

/// Issue 16 item 3: `KHR_draco_mesh_compression`. Khronos' Box in its Draco variant (encoded by
/// Google's Draco, decoded here by `draco-core`) imports to the same triangles as the plain Box:
/// every triangle's corners within Draco's quantization (1e-3 of the unit box) in position and
/// its normals within 1e-2, compared as sorted lists of triangles. A stream that does not decode
/// is an error naming the extension's pointer.
#[test]
fn issue_16_draco_primitives_decode_to_the_plain_triangles() {
    let box_dir =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/gltf/khronos/Box");
    let plain = import(&box_dir.join("glTF/Box.gltf")).unwrap();
    let draco = import(&box_dir.join("glTF-Draco/Box.gltf")).unwrap();
    let triangles = |s: &scene::Scene| -> Vec<[f32; 18]> {
        let n = &s.nodes[0];
        let mut t: Vec<[f32; 18]> = n
            .indices
            .iter()
            .map(|tri| {
                let mut corners: Vec<[f32; 6]> = tri
                    .iter()
                    .map(|&i| {
                        let (p, q) = (n.positions[i as usize], n.normals[i as usize]);
                        [p.x, p.y, p.z, q.x, q.y, q.z]
                    })
                    .collect();
                // Quantized to the tolerance so that the order does not hinge on noise.
                corners.sort_by(|a, b| {
                    let k = |c: &[f32; 6]| c.map(|v| (v * 100.0).round() as i64);
                    k(a).cmp(&k(b))
                });
                std::array::from_fn(|k| corners[k / 6][k % 6])
            })
            .collect();
        t.sort_by(|a, b| {
            let k = |c: &[f32; 18]| c.map(|v| (v * 100.0).round() as i64);
            k(a).cmp(&k(b))
        });
        t
    };
    let (a, b) = (triangles(&plain), triangles(&draco));
    assert_eq!(a.len(), 12);
    assert_eq!(a.len(), b.len());
    for (ta, tb) in a.iter().zip(&b) {
        for k in 0..18 {
            let tol = if k % 6 < 3 { 1e-3 } else { 1e-2 };
            assert!((ta[k] - tb[k]).abs() <= tol, "{ta:?} vs {tb:?}");
        }
    }
    // A stream cut short: an error at the extension.
    let src = box_dir.join("glTF-Draco");
    let doc: Value = serde_json::from_slice(&std::fs::read(src.join("Box.gltf")).unwrap()).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let bin_name = doc["buffers"][0]["uri"].as_str().unwrap().to_owned();
    let mut bin = std::fs::read(src.join(&bin_name)).unwrap();
    let view =
        doc["meshes"][0]["primitives"][0]["extensions"]["KHR_draco_mesh_compression"]["bufferView"]
            .as_u64()
            .unwrap() as usize;
    let at = doc["bufferViews"][view]["byteOffset"].as_u64().unwrap_or(0) as usize;
    let len = doc["bufferViews"][view]["byteLength"].as_u64().unwrap() as usize;
    for b in &mut bin[at + len / 2..at + len] {
        *b = 0xff;
    }
    std::fs::write(tmp.path().join(&bin_name), &bin).unwrap();
    let path = write(tmp.path(), "Box.gltf", &serde_json::to_vec(&doc).unwrap());
    let e = import(&path).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Malformed, "{e}");
    assert_eq!(
        e.pointer(),
        Some("/meshes/0/primitives/0/extensions/KHR_draco_mesh_compression"),
        "{e}"
    );
    assert!(e.to_string().contains("does not decode"), "{e}");
    // One byte of the stream changed at a time, 128 ways: each import is a result (data or a
    // named error), never a panic or a non-finite position.
    let original = std::fs::read(src.join(&bin_name)).unwrap();
    for k in 0..128usize {
        let mut bin = original.clone();
        bin[at + (k * 7) % len] ^= (k as u8).wrapping_mul(37) | 1;
        std::fs::write(tmp.path().join(&bin_name), &bin).unwrap();
        match import(&path) {
            Ok(s) => assert!(
                s.nodes
                    .iter()
                    .all(|n| n.positions.iter().all(|p| p.is_finite())),
                "change {k}"
            ),
            Err(e) => assert!(e.pointer().is_some(), "change {k}: {e}"),
        }
    }
}
