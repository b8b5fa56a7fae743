//! Issue 16, item 1: the atlas packs tightly, in world units, and keeps charts on blocks of
//! their own. These tests read the layout through the raster (the texels a bake computes).

use std::collections::BTreeSet;

use scene::LevelSettings;

/// A builder's level at `texels_per_unit`, through the real importer.
fn import(b: &scene::procedural::GltfBuilder, texels_per_unit: f32) -> scene::Scene {
    let mut settings = LevelSettings::default();
    settings.layout.texels_per_unit = texels_per_unit;
    fixtures::import_with(b, settings).unwrap()
}

fn rasters(level: &scene::Scene, layout: &atlas::Layout) -> Vec<texel::PageRaster> {
    (0..layout.pages.len())
        .map(|p| texel::rasterize_page(level, layout, p))
        .collect()
}

/// 500 quads and generated boxes of sizes spread over a factor of 16 cover at least 60% of the
/// pages' texels at the default density, none of them rescaled; and no 4x4 block (what BC6H
/// fits one pair of endpoints to) holds covered texels of two charts.
#[test]
fn mixed_sizes_cover_most_of_their_pages_on_blocks_of_their_own() {
    let level = import(&fixtures::mixed_instances(500, 2, 1), 16.0);
    let layout = atlas::layout(&level);
    let s = &level.settings.layout;
    layout.validate(s.page_size, s.padding).unwrap();
    assert_eq!(layout.rescaled_charts().0, 0);
    let rasters = rasters(&level, &layout);
    let (mut covered, mut texels) = (0usize, 0usize);
    for (page, raster) in layout.pages.iter().zip(&rasters) {
        assert!(raster.overlaps.is_empty(), "{:?}", raster.overlaps);
        covered += raster.covered_texels();
        texels += (page.width * page.height) as usize;
        for by in 0..page.height / 4 {
            for bx in 0..page.width / 4 {
                let charts: BTreeSet<u32> = (0..16)
                    .map(|i| {
                        raster.chart[((4 * by + i / 4) * page.width + 4 * bx + i % 4) as usize]
                    })
                    .filter(|&c| c != texel::UNCOVERED)
                    .collect();
                assert!(
                    charts.len() <= 1,
                    "page {} block ({bx}, {by}) holds charts {charts:?}",
                    page.id
                );
            }
        }
    }
    let utilization = covered as f64 / texels as f64;
    eprintln!(
        "{} pages, {covered} of {texels} texels covered ({:.1}%)",
        layout.pages.len(),
        100.0 * utilization
    );
    assert!(utilization >= 0.6, "{utilization}");
}

/// A level modelled in centimetres (every node 100 times larger and farther) at 0.16 texels per
/// unit is laid out as the same level in metres at 16: the density is per world unit, and
/// nothing else in the layout depends on the scene's size.
#[test]
fn centimetres_and_metres_give_the_same_layout() {
    let metres = fixtures::mixed_instances(60, 2, 7);
    let mut centimetres = metres.clone();
    for n in &mut centimetres.nodes {
        n.translation = n.translation.map(|x| 100.0 * x);
        n.scale = n.scale.map(|x| 100.0 * x);
    }
    let (m, cm) = (import(&metres, 16.0), import(&centimetres, 0.16));
    let (lm, lcm) = (atlas::layout(&m), atlas::layout(&cm));
    assert_eq!(lm.pages, lcm.pages);
    for (a, b) in lm.regions.iter().zip(&lcm.regions) {
        let (a, b) = (a.as_ref().unwrap(), b.as_ref().unwrap());
        assert_eq!(
            (a.page, a.bounds(), a.scale, a.offset),
            (b.page, b.bounds(), b.scale, b.offset)
        );
    }
    // The generated UVs agree to float rounding (uvunwrap computes in f32 from the density).
    for (a, b) in m.nodes.iter().zip(&cm.nodes) {
        let (a, b) = (
            a.lightmap_uvs.as_ref().unwrap(),
            b.lightmap_uvs.as_ref().unwrap(),
        );
        assert_eq!(a.len(), b.len());
        assert!(
            a.iter()
                .zip(b)
                .all(|(p, q)| (*p - *q).abs().max_element() < 1e-5)
        );
    }
}

/// A node far larger than a page at the level's density is scaled down to the page, counted as
/// rescaled and named in a warning; the others keep their density.
#[test]
fn a_node_past_the_page_size_is_rescaled_and_named() {
    let mut b = fixtures::mixed_instances(6, 1, 3);
    b.nodes[2].scale = [200.0; 3];
    let level = import(&b, 16.0);
    let layout = atlas::layout(&level);
    let r = layout.regions[2].as_ref().unwrap();
    assert!(r.rescaled);
    assert_eq!(r.width.max(r.height), level.settings.layout.page_size);
    assert_eq!(layout.rescaled_charts(), (1, 6));
    assert!(
        layout
            .warnings
            .iter()
            .any(|w| w.subject == "node \"node 2\"" && w.message.contains("scaled down")),
        "{:?}",
        layout.warnings
    );
    assert!(
        layout
            .regions
            .iter()
            .flatten()
            .filter(|r| r.rescaled)
            .count()
            == 1
    );
    // One chart in six is more than 1%: the level is told which density would fit.
    let level_warning = (layout.warnings.iter())
        .find(|w| w.subject == "[layout] texels_per_unit")
        .expect("a level warning");
    assert!(
        level_warning.message.contains("1 of 6 charts"),
        "{level_warning}"
    );
    // 200 m of quad at 16 per unit is 3200 texels, so 1024 / 3200 of the density fits: 5.12.
    assert!(
        level_warning
            .message
            .contains("about 5.120 texels per unit"),
        "{level_warning}"
    );
}
