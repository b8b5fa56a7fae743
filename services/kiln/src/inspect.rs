//! `kiln inspect`: import, layout, rasters and seams, summarized.

use std::fmt::Write as _;
use std::path::Path;

use proto::{InspectReport, LightmapSummary, NodeLayout, SeamSummary};

/// The most warnings listed for chart overlaps of one page.
const MAX_OVERLAP_LINES: usize = 8;

/// The level's import, layout, rasters and seams, summarized: the same jobs as a bake's, run
/// or answered by the cache (`cache`, else the level's own if it was baked, else a temporary
/// one: [`crate::cache::open_for_reading`]), so an inspect after a bake imports nothing.
pub fn inspect(
    path: &Path,
    confine: &crate::level::Confine,
    cache: Option<&Path>,
) -> anyhow::Result<InspectReport> {
    let (store, _temporary) = crate::cache::open_for_reading(path, cache)?;
    let options = crate::level::BakeOptions {
        preset: crate::preset::Preset::Draft,
        samples: None,
        bounces: None,
        threads: None,
        confine: confine.clone(),
    };
    let loaded = crate::level::Level::load(path, &options, &store)?;
    let (rasters, raster_jobs) = loaded.rasters(&store)?;
    let mut timings = std::collections::BTreeMap::new();
    for o in &loaded.front.jobs {
        timings.insert(o.kind.as_str().to_owned(), o.seconds);
    }
    timings.insert(
        "raster".to_owned(),
        raster_jobs.iter().map(|o| o.seconds).sum(),
    );
    let (level, layout) = (&*loaded.scene, &*loaded.layout);
    let light = loaded.light_warning();
    let mut warnings: Vec<String> = level
        .warnings
        .iter()
        .chain(&layout.warnings)
        .chain(&light)
        .map(|w| w.to_string())
        .collect();
    let mut lightmaps = Vec::new();
    for (p, (page, raster)) in layout.pages.iter().zip(&rasters).enumerate() {
        for o in raster.overlaps.iter().take(MAX_OVERLAP_LINES) {
            warnings.push(format!("lightmap {:?}: charts {} and {} claim the same {} texel(s) (overlapping UVs or charts closer than a texel); chart {} keeps them", page.id, o.kept, o.dropped, o.texels, o.kept));
        }
        if raster.overlaps.len() > MAX_OVERLAP_LINES {
            warnings.push(format!(
                "lightmap {:?}: {} more overlapping chart pairs",
                page.id,
                raster.overlaps.len() - MAX_OVERLAP_LINES
            ));
        }
        if raster.degenerate_triangles > 0 {
            warnings.push(format!("lightmap {:?}: {} triangle(s) have zero area in lightmap UV space and get no texels", page.id, raster.degenerate_triangles));
        }
        lightmaps.push(LightmapSummary {
            id: page.id.clone(),
            width: page.width,
            height: page.height,
            charts: page.charts,
            covered_texels: raster.covered_texels(),
            utilization: raster.covered_texels() as f64
                / (f64::from(page.width) * f64::from(page.height)).max(1.0),
            seam_edges: 0,
            rescaled_charts: (layout.regions.iter().flatten())
                .filter(|r| r.page == p && r.rescaled)
                .map(|r| r.chart_count)
                .sum(),
        });
    }
    let found = &*loaded.seams;
    for (l, n) in lightmaps
        .iter_mut()
        .zip(crate::stitching::edges_per_page(found))
    {
        l.seam_edges = n;
    }
    let seams = SeamSummary {
        edges: found.edges.len(),
        across_pages: found.edges.iter().filter(|e| e.a.page != e.b.page).count(),
    };
    let nodes_layout = crate::inspect::nodes_layout(level, layout);
    Ok(InspectReport {
        scene: path.display().to_string(),
        digest: loaded.digests.level.clone(),
        nodes: level.nodes.len(),
        meshes: level.mesh_count,
        triangles: level.triangle_count(),
        lights: level.lights.len(),
        lightmaps,
        nodes_layout,
        warnings,
        seams,
        timings,
    })
}

/// Where each baked node's region is, in scene order (the manifest's and the report's
/// `nodes_layout`).
pub fn nodes_layout(level: &scene::Scene, layout: &atlas::Layout) -> Vec<NodeLayout> {
    level
        .nodes
        .iter()
        .zip(&layout.regions)
        .filter_map(|(n, r)| {
            r.as_ref().map(|r| NodeLayout {
                name: n.name.clone(),
                node: n.gltf_index,
                lightmap: layout.pages[r.page].id.clone(),
                scale_offset: r.scale_offset,
            })
        })
        .collect()
}

/// The readable summary.
pub fn render(r: &InspectReport) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "{}", r.scene);
    let _ = writeln!(s, "  digest     {}", r.digest);
    let _ = writeln!(
        s,
        "  nodes      {} ({} meshes, {} triangles)",
        r.nodes, r.meshes, r.triangles
    );
    let _ = writeln!(s, "  lights     {}", r.lights);
    let _ = writeln!(s, "  lightmaps  {}", r.lightmaps.len());
    let _ = writeln!(
        s,
        "  seams      {} edges ({} across pages)",
        r.seams.edges, r.seams.across_pages
    );
    for l in &r.lightmaps {
        let pct = 100.0 * l.utilization;
        let _ = writeln!(
            s,
            "    {:<12} {:>5} x {:<5} {:>4} charts  {:>9} covered texels ({pct:.1}%)  {:>6} seam edges{}",
            l.id,
            l.width,
            l.height,
            l.charts,
            l.covered_texels,
            l.seam_edges,
            if l.rescaled_charts > 0 {
                format!("  {} charts rescaled", l.rescaled_charts)
            } else {
                String::new()
            }
        );
    }
    if !r.nodes_layout.is_empty() {
        let _ = writeln!(s, "  layout");
        for n in &r.nodes_layout {
            let [a, b, c, d] = n.scale_offset;
            let _ = writeln!(
                s,
                "    {:<24} {:<12} scale ({a:.4}, {b:.4}) offset ({c:.4}, {d:.4})",
                n.name, n.lightmap
            );
        }
    }
    if !r.warnings.is_empty() {
        let _ = writeln!(s, "  warnings   {}", r.warnings.len());
        for w in &r.warnings {
            let _ = writeln!(s, "    - {w}");
        }
    }
    s
}
