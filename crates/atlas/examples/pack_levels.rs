//! The packing benchmark: pages, utilization and layout time on real and procedural levels.
//!
//! `cargo run --release -p atlas --example pack_levels [-- --markdown]`
//!
//! Utilization is the charts' surface in texels (each triangle's lightmap UV area through its
//! region's `scale_offset`) over the texels of all pages: what the bake pays for against what it
//! fills; region texels are the nodes' rectangles (the rest of a page is padding and what the
//! packer left). (The conservative raster covers a little more: `kiln inspect` reports that per page.)
//! `rescaled` counts the charts of nodes whose density was lowered to fit a page. Times are the
//! layout alone (the import, with its UV generation, is not counted).
//!
//! The CAD assemblies in `../shared/data/gltf/large/` are in millimetres: at the default 16
//! texels per unit they would need hundreds of pages (a bake no one runs), so they are also
//! laid out at 1 and 4 texels per millimetre, densities a user would set for them in the
//! sidecar.

use std::path::{Path, PathBuf};
use std::time::Instant;

use scene::LevelSettings;

struct Level {
    name: String,
    scene: scene::Scene,
}

fn shared(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data")
        .join(rel)
}

fn from_file(name: &str, rel: &str, texels_per_unit: Option<f32>) -> Option<Level> {
    let path = shared(rel);
    let bytes = std::fs::read(&path)
        .map_err(|e| eprintln!("skipping {name}: {}: {e}", path.display()))
        .ok()?;
    let mut settings = LevelSettings::default();
    if let Some(t) = texels_per_unit {
        settings.layout.texels_per_unit = t;
    }
    match scene::import_bytes(&bytes, &path, settings) {
        Ok(scene) => Some(Level {
            name: name.into(),
            scene,
        }),
        Err(e) => {
            eprintln!("skipping {name}: {e}");
            None
        }
    }
}

fn main() {
    let markdown = std::env::args().any(|a| a == "--markdown");
    let mut levels = vec![
        Level {
            name: "500 mixed quads and generated boxes (procedural)".into(),
            scene: fixtures::import(&fixtures::mixed_instances(500, 2, 1)).unwrap(),
        },
        Level {
            name: "500 mixed, a third artist boxes (procedural)".into(),
            scene: fixtures::import(&fixtures::mixed_instances(500, 3, 1)).unwrap(),
        },
        Level {
            name: "Cornell box (procedural, 64 per wall)".into(),
            scene: fixtures::import(&fixtures::cornell_box(64)).unwrap(),
        },
    ];
    let files = [
        (
            "SimpleInstancing (Khronos)",
            "gltf/khronos/SimpleInstancing/glTF/SimpleInstancing.gltf",
            None,
        ),
        (
            "2CylinderEngine, 16 per mm (default)",
            "gltf/large/2CylinderEngine/2CylinderEngine.gltf",
            None,
        ),
        (
            "2CylinderEngine, 1 per mm",
            "gltf/large/2CylinderEngine/2CylinderEngine.gltf",
            Some(1.0),
        ),
        (
            "2CylinderEngine, 4 per mm",
            "gltf/large/2CylinderEngine/2CylinderEngine.gltf",
            Some(4.0),
        ),
        (
            "ReciprocatingSaw, 16 per mm (default)",
            "gltf/large/ReciprocatingSaw/ReciprocatingSaw.gltf",
            None,
        ),
        (
            "ReciprocatingSaw, 1 per mm",
            "gltf/large/ReciprocatingSaw/ReciprocatingSaw.gltf",
            Some(1.0),
        ),
        (
            "ReciprocatingSaw, 4 per mm",
            "gltf/large/ReciprocatingSaw/ReciprocatingSaw.gltf",
            Some(4.0),
        ),
    ];
    levels.extend(
        files
            .iter()
            .filter_map(|&(name, rel, t)| from_file(name, rel, t)),
    );

    if markdown {
        println!(
            "| level | nodes | charts | pages | page texels | region texels | chart texels | utilization | rescaled charts | layout ms |"
        );
        println!("|---|---|---|---|---|---|---|---|---|---|");
    }
    for level in &levels {
        let start = Instant::now();
        let layout = atlas::layout(&level.scene);
        let ms = start.elapsed().as_secs_f64() * 1e3;
        let s = &level.scene.settings.layout;
        layout.validate(s.page_size, s.padding).unwrap();
        let page_texels: f64 = layout
            .pages
            .iter()
            .map(|p| p.width as f64 * p.height as f64)
            .sum();
        let mut chart_texels = 0.0;
        for (node, region) in level.scene.nodes.iter().zip(&layout.regions) {
            let (Some(r), Some(uvs)) = (region, &node.lightmap_uvs) else {
                continue;
            };
            let p = &layout.pages[r.page];
            let (ku, kv) = (
                r.scale_offset[0] as f64 * p.width as f64,
                r.scale_offset[1] as f64 * p.height as f64,
            );
            for t in &node.indices {
                let [a, b, c] = t.map(|i| uvs[i as usize].as_dvec2());
                chart_texels += (b - a).perp_dot(c - a).abs() * 0.5 * ku * kv;
            }
        }
        let region_texels: f64 = (layout.regions.iter().flatten())
            .map(|r| r.width as f64 * r.height as f64)
            .sum();
        let (rescaled, charts) = layout.rescaled_charts();
        let nodes = layout.regions.iter().flatten().count();
        let util = 100.0 * chart_texels / page_texels.max(1.0);
        let resc = 100.0 * rescaled as f64 / charts.max(1) as f64;
        if markdown {
            println!(
                "| {} | {nodes} | {charts} | {} | {page_texels:.0} | {region_texels:.0} | {chart_texels:.0} | {util:.1}% | {rescaled} ({resc:.1}%) | {ms:.1} |",
                level.name,
                layout.pages.len()
            );
        } else {
            println!(
                "{:40} {nodes:5} nodes {charts:6} charts {:4} pages {util:5.1}% used, {rescaled} charts rescaled ({resc:.1}%), {ms:.1} ms",
                level.name,
                layout.pages.len()
            );
        }
    }
}
