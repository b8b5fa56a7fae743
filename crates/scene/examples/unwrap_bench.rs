//! Lightmap UV generation time against triangle count (issue 16), for `crates/scene/UNWRAP.md`.
//!
//! Measures [`scene::unwrap::unwrap_mesh`] (segmentation, LSCM/ARAP, packing) on UV spheres of
//! about 1k, 10k, 33k and 100k triangles packed into a 1024-texel side, best of 3 runs, and the
//! whole import of the two CAD assemblies in `../shared/data/gltf/large/` (no lightmap UVs) with
//! `generate_lightmap_uvs = "missing"` against `"never"`: the difference is the generation.
//! Utilization is uvunwrap's (chart surface over its `W x H` atlas) and the square's (UV area
//! over the `S x S` square the layout gives the node), which is what a lightmap page gets.
//!
//! ```sh
//! CARGO_TARGET_DIR=/tmp/target-uv cargo run -p scene --example unwrap_bench
//! ```

use std::path::Path;
use std::time::{Duration, Instant};

use glam::Vec3;

fn uv_area(indices: &[[u32; 3]], uvs: &[glam::Vec2]) -> f64 {
    indices
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| uvs[i as usize].as_dvec2());
            (b - a).perp_dot(c - a).abs() * 0.5
        })
        .sum()
}

fn main() {
    let threads = rayon::current_num_threads();
    println!("rayon threads: {threads}\n");
    println!(
        "| mesh | triangles | charts | time (best of 3) | uvunwrap utilization | square utilization |"
    );
    println!("|---|---:|---:|---:|---:|---:|");
    for (seg, rings) in [(23, 23), (71, 71), (129, 129), (224, 224)] {
        let p = scene::procedural::inward_sphere(seg, rings);
        let positions: Vec<Vec3> = p.positions.iter().map(|&q| q.into()).collect();
        let indices: Vec<[u32; 3]> = p
            .indices
            .unwrap()
            .chunks_exact(3)
            .map(|c| [c[0], c[1], c[2]])
            .collect();
        let mut best = Duration::MAX;
        let mut out = None;
        for _ in 0..3 {
            let t = Instant::now();
            let u = scene::unwrap::unwrap_mesh(
                &positions,
                &indices,
                scene::unwrap::Density::Side(1024),
                1024,
            )
            .unwrap();
            best = best.min(t.elapsed());
            out = Some(u);
        }
        let u = out.unwrap();
        println!(
            "| UV sphere {seg}x{rings} | {} | {} | {:.0} ms | {:.0}% | {:.0}% |",
            indices.len(),
            u.charts,
            best.as_secs_f64() * 1e3,
            u.utilization * 100.0,
            uv_area(&u.indices, &u.uvs) * 100.0
        );
    }

    let large = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/gltf/large");
    println!();
    println!(
        "| level | nodes generated | triangles | import, never | import, missing | generation | square utilization (area-weighted) |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|");
    for name in ["2CylinderEngine", "ReciprocatingSaw"] {
        let path = large.join(name).join(format!("{name}.gltf"));
        let bytes = match std::fs::read(&path) {
            Ok(b) => b,
            Err(e) => {
                println!("| {name} | not read: {e} | | | | | |");
                continue;
            }
        };
        let import = |mode: scene::GenerateLightmapUvs| {
            let mut settings = scene::LevelSettings::default();
            settings.import.generate_lightmap_uvs = mode;
            let t = Instant::now();
            let level = scene::import_bytes(&bytes, &path, settings);
            (level, t.elapsed())
        };
        let (never, t_never) = import(scene::GenerateLightmapUvs::Never);
        let (missing, t_missing) = import(scene::GenerateLightmapUvs::Missing);
        let (Ok(never), Ok(missing)) = (never, missing) else {
            println!("| {name} | import failed | | | | | |");
            continue;
        };
        let generated: Vec<&scene::Node> = missing
            .nodes
            .iter()
            .filter(|n| n.generated_lightmap_uvs)
            .collect();
        let failed = missing
            .warnings
            .iter()
            .filter(|w| w.message.contains("generation failed"))
            .count();
        let (mut covered, mut weight) = (0.0, 0.0);
        for n in &generated {
            let w = n.indices.len() as f64;
            covered += uv_area(&n.indices, n.lightmap_uvs.as_ref().unwrap()) * w;
            weight += w;
        }
        println!(
            "| {name} | {} of {}{} | {} | {:.2} s | {:.2} s | {:.2} s | {:.0}% |",
            generated.len(),
            missing.nodes.len(),
            if failed > 0 {
                format!(" ({failed} failed)")
            } else {
                String::new()
            },
            never.triangle_count(),
            t_never.as_secs_f64(),
            t_missing.as_secs_f64(),
            (t_missing.saturating_sub(t_never)).as_secs_f64(),
            covered / weight.max(1.0) * 100.0
        );
    }
}
