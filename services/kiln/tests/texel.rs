//! The texel query (`GET /v1/levels/{id}/texel`) answered from a published manifest's layers
//! alone (issue 14, step 2): no import, seam membership from the `seam_texels` layer and its
//! error at each stage from the `seam_error` layer (issue 18).

use std::path::Path;

use kiln::level::{BakeOptions, Confine, Level};
use kiln::preset::Preset;
use kiln::serve::{DecodedLayers, texel_report};
use scene::procedural::{GltfBuilder, NodeSpec, material};

/// A cut cylinder (one seam, its cut along the chart's u = 0 and u = 1 edges) under a sky.
fn write_level(dir: &Path) -> std::path::PathBuf {
    let mut b = GltfBuilder::default();
    b.materials
        .push(material("paint", [0.7, 0.7, 0.7], [0.0; 3], true));
    let mut prim = scene::procedural::cut_cylinder(32, 8);
    prim.material = Some(0);
    let m = b.add_mesh("cylinder", prim);
    b.nodes.push(NodeSpec::mesh("cylinder", m).resolution(32));
    let path = dir.join("level.gltf");
    std::fs::write(&path, b.to_gltf_embedded()).unwrap();
    std::fs::write(
        dir.join("level.kiln.toml"),
        "[sky]\nradiance = [0.8, 0.9, 1.0]\n[bake]\nsamples = 4\nbounces = 0\n\
         [compress]\nquality = \"very_fast\"\n",
    )
    .unwrap();
    path
}

/// Bakes the level at `path` at the preview preset on one thread into a store under `dir`.
fn bake(dir: &Path, path: &Path) -> (Level, cas::Store, proto::Manifest) {
    let options = BakeOptions {
        preset: Preset::Preview,
        samples: None,
        bounces: None,
        threads: Some(1),
        confine: Confine::LevelFolder,
    };
    let store = cas::Store::open(dir.join("cas")).unwrap();
    let level = Level::load(path, &options, &store).unwrap();
    let (manifest, _) = kiln::bake::run_level(
        &level,
        &store,
        &pipeline::RunControl::new(),
        &pipeline::NoEvents,
        &|_| {},
    )
    .unwrap();
    (level, store, manifest)
}

/// Every texel's seam membership from the published `seam_texels` layer equals a brute-force
/// count over the level's stitching points (`stitch::stitching_points`: points whose either
/// footprint reads the texel with weight > 0), the seam error layer is 0 off the seams and
/// after stitching equals its recomputation from the published `ambient` layer (the stitched
/// map), the report has every EXR stage, and answering
/// every texel of the page imports nothing (`kiln::level::loads` unchanged).
#[test]
fn issue_14_texel_query_reads_the_published_layers_only() {
    let dir = tempfile::tempdir().unwrap();
    let path = write_level(dir.path());
    let (level, store, manifest) = bake(dir.path(), &path);
    let page = &manifest.lightmaps[0];
    assert!(
        page.layers.contains_key("seam_texels"),
        "{:?}",
        page.layers.keys()
    );

    // Brute force: per texel, the stitching points reading it.
    let (w, h) = (page.width, page.height);
    let mut expected = vec![0u32; (w * h) as usize];
    for p in stitch::stitching_points(&level.seams, &level.stitch) {
        let mut read: Vec<u32> = Vec::new();
        for (side_page, side) in [(p.page_a, &p.a), (p.page_b, &p.b)] {
            if side_page == 0 {
                read.extend(side.iter().filter(|&&(_, wt)| wt > 0.0).map(|&(t, _)| t));
            }
        }
        read.sort_unstable();
        read.dedup();
        for t in read {
            expected[t as usize] += 1;
        }
    }
    assert!(
        expected.iter().filter(|&&n| n > 0).count() > 16,
        "the seam reads texels"
    );

    // The seam error layer, recomputed from the published stitched `ambient` layer: per texel
    // the worst stitching point reading it, relative to the stitched map's seam norm.
    let ambient = formats::exr_from_bytes(
        &store
            .get(&page.layers["ambient"].blake3.parse().unwrap())
            .unwrap(),
        formats::Channels::Named(&["R", "G", "B"]),
        &formats::ReadLimits::default(),
    )
    .unwrap();
    let maps = [stitch::PageMap {
        width: w,
        height: h,
        channels: 3,
        data: ambient.data,
    }];
    let points = stitch::stitching_points(&level.seams, &level.stitch);
    let norm = stitch::seam_norm(&points, &maps);
    let stitched = stitch::texel_errors(
        &points,
        &stitch::point_errors(&points, &maps, norm),
        &[[w, h]],
    );

    let decoded = DecodedLayers::default();
    let loads = kiln::level::loads();
    for y in 0..h {
        for x in 0..w {
            let r = texel_report(&manifest, &store, &decoded, &page.id, x, y).unwrap();
            let n = expected[(y * w + x) as usize];
            assert_eq!(r["seam"]["stitching_points"], n, "texel ({x}, {y}): {r}");
            assert_eq!(r["seam"]["member"], n > 0, "texel ({x}, {y})");
            // Off the seam every stage's error is 0; on it, before stitching it is not, and
            // after stitching it is the recomputed value (to half precision).
            let error = &r["stages"]["seam_error"];
            let e = |c: &str| error[c].as_f64().unwrap_or_else(|| panic!("{c}: {r}"));
            for layer in ["ambient", "directional"] {
                for stage in ["projected", "stitched", "compressed", "restitched"] {
                    let v = e(&format!("{layer}.{stage}"));
                    assert!(
                        v >= 0.0 && (n > 0 || v == 0.0),
                        "({x}, {y}) {layer}.{stage}: {r}"
                    );
                }
            }
            assert_eq!(e("ambient.projected") > 0.0, n > 0, "({x}, {y}): {r}");
            let want = f64::from(stitched[0][(y * w + x) as usize]);
            let got = e("ambient.stitched");
            assert!(
                (got - want).abs() <= 1e-3 * want + 1e-7,
                "({x}, {y}): {got} vs {want}"
            );
            if n > 0 {
                assert_eq!(&r["seam"]["error"], error, "({x}, {y})");
            }
            for stage in [
                "sh",
                "coverage",
                "irradiance",
                "ambient",
                "direction",
                "samples",
                "frame",
            ] {
                assert!(r["stages"][stage].is_object(), "{stage}: {r}");
            }
            // The texel's own sample count is the samples layer's, and a covered texel has some.
            let s = &r["samples"];
            assert_eq!(
                s["texel"], r["stages"]["samples"]["samples"],
                "({x}, {y}): {r}"
            );
            if r["stages"]["coverage"]["Y"].as_f64() == Some(1.0) {
                assert!(s["texel"].as_f64().unwrap() > 0.0, "({x}, {y}): {r}");
                // The frame layer: a finite position and a unit normal (to half precision).
                let v = |k: &str| -> Vec<f64> {
                    let a = r[k].as_array().unwrap_or_else(|| panic!("{k}: {r}"));
                    a.iter().map(|c| c.as_f64().unwrap()).collect()
                };
                assert!(v("position").iter().all(|c| c.is_finite()), "{r}");
                let len = v("normal").iter().map(|c| c * c).sum::<f64>().sqrt();
                assert!((len - 1.0).abs() < 2e-3, "({x}, {y}): |normal| {len}");
            }
        }
    }
    assert_eq!(
        kiln::level::loads(),
        loads,
        "the texel query imported the level"
    );
    // Outside the page: a clear not-found, not a panic.
    assert!(texel_report(&manifest, &store, &decoded, &page.id, w, 0).is_err());
    assert!(texel_report(&manifest, &store, &decoded, "nope", 0, 0).is_err());
}

/// The layer's parser refuses what is not a `kiln.seam-texels/1` document, naming the field.
#[test]
fn seam_texels_layer_parse_errors_name_the_field() {
    use kiln::stitching::{SeamTexels, seam_texels_json};
    let ok = SeamTexels::parse(&seam_texels_json(8, 4, &[(3, 1), (9, 2)])).unwrap();
    assert_eq!(
        (ok.points(3, 0), ok.points(1, 1), ok.points(2, 1)),
        (1, 2, 0)
    );
    for (doc, what) in [
        (r#"{"format":"x","width":8,"texels":[]}"#, "format"),
        (r#"{"format":"kiln.seam-texels/1","texels":[]}"#, "/width"),
        (
            r#"{"format":"kiln.seam-texels/1","width":8,"texels":[[1]]}"#,
            "/texels/0",
        ),
        (
            r#"{"format":"kiln.seam-texels/1","width":8,"texels":[[2,1],[1,1]]}"#,
            "sorted",
        ),
        ("not json", "seam_texels"),
    ] {
        let e = format!("{:#}", SeamTexels::parse(doc.as_bytes()).unwrap_err());
        assert!(e.contains(what), "{doc}: {e}");
    }
}

/// Issue 18: the `seam_error` layer has the stages the level ran. With re-stitching off
/// (`[compress] restitch = false`) it holds the stitch job's two stages per layer and nothing
/// of compression; with stitching off, the level publishes no `seam_error` layer at all.
#[test]
fn issue_18_the_seam_error_layer_has_the_stages_the_level_ran() {
    let stages_of = |extra: &str| -> Option<Vec<String>> {
        let dir = tempfile::tempdir().unwrap();
        let path = write_level(dir.path());
        let sidecar = dir.path().join("level.kiln.toml");
        let text = std::fs::read_to_string(&sidecar).unwrap();
        std::fs::write(&sidecar, format!("{text}{extra}")).unwrap();
        let (_, store, manifest) = bake(dir.path(), &path);
        let layer = manifest.lightmaps[0].layers.get("seam_error")?;
        let bytes = store.get(&layer.blake3.parse().unwrap()).unwrap();
        let img = formats::exr_from_bytes(
            &bytes,
            formats::Channels::All,
            &formats::ReadLimits::default(),
        )
        .unwrap();
        Some(img.channels)
    };
    let no_restitch = stages_of("restitch = false\n").expect("a level with seams has the layer");
    assert_eq!(
        no_restitch,
        [
            "ambient.projected",
            "ambient.stitched",
            "directional.projected",
            "directional.stitched"
        ]
    );
    assert_eq!(stages_of("[stitch]\nenabled = false\n"), None);
}
