//! Small levels baked for real (the `bake` crate, no bounces) and shared by the `penumbra`
//! example and the tests: [`baked_page`], [`add_sun`] and the floor-and-wall [`shadow_edge_page`].

#![allow(dead_code)]

use glam::Vec3;
use lightmap::TexelFrame;
use texel::UNCOVERED;

/// The courtyard's sun, white, of illuminance `e_sun`, shining along `-towards` (this crate has
/// no JSON dependency of its own to write one).
pub fn add_sun(b: &mut scene::procedural::GltfBuilder, e_sun: f32, towards: Vec3) {
    let mut sun = fixtures::courtyard(1, 4).lights[0].clone();
    sun["intensity"] = e_sun.into();
    sun["color"] = vec![1.0f32; 3].into();
    b.lights.push(sun);
    let light = b.lights.len() - 1;
    b.nodes
        .push(fixtures::light_node("sun", light, Vec3::Y, -towards));
}

/// A floor (4 x 4 units, 32 texels a side) and a wall 2 units high along its -X edge, a sun at
/// 45 degrees from -X (E_sun = 2) and a dim sky (0.1): the wall's shadow covers x < 1/16. Baked
/// with `samples` per texel, no bounces.
pub fn shadow_edge_page(samples: u32) -> ShadowEdge {
    let mut b = scene::procedural::GltfBuilder::default();
    let floor = b.add_mesh("floor", scene::procedural::quad());
    let mut f = scene::procedural::NodeSpec::mesh("floor", floor).resolution(32);
    f.scale = [4.0, 1.0, 4.0];
    b.nodes.push(f);
    let wall = b.add_mesh("wall", scene::procedural::hard_box());
    let mut w = scene::procedural::NodeSpec::mesh("wall", wall).resolution(16);
    // Half a texel (1/16) towards +X: the shadow edge falls mid-texel, so one texel per row is
    // half lit.
    w.translation = [-2.1 + 1.0 / 16.0, 1.0, 0.0];
    w.scale = [0.2, 2.0, 4.4];
    b.nodes.push(w);
    let towards = Vec3::new(-1.0, 1.0, 0.0).normalize();
    add_sun(&mut b, 2.0, towards);
    let level = fixtures::import(&b).unwrap();
    let layout = atlas::layout(&level);
    let floor_page = layout.regions[0].as_ref().unwrap().page;
    let raster = texel::rasterize_page(&level, &layout, floor_page);
    let scene = bake::BakeScene::new(&level, bake::Sky::Constant([0.1; 3])).unwrap();
    let settings = direct_only(samples);
    let page = bake::bake_page(&scene, &raster, floor_page as u32, &settings, &|_, _| {});
    let frame = TexelFrame::from_raster(&raster, &page.valid);
    let floor_chart = raster.chart.clone();
    let xz = (0..frame.texels())
        .map(|t| {
            let (x, y) = (t as u32 % raster.width, t as u32 / raster.width);
            let p = raster.samples_of(x, y);
            let w: f32 = p.iter().map(|s| s.weight).sum();
            let centre = p.iter().fold(Vec3::ZERO, |a, s| a + s.position * s.weight) / w;
            (floor_chart[t] != UNCOVERED && w > 0.0 && p.iter().all(|s| s.normal.y > 0.99))
                .then_some((centre.x, centre.z))
        })
        .collect();
    ShadowEdge {
        frame,
        page,
        floor_xz: xz,
        sun: towards,
    }
}

/// The floor's page of [`shadow_edge_page`].
pub struct ShadowEdge {
    /// The page's frame.
    pub frame: TexelFrame,
    /// The bake.
    pub page: bake::PageBake,
    /// Per texel, the floor texel's (x, z) in world units; `None` for the wall's and uncovered
    /// texels.
    pub floor_xz: Vec<Option<(f32, f32)>>,
    /// Unit direction towards the sun.
    pub sun: Vec3,
}

/// A level baked with fixed samples: its page 0's frame, SH and E_N (the `irradiance` layer).
pub fn baked_page(
    builder: &scene::procedural::GltfBuilder,
    sky: bake::Sky,
    samples: u32,
) -> (TexelFrame, bake::PageBake) {
    let level = fixtures::import(builder).unwrap();
    let layout = atlas::layout(&level);
    let raster = texel::rasterize_page(&level, &layout, 0);
    let scene = bake::BakeScene::new(&level, sky).unwrap();
    let settings = direct_only(samples);
    let page = bake::bake_page(&scene, &raster, 0, &settings, &|_, _| {});
    (TexelFrame::from_raster(&raster, &page.valid), page)
}

/// `samples` per texel, fixed, seed 1, no bounces: the direct light only.
pub fn direct_only(samples: u32) -> bake::BakeSettings {
    bake::BakeSettings {
        min_samples: samples,
        max_samples: samples,
        bounces: 0,
        seed: 1,
        error_target: 0.0,
        russian_roulette_after: 0,
        stop_black_texels: false,
        denoise: bake::DenoiseSettings::OFF,
    }
}
