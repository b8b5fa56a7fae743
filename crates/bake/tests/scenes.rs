//! The procedural benchmark levels are well formed.

mod common;

use bake::{BakeScene, BakeSettings, Sky, bake_page};

/// The Cornell box: walls face inward (a wall facing out would see back faces and be marked
/// invalid everywhere), so the only invalid texels are the floor under the two boxes (well
/// under 15% of the covered texels); the emissive patch (2 triangles) is the only emitter and
/// it lights at least 90% of the valid texels; the output is finite.
#[test]
fn cornell_box_is_closed_and_lit() {
    let level = fixtures::import(&fixtures::cornell_box(8)).unwrap();
    let layout = atlas::layout(&level);
    assert_eq!(layout.pages.len(), 1);
    let raster = texel::rasterize_page(&level, &layout, 0);
    raster.validate().unwrap();
    let scene = BakeScene::new(&level, Sky::Constant([0.0; 3])).unwrap();
    assert_eq!(scene.emitter_count(), 2);
    let page = bake_page(&scene, &raster, 0, &BakeSettings::preview(), &|_, _| {});
    let s = page.stats;
    assert!(s.invalid_texels * 100 < 15 * s.covered_texels, "{s:?}");
    let (mut valid, mut lit) = (0, 0);
    for t in 0..page.valid.len() {
        if page.valid[t] {
            let n = common::texel_normal(&raster, t);
            let e = common::texel_sh(&page, t).eval_irradiance(n);
            assert!(e.iter().all(|v| v.is_finite()), "texel {t}: {e:?}");
            valid += 1;
            lit += u32::from(e[1] > 0.0);
        }
    }
    // The boxes' bottom faces rest on the floor and see nothing: the only unlit valid texels.
    assert!(lit * 100 >= 90 * valid, "{lit} of {valid} lit");
}

/// The courtyard imports with its sun and one region per node.
#[test]
fn courtyard_is_well_formed() {
    let level = fixtures::import(&fixtures::courtyard(2, 16)).unwrap();
    assert_eq!(level.nodes.len(), 5);
    assert_eq!(level.lights.len(), 1);
    let scene = BakeScene::new(&level, Sky::Constant([0.3; 3])).unwrap();
    assert_eq!(scene.traced_triangle_count(), 2 + 4 * 12);
}
