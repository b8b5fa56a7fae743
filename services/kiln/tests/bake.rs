//! `kiln bake` as a user runs it: the output contract and determinism.

use std::path::Path;
use std::process::Command;

fn kiln() -> Command {
    Command::new(env!("CARGO_BIN_EXE_kiln"))
}

/// Runs `kiln bake SCENE -o OUT ARGS... --json`, asserts success and returns stdout.
fn bake_json(scene: &Path, out: &Path, args: &[&str]) -> Vec<u8> {
    let run = kiln()
        .arg("bake")
        .arg(scene)
        .arg("-o")
        .arg(out)
        .args(args)
        .arg("--json")
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    run.stdout
}

fn write_quad_level(dir: &Path) -> std::path::PathBuf {
    let path = dir.join("quad.gltf");
    scene::procedural::open_quad(16).write(&path).unwrap();
    std::fs::write(
        dir.join("quad.kiln.toml"),
        "[sky]\nradiance = [1.0, 1.0, 1.0]\n[bake]\nsamples = 32\n",
    )
    .unwrap();
    path
}

/// The manifest has the contract's keys, every layer file exists with the listed size and BLAKE3,
/// and the SH layer has the 27 channels in the contract's order of names.
#[test]
fn bake_writes_the_output_contract() {
    let dir = tempfile::tempdir().unwrap();
    let scene = write_quad_level(dir.path());
    let out = dir.path().join("out");
    let stdout = bake_json(&scene, &out, &["--preset", "preview"]);
    let printed: serde_json::Value = serde_json::from_slice(&stdout).unwrap();
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(printed, manifest);
    for k in [
        "scene",
        "scene_digest",
        "lightmaps",
        "nodes_layout",
        "timings",
    ] {
        assert!(manifest.get(k).is_some(), "manifest without {k}");
    }
    let lm = &manifest["lightmaps"][0];
    assert_eq!(
        (lm["width"].as_u64(), lm["height"].as_u64()),
        (Some(16), Some(16))
    );
    for layer in ["sh", "coverage", "ambient", "directional", "direction"] {
        let l = &lm["layers"][layer];
        let bytes = std::fs::read(out.join(l["file"].as_str().unwrap())).unwrap();
        assert_eq!(bytes.len() as u64, l["bytes"].as_u64().unwrap(), "{layer}");
        assert_eq!(
            blake3::hash(&bytes).to_hex().as_str(),
            l["blake3"].as_str().unwrap(),
            "{layer}"
        );
    }
    assert_eq!(
        lm["layers"]["sh"]["file"],
        format!("{}/sh.exr", lm["id"].as_str().unwrap())
    );
    let names = kiln::bake::sh_channels();
    let sh = formats::read_exr(
        out.join(lm["layers"]["sh"]["file"].as_str().unwrap()),
        formats::Channels::Named(&names.iter().map(String::as_str).collect::<Vec<_>>()),
        &formats::ReadLimits::default(),
    )
    .unwrap();
    assert_eq!(sh.channels.len(), 27);
    assert_eq!(lm["stats"]["covered_texels"], 256);
    // The page's utilization: covered over its texels.
    let texels = lm["width"].as_f64().unwrap() * lm["height"].as_f64().unwrap();
    assert_eq!(lm["stats"]["utilization"].as_f64(), Some(256.0 / texels));
}

/// Issue 12: every page lists an `irradiance` layer, `<id>/irradiance.exr` with exactly the
/// channels R G B A, A equal to the coverage layer's Y. Under the sidecar's uniform sky of
/// radiance 1 the open quad's irradiance at the normal is pi: within 1/32 at 32 samples (one
/// stratified gather coordinate per interval of 1/32, see `crates/bake/tests/irradiance.rs`),
/// asserted at 5%.
#[test]
fn bake_writes_the_irradiance_layer() {
    let dir = tempfile::tempdir().unwrap();
    let scene = write_quad_level(dir.path());
    let out = dir.path().join("out");
    let stdout = bake_json(&scene, &out, &["--preset", "preview"]);
    let m: serde_json::Value = serde_json::from_slice(&stdout).unwrap();
    for lm in m["lightmaps"].as_array().unwrap() {
        let l = &lm["layers"]["irradiance"];
        assert_eq!(
            l["file"],
            format!("{}/irradiance.exr", lm["id"].as_str().unwrap())
        );
        let path = out.join(l["file"].as_str().unwrap());
        assert_eq!(
            std::fs::metadata(&path).unwrap().len(),
            l["bytes"].as_u64().unwrap()
        );
        let all = formats::read_exr(
            &path,
            formats::Channels::All,
            &formats::ReadLimits::default(),
        )
        .unwrap();
        let mut names = all.channels.clone();
        names.sort();
        assert_eq!(names, ["A", "B", "G", "R"]);
        let e = formats::read_exr(
            &path,
            formats::Channels::Named(&["R", "G", "B", "A"]),
            &formats::ReadLimits::default(),
        )
        .unwrap();
        let coverage = formats::read_exr(
            out.join(lm["layers"]["coverage"]["file"].as_str().unwrap()),
            formats::Channels::Named(&["Y"]),
            &formats::ReadLimits::default(),
        )
        .unwrap();
        let mut valid = 0;
        for (px, &y) in e.data.chunks_exact(4).zip(&coverage.data) {
            assert_eq!(px[3], y);
            if y == 1.0 {
                valid += 1;
                for &c in &px[..3] {
                    assert!((c / std::f32::consts::PI - 1.0).abs() < 0.05, "{px:?}");
                }
            }
        }
        assert_eq!(valid, 256);
    }
}

/// Same bytes for one and two threads.
#[test]
fn threads_do_not_change_the_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let scene = write_quad_level(dir.path());
    let mut digests = Vec::new();
    for threads in ["1", "2"] {
        let out = dir.path().join(format!("out{threads}"));
        let stdout = bake_json(&scene, &out, &["--preset", "preview", "--threads", threads]);
        let m: serde_json::Value = serde_json::from_slice(&stdout).unwrap();
        let layers = m["lightmaps"][0]["layers"].clone();
        digests.push(
            layers
                .as_object()
                .unwrap()
                .iter()
                .map(|(k, v)| (k.clone(), v["blake3"].clone()))
                .collect::<Vec<_>>(),
        );
    }
    assert_eq!(digests[0], digests[1]);
}

/// The README's main command: the bundled example bakes.
#[test]
fn example_project_bakes() {
    let dir = tempfile::tempdir().unwrap();
    let project = dir.path().join("demo");
    assert!(
        kiln()
            .arg("example")
            .arg(&project)
            .status()
            .unwrap()
            .success()
    );
    let out = project.join("out");
    let stdout = bake_json(
        &project.join("cornell.gltf"),
        &out,
        &["--preset", "preview", "--samples", "8"],
    );
    let m: serde_json::Value = serde_json::from_slice(&stdout).unwrap();
    assert_eq!(
        m["nodes_layout"].as_array().unwrap().len(),
        8,
        "5 walls, the light and two boxes"
    );
}

/// A real sample model with two UV sets (`MultiUVTest`, lightmap UVs in TEXCOORD_1) under a sky
/// given by a sidecar: every layer is written and the ambient layer is lit where covered.
#[test]
fn multi_uv_sample_bakes_under_a_sky() {
    let dir = tempfile::tempdir().unwrap();
    let src = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data/gltf/khronos/MultiUVTest/glTF-Binary/MultiUVTest.glb");
    let scene = dir.path().join("MultiUVTest.glb");
    std::fs::copy(&src, &scene).unwrap();
    std::fs::write(
        dir.path().join("MultiUVTest.kiln.toml"),
        "[sky]\nradiance = [1.0, 1.0, 1.0]\n",
    )
    .unwrap();
    let out = dir.path().join("out");
    let stdout = bake_json(&scene, &out, &["--preset", "preview"]);
    let m: serde_json::Value = serde_json::from_slice(&stdout).unwrap();
    let lm = &m["lightmaps"][0];
    assert!(lm["stats"]["covered_texels"].as_u64().unwrap() > 0);
    let ambient = formats::read_exr(
        out.join(lm["layers"]["ambient"]["file"].as_str().unwrap()),
        formats::Channels::Named(&["R", "A"]),
        &formats::ReadLimits::default(),
    )
    .unwrap();
    let lit = ambient
        .data
        .chunks_exact(2)
        .filter(|p| p[1] == 1.0)
        .all(|p| p[0] > 0.0);
    assert!(
        lit,
        "every valid texel of a cube under a white sky gets ambient light"
    );
}

/// Changing only a `[project]` setting re-projects without rebaking: the SH layer is reused
/// byte for byte and the ambient layer changes; changing `[bake]` bakes again.
#[test]
fn project_settings_do_not_rebake() {
    let dir = tempfile::tempdir().unwrap();
    let project = dir.path().join("demo");
    assert!(
        kiln()
            .arg("example")
            .arg(&project)
            .status()
            .unwrap()
            .success()
    );
    let scene = project.join("cornell.gltf");
    let out = project.join("out");
    let sidecar = project.join("cornell.kiln.toml");
    let base = std::fs::read_to_string(&sidecar).unwrap();
    let bake = || {
        let stdout = bake_json(&scene, &out, &["--preset", "preview", "--samples", "16"]);
        serde_json::from_slice::<serde_json::Value>(&stdout).unwrap()["lightmaps"][0].clone()
    };
    let first = bake();
    assert_eq!(first["stats"]["bake_reused"], false);
    std::fs::write(
        &sidecar,
        format!("{base}\n[project]\ndomain = \"sphere\"\n"),
    )
    .unwrap();
    let second = bake();
    assert_eq!(second["stats"]["bake_reused"], true);
    assert_eq!(
        second["layers"]["sh"]["blake3"],
        first["layers"]["sh"]["blake3"]
    );
    assert_ne!(
        second["layers"]["ambient"]["blake3"],
        first["layers"]["ambient"]["blake3"]
    );
    std::fs::write(&sidecar, base.replace("bounces = 4", "bounces = 3")).unwrap();
    assert_eq!(bake()["stats"]["bake_reused"], false);
}

/// Issue 12: every page's stats carry `project_anchor`, the fit's errors at the normal (against
/// the bake's E_N) and over the hemisphere (against the SH), before and after the anchor. On a
/// `kiln bake SCENE -o OUT --preset preview --json`: the manifest's first lightmap.
fn preview_lightmap(scene: &Path, out: &Path) -> serde_json::Value {
    let stdout = bake_json(scene, out, &["--preset", "preview"]);
    serde_json::from_slice::<serde_json::Value>(&stdout).unwrap()["lightmaps"][0].clone()
}

/// The sidecar of [`write_sun_quad`]: a sky of 0.05, 64 samples.
const SUN_QUAD_SIDECAR: &str = "[sky]\nradiance = [0.05, 0.05, 0.05]\n[bake]\nsamples = 64\n";

/// Writes `sun.gltf` (a 16x16 quad facing +Y under a white sun of illuminance 2 at 60 degrees
/// from its normal) and its sidecar [`SUN_QUAD_SIDECAR`] into `dir`; returns both paths.
fn write_sun_quad(dir: &Path) -> (std::path::PathBuf, std::path::PathBuf) {
    let scene = dir.join("sun.gltf");
    let mut b = scene::procedural::open_quad(16);
    b.lights.push(
        serde_json::json!({"type": "directional", "intensity": 2.0, "color": [1.0, 1.0, 1.0]}),
    );
    let a = 60f32.to_radians();
    let towards = glam::Vec3::new(a.sin(), a.cos(), 0.0);
    b.nodes
        .push(fixtures::light_node("sun", 0, glam::Vec3::Y, -towards));
    b.write(&scene).unwrap();
    let sidecar = dir.join("sun.kiln.toml");
    std::fs::write(&sidecar, SUN_QUAD_SIDECAR).unwrap();
    (scene, sidecar)
}

/// 16x16 quad under a sun of illuminance 2 at 60 degrees and a sky of 0.05 (the scene of
/// `crates/lightmap/tests/project.rs`), anchored by default: after, the pair meets E_N at every
/// normal (max relative error under 1e-5, f32 rounding); before, the unanchored fit misses it by
/// more than 3% on average (the L2 band limit of the sun); the anchor costs hemisphere error
/// (after >= before); nothing is rejected (E_N >= 0 and finite). Then `anchor = "none"` re-projects
/// without rebaking, with after equal to before and other ambient bytes.
#[test]
fn issue_12_manifest_stats_carry_the_anchor_errors() {
    let dir = tempfile::tempdir().unwrap();
    let (scene, sidecar) = write_sun_quad(dir.path());
    let out = dir.path().join("out");
    let bake = || preview_lightmap(&scene, &out);
    let first = bake();
    let s = &first["stats"]["project_anchor"];
    assert_eq!(s["anchor"], "normal", "{s}");
    let covered = first["stats"]["covered_texels"].as_u64().unwrap();
    assert_eq!(s["measured_texels"].as_u64(), Some(covered), "{s}");
    let f = |side: &str, key: &str| s[side][key].as_f64().unwrap();
    assert!(f("after", "normal_error_max") < 1e-5, "{s}");
    assert!(f("after", "normal_error_mean") <= f("after", "normal_error_max"));
    assert!(f("before", "normal_error_mean") > 0.03, "{s}");
    assert!(f("before", "normal_error_max") >= f("before", "normal_error_mean"));
    assert!(
        f("after", "hemisphere_error") >= f("before", "hemisphere_error"),
        "{s}"
    );
    assert!(f("before", "hemisphere_error") > 0.0, "{s}");
    assert_eq!(s["rejected"]["texels"], 0, "{s}");
    assert_eq!(s["rejected"]["negative_irradiance"], 0, "{s}");
    assert_eq!(s["rejected"]["non_finite_irradiance"], 0, "{s}");

    std::fs::write(
        &sidecar,
        format!("{SUN_QUAD_SIDECAR}[project]\nanchor = \"none\"\n"),
    )
    .unwrap();
    let second = bake();
    assert_eq!(second["stats"]["bake_reused"], true);
    let s2 = &second["stats"]["project_anchor"];
    assert_eq!(s2["anchor"], "none", "{s2}");
    assert_eq!(s2["before"], s2["after"], "{s2}");
    assert_eq!(s2["before"], s["before"], "{s2}");
    assert_ne!(
        second["layers"]["ambient"]["blake3"],
        first["layers"]["ambient"]["blake3"]
    );
}

/// Issue 12, step 2: the same sun-lit quad, `[project] lights` through the CLI. By default the
/// manifest's `project_lights` says every covered texel had the sun recorded and its pair lies on
/// it (`exact_texels` = covered: the sun carries 86% of the value at the normal); `lights = "sh"`
/// re-projects from the same bake (the light layer is a bake output, so the bake is reused)
/// with no light statistics and other direction bytes.
#[test]
fn issue_12_manifest_stats_carry_the_exact_lights() {
    let dir = tempfile::tempdir().unwrap();
    let (scene, sidecar) = write_sun_quad(dir.path());
    let out = dir.path().join("out");
    let bake = || preview_lightmap(&scene, &out);
    let first = bake();
    let l = &first["stats"]["project_lights"];
    let covered = first["stats"]["covered_texels"].as_u64().unwrap();
    assert_eq!(l["mode"], "exact", "{l}");
    assert_eq!(l["lit_texels"].as_u64(), Some(covered), "{l}");
    assert_eq!(l["exact_texels"].as_u64(), Some(covered), "{l}");
    assert_eq!(l["blended_texels"], 0, "{l}");

    std::fs::write(
        &sidecar,
        format!("{SUN_QUAD_SIDECAR}[project]\nlights = \"sh\"\n"),
    )
    .unwrap();
    let second = bake();
    assert_eq!(second["stats"]["bake_reused"], true);
    assert!(
        second["stats"]["project_lights"].is_null(),
        "{}",
        second["stats"]
    );
    assert_ne!(
        second["layers"]["direction"]["blake3"],
        first["layers"]["direction"]["blake3"]
    );
}

/// Issue 17: `[sky] exr` with an absolute path (or `../`) outside the level's folder is refused
/// with an error naming the setting as written, and nothing is read; `--allow-outside` reads
/// it, and the same file copied beside the level bakes without the flag.
#[test]
fn issue_17_a_sky_outside_the_level_folder_is_refused() {
    let sky = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data/hdri/sky.zip.exr")
        .canonicalize()
        .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let scene = write_quad_level(dir.path());
    let sidecar = dir.path().join("quad.kiln.toml");
    let settings = |exr: &str| {
        std::fs::write(
            &sidecar,
            format!("[sky]\nexr = {exr:?}\n[bake]\nsamples = 4\nbounces = 0\n"),
        )
        .unwrap()
    };
    settings(sky.to_str().unwrap());
    let out = dir.path().join("out");
    let run = kiln()
        .arg("bake")
        .arg(&scene)
        .arg("-o")
        .arg(&out)
        .args(["--preset", "preview"])
        .output()
        .unwrap();
    assert_eq!(run.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(stderr.contains("[sky] exr"), "{stderr}");
    assert!(stderr.contains("outside the level's folder"), "{stderr}");
    assert!(!out.join("manifest.json").exists());

    bake_json(&scene, &out, &["--preset", "preview", "--allow-outside"]);
    std::fs::copy(&sky, dir.path().join("sky.exr")).unwrap();
    settings("sky.exr");
    bake_json(&scene, &dir.path().join("out2"), &["--preset", "preview"]);
}

/// Issue 16: a level with no lightmap UVs (Khronos' Box: no `TEXCOORD_1`) and generation off
/// (`generate_lightmap_uvs = "never"`) bakes no page, and `kiln bake` still writes its manifest
/// into an OUT folder that did not exist yet (it failed with a temporary-file error before),
/// with no lightmaps and the warning on stderr.
#[test]
fn issue_16_a_level_without_lightmap_uvs_writes_its_manifest_into_a_new_out() {
    let dir = tempfile::tempdir().unwrap();
    let src = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data/gltf/khronos/Box/glTF-Embedded/Box.gltf");
    let scene = dir.path().join("Box.gltf");
    std::fs::copy(&src, &scene).unwrap();
    std::fs::write(
        dir.path().join("Box.kiln.toml"),
        "[import]\ngenerate_lightmap_uvs = \"never\"\n",
    )
    .unwrap();
    let out = dir.path().join("new/deeper/out");
    let run = kiln()
        .arg("bake")
        .arg(&scene)
        .arg("-o")
        .arg(&out)
        .args(["--preset", "preview"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    assert!(stderr.contains("TEXCOORD_1"), "{stderr}");
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["lightmaps"], serde_json::json!([]), "{manifest}");
}

/// Issue 16: a sky map holding NaN or infinite texels (like `BrightRingsNanInf.exr`) is refused
/// before anything is baked, naming the setting and the first bad texel; nothing is written.
#[test]
fn issue_16_a_sky_map_with_nan_or_inf_is_refused_naming_the_texel() {
    let dir = tempfile::tempdir().unwrap();
    let scene = write_quad_level(dir.path());
    for (bad, what) in [(f32::NAN, "NaN"), (f32::INFINITY, "inf")] {
        let (w, h) = (8usize, 4usize);
        let mut data = vec![0.5f32; w * h * 3];
        data[(2 * w + 5) * 3 + 1] = bad;
        let img = formats::Image::from_data(w, h, &["R", "G", "B"], data).unwrap();
        let bytes = formats::exr_to_bytes(&img, &formats::ExrOptions::f32()).unwrap();
        std::fs::write(dir.path().join("sky.exr"), bytes).unwrap();
        std::fs::write(
            dir.path().join("quad.kiln.toml"),
            "[sky]\nexr = \"sky.exr\"\n[bake]\nsamples = 4\n",
        )
        .unwrap();
        let out = dir.path().join(format!("out-{what}"));
        let run = kiln()
            .arg("bake")
            .arg(&scene)
            .arg("-o")
            .arg(&out)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert!(!run.status.success(), "{what}: {stderr}");
        assert!(
            stderr.contains("[sky]") && stderr.contains("(5, 2)") && stderr.contains(what),
            "{what}: {stderr}"
        );
        assert!(!out.join("manifest.json").exists());
    }
}

/// Issue 18: the `samples` layer says how each texel converged. Uncovered texels took no
/// sample; covered ones took whole rounds between the minimum and the maximum; a texel that
/// stopped before the maximum did so because its relative standard error was under the target
/// (the stopping rule asks that of a 99% upper bound, so of the estimate too); and the layer's
/// mean is the page's `samples_mean`.
#[test]
fn issue_18_the_samples_layer_says_how_each_texel_converged() {
    let dir = tempfile::tempdir().unwrap();
    let scene = write_quad_level(dir.path());
    std::fs::write(
        dir.path().join("quad.kiln.toml"),
        "[sky]\nradiance = [1.0, 0.8, 0.6]\n\
         [bake]\nsamples = 256\nmin_samples = 32\nerror_target = 0.05\n",
    )
    .unwrap();
    let out = dir.path().join("out");
    let m: serde_json::Value =
        serde_json::from_slice(&bake_json(&scene, &out, &["--preset", "preview"])).unwrap();
    let lm = &m["lightmaps"][0];
    let read = |layer: &str, channels: &[&str]| {
        let file = lm["layers"][layer]["file"].as_str().unwrap();
        formats::read_exr(
            out.join(file),
            formats::Channels::Named(channels),
            &formats::ReadLimits::default(),
        )
        .unwrap()
        .data
    };
    let s = read("samples", &["samples", "std_error", "relative_error"]);
    let coverage = read("coverage", &["Y"]);
    let (mut sum, mut covered, mut stopped) = (0.0f64, 0u64, 0u64);
    for (t, px) in s.chunks_exact(3).enumerate() {
        let (n, se, rel) = (px[0], px[1], px[2]);
        assert!(
            se >= 0.0 && rel >= 0.0 && se.is_finite() && rel.is_finite(),
            "{t}: {px:?}"
        );
        if coverage[t] == 0.0 {
            continue;
        }
        covered += 1;
        sum += f64::from(n);
        assert!(
            (32.0..=256.0).contains(&n) && n % 16.0 == 0.0,
            "texel {t}: {n} samples"
        );
        if n < 256.0 {
            stopped += 1;
            assert!(
                rel < 0.05,
                "texel {t} stopped at {n} samples with error {rel}"
            );
        }
    }
    assert!(
        covered > 0 && stopped > 0,
        "{covered} covered, {stopped} stopped early"
    );
    let mean = lm["stats"]["samples_mean"].as_f64().unwrap();
    assert!(
        (sum / covered as f64 - mean).abs() < 1e-9,
        "{} against {mean}",
        sum / covered as f64
    );
}

/// Several levels are a batch: each bakes into `OUT/<stem>/` with the bytes of its own `kiln
/// bake`; a broken level fails the command (exit 1, named) but not the other levels; two
/// levels that share a stem are refused before anything bakes.
#[test]
fn a_batch_bakes_each_level_into_its_folder_and_names_the_failures() {
    let dir = tempfile::tempdir().unwrap();
    let quad = write_quad_level(&mkdir(dir.path().join("a")));
    let broken = dir.path().join("broken.gltf");
    std::fs::write(&broken, b"{ not a level").unwrap();
    let single = dir.path().join("single");
    bake_json(&quad, &single, &["--preset", "preview"]);

    let out = dir.path().join("batch");
    let run = kiln()
        .arg("bake")
        .arg(&quad)
        .arg(&broken)
        .arg("-o")
        .arg(&out)
        .args(["--preset", "preview", "--json"])
        .output()
        .unwrap();
    assert_eq!(
        run.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(
        stderr.contains("1 of 2 levels failed") && stderr.contains("broken.gltf"),
        "{stderr}"
    );
    let report: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    assert_eq!(report["levels"][0]["lightmaps"], 1, "{report}");
    assert!(report["levels"][1]["error"].is_string(), "{report}");
    for layer in ["lm0/sh.exr", "lm0/irradiance.exr", "lm0/ambient.exr"] {
        let (a, b) = (single.join(layer), out.join("quad").join(layer));
        assert!(
            std::fs::read(&a).unwrap() == std::fs::read(&b).unwrap(),
            "{layer} differs"
        );
    }

    let twin = write_quad_level(&mkdir(dir.path().join("b")));
    let run = kiln()
        .arg("bake")
        .arg(&quad)
        .arg(&twin)
        .arg("-o")
        .arg(dir.path().join("twins"))
        .output()
        .unwrap();
    assert_eq!(run.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&run.stderr).contains("would both write"));
    assert!(!dir.path().join("twins").exists());
}

/// Creates the folder `p`, returns it.
fn mkdir(p: std::path::PathBuf) -> std::path::PathBuf {
    std::fs::create_dir_all(&p).unwrap();
    p
}
