//! Issue 14, bake tiles: a page's bake is tile jobs plus a merge; any tiling gives the same
//! bytes, and a tile's key changes when and only when its texels, the level or the bake
//! settings change.

use std::collections::BTreeMap;
use std::path::Path;

use kiln::level::{BakeOptions, Confine, Level};
use kiln::preset::Preset;
use pipeline::{JobKey, JobKind};

/// The example Cornell box in `dir` with its sidecar's settings and `bake` added to its
/// `[bake]` table, `rest` after it.
fn cornell(dir: &Path, bake: &str, rest: &str) -> std::path::PathBuf {
    kiln::example::write_project(dir).unwrap();
    write_sidecar(dir, bake, rest);
    dir.join("cornell.gltf")
}

fn write_sidecar(dir: &Path, bake: &str, rest: &str) {
    std::fs::write(
        dir.join("cornell.kiln.toml"),
        format!(
            "[layout]\npage_size = 512\npadding = 4\n[bake]\nbounces = 4\n{bake}\n\
             [sky]\nradiance = [0.0, 0.0, 0.0]\n{rest}"
        ),
    )
    .unwrap();
}

/// A level's run: every layer's digest by `page/layer`, and every bake tile's key by its texel
/// range `(page, start, end)`.
struct Run {
    layers: BTreeMap<String, String>,
    tiles: BTreeMap<(u64, u64, u64), JobKey>,
}

fn run(level_path: &Path, store: &cas::Store) -> Run {
    let options = BakeOptions {
        preset: Preset::Preview,
        samples: Some(16),
        bounces: None,
        threads: Some(2),
        confine: Confine::LevelFolder,
    };
    let level = Level::load(level_path, &options, store).unwrap();
    let (manifest, report) = kiln::bake::run_level(
        &level,
        store,
        &pipeline::RunControl::new(),
        &pipeline::NoEvents,
        &|_| {},
    )
    .unwrap();
    // The same plan as the run's (planning is deterministic), for the tiles' parameters.
    let plan = kiln::plan::plan(&level);
    let mut tiles = BTreeMap::new();
    for o in report.jobs.iter().filter(|o| o.kind == JobKind::BakeTile) {
        let p = &plan.graph.get(o.job).unwrap().params;
        let get = |k: &str| p.get_u64(k).unwrap();
        tiles.insert((get("page"), get("start"), get("end")), o.key.unwrap());
    }
    let mut layers = BTreeMap::new();
    for page in &manifest.lightmaps {
        for (name, l) in &page.layers {
            layers.insert(format!("{}/{name}", page.id), l.blake3.clone());
        }
    }
    Run { layers, tiles }
}

/// One tile per page, tiles of 64 texels, of 512, and the default: the same digest for every
/// layer of every page (bake, projection, stitching, compression, package), with tile counts
/// that differ.
#[test]
fn any_tile_size_gives_the_same_layers() {
    let mut runs = Vec::new();
    for tile_texels in ["0", "64", "512", ""] {
        let dir = tempfile::tempdir().unwrap();
        let bake = if tile_texels.is_empty() {
            String::new()
        } else {
            format!("tile_texels = {tile_texels}")
        };
        let path = cornell(dir.path(), &bake, "");
        let store = cas::Store::open(dir.path().join("cas")).unwrap();
        runs.push((tile_texels, run(&path, &store)));
    }
    let (_, first) = &runs[0];
    assert!(first.layers.len() > 8, "{:?}", first.layers.keys());
    let pages = first.layers.keys().filter(|k| k.ends_with("/sh")).count();
    assert_eq!(
        first.tiles.len(),
        pages,
        "tile_texels = 0: one tile per page"
    );
    for (t, r) in &runs[1..] {
        assert_eq!(&r.layers, &first.layers, "tile_texels = {t}");
    }
    let counts: Vec<usize> = runs.iter().map(|(_, r)| r.tiles.len()).collect();
    assert!(counts[1] > counts[2] && counts[2] > counts[0], "{counts:?}");
}

/// A tile's key: the same for the same texels, level and bake settings, whatever else changes
/// (a `[project]` setting); new when its range, the bake's settings or the level's content
/// change.
#[test]
fn a_tile_key_follows_its_texels_the_level_and_the_bake_settings() {
    let dir = tempfile::tempdir().unwrap();
    let store = cas::Store::open(dir.path().join("cas")).unwrap();
    let path = cornell(dir.path(), "", "");
    let with = |bake: &str, rest: &str| {
        write_sidecar(dir.path(), bake, rest);
        run(&path, &store).tiles
    };
    let a = with("tile_texels = 256", "");
    assert!(a.len() > 2, "{a:?}");
    // Another projection: no tile changes.
    let b = with("tile_texels = 256", "[project]\ndomain = \"sphere\"\n");
    assert_eq!(a, b);
    // Other tile sizes: other ranges, other keys; back to the first size, the first keys.
    let c = with("tile_texels = 1024", "");
    assert!(c.len() < a.len(), "{a:?} {c:?}");
    for (r, k) in &c {
        assert_eq!(a.contains_key(r), a.values().any(|v| v == k), "{r:?}");
    }
    assert_eq!(with("tile_texels = 256", ""), a);
    // Another seed: every tile key is new, the ranges the same.
    let d = with("tile_texels = 256\nseed = 5", "");
    assert_eq!(d.keys().collect::<Vec<_>>(), a.keys().collect::<Vec<_>>());
    assert!(d.iter().all(|(r, k)| a[r] != *k));
    // Another level content (a wall's albedo): every tile key is new.
    let gltf = std::fs::read_to_string(&path).unwrap();
    let mut root: serde_json::Value = serde_json::from_str(&gltf).unwrap();
    root["materials"][0]["pbrMetallicRoughness"]["baseColorFactor"] =
        serde_json::json!([0.5, 0.4, 0.3, 1.0]);
    std::fs::write(&path, serde_json::to_vec(&root).unwrap()).unwrap();
    let e = with("tile_texels = 256", "");
    assert!(e.iter().all(|(r, k)| a.get(r) != Some(k)), "{e:?}");
}
