//! Coverage and chart counts of the procedural scenes, against numbers derived by hand in
//! `scene::procedural`'s docs.

use scene::procedural::{self, GltfBuilder, NodeSpec};

fn raster_of(b: &GltfBuilder) -> (scene::Scene, atlas::Layout, Vec<texel::PageRaster>) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("level.gltf");
    b.write(&path).unwrap();
    let level = scene::import(&path).unwrap();
    let layout = atlas::layout(&level);
    layout
        .validate(
            level.settings.layout.page_size,
            level.settings.layout.padding,
        )
        .unwrap();
    let rasters: Vec<_> = (0..layout.pages.len())
        .map(|p| texel::rasterize_page(&level, &layout, p))
        .collect();
    for r in &rasters {
        r.validate().unwrap();
    }
    (level, layout, rasters)
}

fn single(prim: scene::procedural::Primitive, resolution: u32) -> GltfBuilder {
    let mut b = GltfBuilder::default();
    let m = b.add_mesh("mesh", prim);
    b.nodes
        .push(NodeSpec::mesh("mesh", m).resolution(resolution));
    b
}

/// Open quad, UVs filling [0,1]^2 at resolution 16: one chart and all 16 x 16 texels, each
/// fully covered (weights sum to 1), with the quad's +Y normal.
#[test]
fn open_quad() {
    let (_, layout, r) = raster_of(&procedural::open_quad(16));
    assert_eq!(
        (
            layout.pages[0].width,
            layout.pages[0].height,
            layout.pages[0].charts
        ),
        (16, 16, 1)
    );
    assert_eq!(r[0].covered_texels(), 256);
    for y in 0..16 {
        for x in 0..16 {
            let s = r[0].samples_of(x, y);
            let w: f32 = s.iter().map(|p| p.weight).sum();
            assert!((w - 1.0).abs() < 1e-5, "texel ({x}, {y}) weight {w}");
            assert!(
                s.iter()
                    .all(|p| p.normal == glam::Vec3::Y && p.geometric_normal == glam::Vec3::Y)
            );
        }
    }
}

/// Hard-edged box, one chart per face, each face 12 x 12 texels at resolution 48: 6 charts and
/// 864 covered texels.
#[test]
fn box_with_one_chart_per_face() {
    let (_, layout, r) = raster_of(&single(procedural::hard_box(), 48));
    assert_eq!(layout.pages[0].charts, 6);
    assert_eq!(r[0].covered_texels(), 864);
    assert!(r[0].overlaps.is_empty());
}

/// Cylinder cut along one line: UVs span u in [0,1], v in [0,0.5]: one chart, at resolution 32
/// exactly 32 x 16 = 512 texels.
#[test]
fn cut_cylinder() {
    let (_, layout, r) = raster_of(&single(procedural::cut_cylinder(16, 4), 32));
    assert_eq!(layout.pages[0].charts, 1);
    assert_eq!(r[0].covered_texels(), 512);
}

/// Closed inward sphere, lat-long UVs with one cell per texel at resolution 16: one chart, all
/// 256 texels; normals point at the centre.
#[test]
fn inward_sphere() {
    let (_, layout, r) = raster_of(&single(procedural::inward_sphere(16, 16), 16));
    assert_eq!(layout.pages[0].charts, 1);
    assert_eq!(r[0].covered_texels(), 256);
    for p in &r[0].samples {
        let towards_centre = -p.position.normalize();
        assert!(p.normal.dot(towards_centre) > 0.9 && p.geometric_normal.dot(towards_centre) > 0.9);
    }
}

/// Determinism: rasterizing twice gives identical output.
#[test]
fn rasterizing_is_deterministic() {
    let b = single(procedural::cut_cylinder(24, 7), 64);
    assert_eq!(raster_of(&b).2, raster_of(&b).2);
}
