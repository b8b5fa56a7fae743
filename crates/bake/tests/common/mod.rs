//! Shared helpers of the integration tests (not a test target itself: `mod common;`).
#![allow(dead_code)]

use std::path::PathBuf;

use bake::{BakeScene, BakeSettings, PageBake, Sky, bake_page};
use scene::procedural::GltfBuilder;

/// A level written to a temp file and imported, its layout, and the raster of the page that
/// holds node `node`.
pub struct Level {
    pub scene: scene::Scene,
    pub layout: atlas::Layout,
    pub page: usize,
    pub raster: texel::PageRaster,
    _dir: tempfile::TempDir,
    pub path: PathBuf,
}

pub fn level(builder: &GltfBuilder, node: &str) -> Level {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("level.gltf");
    builder.write(&path).unwrap();
    let scene = scene::import(&path).unwrap();
    let layout = atlas::layout(&scene);
    let n = scene.nodes.iter().position(|n| n.name == node).unwrap();
    let page = layout.regions[n].as_ref().unwrap().page;
    let raster = texel::rasterize_page(&scene, &layout, page);
    raster.validate().unwrap();
    Level {
        scene,
        layout,
        page,
        raster,
        _dir: dir,
        path,
    }
}

impl Level {
    pub fn bake(&self, sky: Sky, settings: &BakeSettings) -> PageBake {
        let scene = BakeScene::new(&self.scene, sky).unwrap();
        bake_page(&scene, &self.raster, self.page as u32, settings, &|_, _| {})
    }
}

/// A white (albedo 0.8) quad node "quad" of `resolution` texels a side, and on it a white
/// hard-edged box of side `size` centred at `at` that casts but receives no lightmap.
pub fn quad_with_box(resolution: u32, at: [f32; 3], size: f32) -> GltfBuilder {
    use scene::procedural::{NodeSpec, hard_box, material, quad};
    let mut b = GltfBuilder::default();
    b.materials
        .push(material("white", [0.8; 3], [0.0; 3], false));
    let mut q = quad();
    q.material = Some(0);
    let qm = b.add_mesh("quad", q);
    let mut c = hard_box();
    c.material = Some(0);
    let cm = b.add_mesh("box", c);
    b.nodes
        .push(NodeSpec::mesh("quad", qm).resolution(resolution));
    b.nodes.push(NodeSpec {
        translation: at,
        scale: [size; 3],
        extras: Some(serde_json::json!({"kiln": {"receive": false}})),
        ..NodeSpec::mesh("box", cm)
    });
    b
}

/// Adds a directional sun (intensity 2, warm, towards (-0.3, -1, -0.2)) to `b` as light 0.
pub fn add_sun(b: &mut GltfBuilder) {
    b.lights.push(
        serde_json::json!({"type": "directional", "intensity": 2.0, "color": [1.0, 0.9, 0.8]}),
    );
    b.nodes.push(fixtures::light_node(
        "sun",
        0,
        glam::Vec3::Y,
        glam::Vec3::new(-0.3, -1.0, -0.2),
    ));
}

/// Bakes `level`'s page on a pool of `threads` rayon threads.
pub fn on_threads(
    threads: usize,
    scene: &BakeScene,
    level: &Level,
    settings: &BakeSettings,
) -> PageBake {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(|| {
            bake_page(
                scene,
                &level.raster,
                level.page as u32,
                settings,
                &|_, _| {},
            )
        })
}

/// The SH of texel `t`.
pub fn texel_sh(page: &PageBake, t: usize) -> sh::ShRgb {
    sh::ShRgb::from_slice(&page.sh[t * 27..(t + 1) * 27]).unwrap()
}

/// The weighted mean shading normal of texel `t` of `raster`.
pub fn texel_normal(raster: &texel::PageRaster, t: usize) -> glam::Vec3 {
    let (x, y) = (t as u32 % raster.width, t as u32 / raster.width);
    raster
        .samples_of(x, y)
        .iter()
        .fold(glam::Vec3::ZERO, |a, p| a + p.normal * p.weight)
        .normalize()
}

/// Fixed-sample settings (no adaptive stop).
pub fn fixed(samples: u32, bounces: u32) -> BakeSettings {
    BakeSettings {
        min_samples: samples,
        max_samples: samples,
        bounces,
        seed: 1,
        error_target: 0.0,
        russian_roulette_after: bounces,
        stop_black_texels: false,
        denoise: bake::DenoiseSettings::OFF,
    }
}
