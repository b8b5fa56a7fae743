//! Seam stitching as a user meets it: `kiln inspect` counts seams, `kiln bake` stitches them
//! (or not, with `[stitch] enabled = false`), and `kiln stitch` does the same to any map.

use std::path::{Path, PathBuf};
use std::process::Command;

use scene::procedural::{GltfBuilder, NodeSpec};

fn kiln() -> Command {
    Command::new(env!("CARGO_BIN_EXE_kiln"))
}

/// Runs kiln with `args`, asserts success, returns stdout as JSON.
fn kiln_json(args: &[&std::ffi::OsStr]) -> serde_json::Value {
    let run = kiln().args(args).arg("--json").output().unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    serde_json::from_slice(&run.stdout).unwrap()
}

const RINGS: u32 = 8;

/// The cut cylinder (one seam of `RINGS` edges) lit by a sky and a sun from the side, so the two
/// sides of the cut see different noise and different light; `extra` is appended to the sidecar.
fn cylinder_level(dir: &Path, extra: &str) -> PathBuf {
    let mut b = GltfBuilder::default();
    let m = b.add_mesh("cylinder", scene::procedural::cut_cylinder(32, RINGS));
    b.nodes.push(NodeSpec::mesh("cylinder", m).resolution(32));
    let path = dir.join("cylinder.gltf");
    b.write(&path).unwrap();
    std::fs::write(
        dir.join("cylinder.kiln.toml"),
        format!("[sky]\nradiance = [0.8, 0.9, 1.0]\n[bake]\nsamples = 16\nbounces = 1\n{extra}"),
    )
    .unwrap();
    path
}

fn bake(scene: &Path, out: &Path) -> serde_json::Value {
    kiln_json(&[
        "bake".as_ref(),
        scene.as_os_str(),
        "-o".as_ref(),
        out.as_os_str(),
        "--preset".as_ref(),
        "preview".as_ref(),
    ])
}

fn read_rgba(path: &Path) -> formats::Image {
    formats::read_exr(
        path,
        formats::Channels::Named(&["R", "G", "B", "A"]),
        &formats::ReadLimits::default(),
    )
    .unwrap()
}

/// `kiln inspect` finds the cylinder's one seam (`RINGS` edges) and none on a flat-shaded box,
/// whose 90-degree edges are hard edges at the default 45-degree normal angle.
#[test]
fn inspect_counts_seams() {
    let dir = tempfile::tempdir().unwrap();
    let scene = cylinder_level(dir.path(), "");
    let report = kiln_json(&["inspect".as_ref(), scene.as_os_str()]);
    assert_eq!(report["seams"]["edges"], RINGS);
    assert_eq!(report["seams"]["across_pages"], 0);
    assert_eq!(report["lightmaps"][0]["seam_edges"], RINGS);

    let mut b = GltfBuilder::default();
    let m = b.add_mesh("box", scene::procedural::hard_box());
    b.nodes.push(NodeSpec::mesh("box", m).resolution(16));
    let boxed = dir.path().join("box.gltf");
    b.write(&boxed).unwrap();
    let report = kiln_json(&["inspect".as_ref(), boxed.as_os_str()]);
    assert_eq!(report["seams"]["edges"], 0);
}

/// `kiln bake` stitches: the seam error of the ambient layer drops below 5% of the unstitched
/// one at the default strength; with `enabled = false` the step is not scheduled and the layers
/// differ from the stitched ones only where stitching moved texels. `kiln stitch` applied to
/// the unstitched ambient map reproduces the bake's stitched map, coverage channel untouched.
#[test]
fn bake_stitches_and_kiln_stitch_matches() {
    let dir = tempfile::tempdir().unwrap();
    let on = dir.path().join("on");
    let off = dir.path().join("off");
    std::fs::create_dir_all(&on).unwrap();
    std::fs::create_dir_all(&off).unwrap();
    let scene_on = cylinder_level(&on, "");
    let scene_off = cylinder_level(&off, "[stitch]\nenabled = false\n");

    let m_on = bake(&scene_on, &on.join("out"));
    let s = &m_on["lightmaps"][0]["stats"]["stitch"];
    assert_eq!(s["scheduled"], true, "{s}");
    assert_eq!(s["seam_edges"], RINGS);
    for layer in ["ambient", "directional", "direction"] {
        let l = &s["layers"][layer];
        let (before, after) = (
            l["error_before"].as_f64().unwrap(),
            l["error_after"].as_f64().unwrap(),
        );
        assert!(before > 0.0, "{layer}: the two sides should differ before");
        assert!(after < 0.05 * before, "{layer}: {after} vs {before}");
    }

    let m_off = bake(&scene_off, &off.join("out"));
    let s_off = &m_off["lightmaps"][0]["stats"]["stitch"];
    assert_eq!(s_off["scheduled"], false, "{s_off}");
    let id = m_on["lightmaps"][0]["id"].as_str().unwrap();
    let a_on = read_rgba(&on.join("out").join(id).join("ambient.exr"));
    let a_off = read_rgba(&off.join("out").join(id).join("ambient.exr"));
    let changed = a_on
        .data
        .iter()
        .zip(&a_off.data)
        .filter(|(a, b)| a != b)
        .count();
    let texels = a_on.width * a_on.height;
    assert!(changed > 0, "stitching changed nothing");
    // Only texels under the seam's footprints move: two columns of 32 rows on each side at
    // most, far fewer than the page.
    assert!(changed < texels / 4, "{changed} of {texels} values moved");

    // The same solve through `kiln stitch`, on the unstitched map.
    let stitched = dir.path().join("stitched.exr");
    let stats = kiln_json(&[
        "stitch".as_ref(),
        off.join("out").join(id).join("ambient.exr").as_os_str(),
        "--scene".as_ref(),
        scene_off.as_os_str(),
        "--lightmap".as_ref(),
        id.as_ref(),
        "-o".as_ref(),
        stitched.as_os_str(),
    ]);
    assert_eq!(stats["seam_edges"], RINGS);
    assert_eq!(stats["channels"], serde_json::json!(["B", "G", "R"]));
    let cli = read_rgba(&stitched);
    let clamped = s["clamped_negative"].as_u64().unwrap();
    if clamped == 0 {
        assert_eq!(cli.data, a_on.data, "kiln stitch and kiln bake disagree");
    }
    for (c, o) in cli.data.chunks_exact(4).zip(a_off.data.chunks_exact(4)) {
        assert_eq!(c[3], o[3], "coverage must not be stitched");
    }

    // A direction map stays unit length where stitching moved it.
    let dirs = dir.path().join("direction.exr");
    let stats = kiln_json(&[
        "stitch".as_ref(),
        off.join("out").join(id).join("direction.exr").as_os_str(),
        "--scene".as_ref(),
        scene_off.as_os_str(),
        "--lightmap".as_ref(),
        id.as_ref(),
        "-o".as_ref(),
        dirs.as_os_str(),
    ]);
    assert_eq!(stats["renormalized_directions"], true);
    let d = formats::read_exr(
        &dirs,
        formats::Channels::Named(&["X", "Y", "Z"]),
        &formats::ReadLimits::default(),
    )
    .unwrap();
    for v in d.data.chunks_exact(3) {
        let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        assert!(len == 0.0 || (len - 1.0).abs() < 1e-4, "length {len}");
    }
}

/// A NaN in a map under a seam is a clear error naming the file and the texel, and no output
/// file is left behind.
#[test]
fn kiln_stitch_rejects_nan_naming_the_texel() {
    let dir = tempfile::tempdir().unwrap();
    let scene = cylinder_level(dir.path(), "");
    let report = kiln_json(&["inspect".as_ref(), scene.as_os_str()]);
    let id = report["lightmaps"][0]["id"].as_str().unwrap().to_owned();
    let (w, h) = (
        report["lightmaps"][0]["width"].as_u64().unwrap() as usize,
        report["lightmaps"][0]["height"].as_u64().unwrap() as usize,
    );
    // The cut runs along the chart's u = 0, at atlas u = offset_u; the texel whose left edge is
    // there is in every bilinear footprint along the cut (x = u * w - 0.5 floors to it minus 1,
    // and the footprint takes it and its left neighbour). Pick the row at the chart's middle.
    let so = &report["nodes_layout"][0]["scale_offset"];
    let f = |i: usize| so[i].as_f64().unwrap();
    let x = (f(2) * w as f64).round() as usize;
    let y = ((f(3) + 0.25 * f(1)) * h as f64) as usize;
    let mut data = vec![1.0f32; w * h];
    data[y * w + x] = f32::NAN;
    let image = formats::Image::from_data(w, h, &["Y"], data).unwrap();
    let map = dir.path().join("nan.exr");
    formats::write_exr(&map, &image, &formats::ExrOptions::f32()).unwrap();
    let out = dir.path().join("out.exr");
    let run = kiln()
        .arg("stitch")
        .arg(&map)
        .arg("--scene")
        .arg(&scene)
        .arg("--lightmap")
        .arg(&id)
        .arg("-o")
        .arg(&out)
        .output()
        .unwrap();
    assert!(!run.status.success());
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(err.contains("nan.exr"), "{err}");
    assert!(err.contains(&format!("texel ({x}, {y})")), "{err}");
    assert!(!out.exists());
}

/// The compressed layers open in an independent DDS reader (`ddsfile`) with the right formats
/// and sizes, and the BC6H seams are re-stitched: the seam error after re-stitching is below
/// that of plain compression.
#[test]
fn compressed_layers_are_standard_dds_and_restitched() {
    let dir = tempfile::tempdir().unwrap();
    let scene = cylinder_level(dir.path(), "");
    let out = dir.path().join("out");
    let m = bake(&scene, &out);
    let page = &m["lightmaps"][0];
    let (w, h) = (
        page["width"].as_u64().unwrap() as u32,
        page["height"].as_u64().unwrap() as u32,
    );
    for (layer, format) in [
        ("ambient_bc6h", ddsfile::DxgiFormat::BC6H_UF16),
        ("directional_bc6h", ddsfile::DxgiFormat::BC6H_UF16),
        ("direction_bc", ddsfile::DxgiFormat::BC7_UNorm),
    ] {
        let file = out.join(page["layers"][layer]["file"].as_str().unwrap());
        let dds = ddsfile::Dds::read(std::fs::File::open(&file).unwrap()).unwrap();
        assert_eq!(dds.get_dxgi_format(), Some(format), "{layer}");
        assert_eq!((dds.get_width(), dds.get_height()), (w, h), "{layer}");
        // One 16-byte block per 4x4 texels.
        assert_eq!(
            dds.get_data(0).unwrap().len(),
            (w / 4 * h / 4 * 16) as usize
        );
        let twin = out.join(
            page["layers"][format!("{layer}_ktx2")]["file"]
                .as_str()
                .unwrap(),
        );
        assert!(std::fs::read(twin).unwrap().starts_with(b"\xabKTX 20\xbb"));
    }
    let r = &page["stats"]["restitch"]["layers"]["ambient"];
    let (plain, restitched) = (
        r["seam_error_compressed"].as_f64().unwrap(),
        r["seam_error_restitched"].as_f64().unwrap(),
    );
    assert!(restitched < plain, "{r}");
}

/// A node flagged `occlusion_volume` gets its volume job: the manifest lists the volume and its
/// files, which exist with the listed digests; the header JSON has the grid's resolution.
#[test]
fn flagged_nodes_get_occlusion_volumes() {
    let dir = tempfile::tempdir().unwrap();
    let mut b = GltfBuilder::default();
    let m = b.add_mesh("floor", scene::procedural::quad());
    b.nodes.push(NodeSpec::mesh("floor", m).resolution(8));
    let c = b.add_mesh("pillar", scene::procedural::cut_cylinder(16, 4));
    let mut pillar = NodeSpec::mesh("pillar", c);
    pillar.extras = Some(serde_json::json!({"kiln": {"resolution": 8,
        "occlusion_volume": {"resolution": 4, "margin": 0.25}}}));
    b.nodes.push(pillar);
    let scene = dir.path().join("room.gltf");
    b.write(&scene).unwrap();
    std::fs::write(
        dir.path().join("room.kiln.toml"),
        "[sky]\nradiance = [1.0, 1.0, 1.0]\n[bake]\nsamples = 4\nbounces = 1\n",
    )
    .unwrap();
    let out = dir.path().join("out");
    let m = bake(&scene, &out);
    let volumes = m["occlusion_volumes"].as_array().unwrap();
    assert_eq!(volumes.len(), 1, "{m}");
    assert_eq!(volumes[0]["name"], "pillar");
    for f in volumes[0]["files"].as_object().unwrap().values() {
        let bytes = std::fs::read(out.join(f["file"].as_str().unwrap())).unwrap();
        assert_eq!(blake3::hash(&bytes).to_hex().as_str(), f["blake3"]);
    }
    let header: serde_json::Value = serde_json::from_slice(
        &std::fs::read(out.join(volumes[0]["files"]["volume"]["file"].as_str().unwrap())).unwrap(),
    )
    .unwrap();
    let res = header["resolution"].as_array().unwrap();
    assert_eq!(res.iter().map(|v| v.as_u64().unwrap()).max(), Some(4));
}

/// `kiln occlusion table` writes the DDS, KTX2 and EXR and the JSON description with the
/// contract's keys; asked again, the job is a cache hit with the same bytes.
#[test]
fn occlusion_table_command_is_a_cached_job() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("table");
    let cache = dir.path().join("cache");
    let run = || {
        kiln_json(&[
            "occlusion".as_ref(),
            "table".as_ref(),
            "-o".as_ref(),
            out.as_os_str(),
            "--cone-angles".as_ref(),
            "20,45,80".as_ref(),
            "--size".as_ref(),
            "6x8".as_ref(),
            "--error".as_ref(),
            "0.05".as_ref(),
            "--cache".as_ref(),
            cache.as_os_str(),
        ])
    };
    let first = run();
    assert_eq!(first["cache_hit"], false);
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("table.json")).unwrap()).unwrap();
    assert_eq!(json["cone_angles"].as_array().unwrap().len(), 3);
    assert!((json["cone_angles"][1].as_f64().unwrap() - 45f64.to_radians()).abs() < 1e-6);
    for axis in ["theta", "phi"] {
        for k in ["min", "max", "count", "centered"] {
            assert!(json[axis].get(k).is_some(), "{axis}.{k}");
        }
    }
    assert_eq!(json["theta"]["count"], 6);
    assert_eq!(json["phi"]["count"], 8);
    let dds = std::fs::read(dir.path().join("table.dds")).unwrap();
    let second = run();
    assert_eq!(second["cache_hit"], true);
    assert_eq!(std::fs::read(dir.path().join("table.dds")).unwrap(), dds);
    assert!(dir.path().join("table.ktx2").exists() && dir.path().join("table.exr").exists());
}
