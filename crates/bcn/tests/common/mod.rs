//! The cut-cylinder seam scene shared by the re-stitch tests, benchmark and quality example:
//! `scene::procedural::cut_cylinder` written to a temporary glTF, imported, laid out, its seams
//! found; an HDR-ish RGB map that jumps across the cut, stitched with `stitch::stitch`, then
//! compressed with `encode_bc6h`.

#![allow(dead_code)]

use bcn::encode::{Quality, encode_bc6h};
use bcn::restitch::CompressedPage;
use scene::procedural::{GltfBuilder, NodeSpec, cut_cylinder};

/// The scene, ready to re-stitch.
pub struct SeamScene {
    /// Seams found by `stitch::find_seams`.
    pub seams: stitch::Seams,
    /// The stitching settings used (defaults).
    pub stitch_settings: stitch::StitchSettings,
    /// The map before stitching.
    pub unstitched: Vec<stitch::PageMap>,
    /// The stitched map: what was compressed.
    pub source: Vec<stitch::PageMap>,
    /// Plain compression of `source`.
    pub plain: Vec<CompressedPage>,
}

impl SeamScene {
    /// Re-stitches a copy of the plain pages with `settings`: the pages and the stats.
    pub fn restitch(
        &self,
        settings: &bcn::restitch::RestitchSettings,
    ) -> (Vec<CompressedPage>, bcn::restitch::RestitchStats) {
        let mut pages = self.plain.clone();
        let stats = bcn::restitch::restitch_bc6h(
            &mut pages,
            &self.source,
            &self.seams,
            &self.stitch_settings,
            settings,
        )
        .unwrap();
        (pages, stats)
    }
}

/// A smooth HDR-ish function of atlas `(u, v)`, discontinuous at the cut (`u = 0` vs `u = 1`
/// meet on the cylinder but have different values): range about 0.05 to 12.
pub fn radiance(u: f32, v: f32) -> [f32; 3] {
    let base = 0.4 + 3.0 * u * u + 2.0 * (6.0 * v).sin().abs();
    [
        base * (1.0 + 2.0 * u),
        0.05 + base * (0.6 + 0.3 * (9.0 * v).cos()),
        0.1 + 0.5 * base * (1.0 - 0.7 * u),
    ]
}

/// Builds the scene at page `resolution` with the cylinder's `segments` and `rings`; `fill`
/// gives the texel value from atlas `(u, v)` (default [`radiance`]).
pub fn seam_scene_with(
    resolution: u32,
    segments: u32,
    rings: u32,
    quality: Quality,
    fill: &dyn Fn(f32, f32) -> [f32; 3],
) -> SeamScene {
    let mut b = GltfBuilder::default();
    let m = b.add_mesh("cyl", cut_cylinder(segments, rings));
    b.nodes
        .push(NodeSpec::mesh("cyl", m).resolution(resolution));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("level.gltf");
    b.write(&path).unwrap();
    let scene = scene::import(&path).unwrap();
    let layout = scene::layout(&scene);
    let stitch_settings = stitch::StitchSettings::default();
    let seams = stitch::find_seams(&scene, &layout, &stitch_settings);
    let unstitched: Vec<stitch::PageMap> = layout
        .pages
        .iter()
        .map(|p| stitch::PageMap {
            width: p.width,
            height: p.height,
            channels: 3,
            data: (0..p.width * p.height)
                .flat_map(|t| {
                    let u = ((t % p.width) as f32 + 0.5) / p.width as f32;
                    let v = ((t / p.width) as f32 + 0.5) / p.height as f32;
                    fill(u, v)
                })
                .collect(),
        })
        .collect();
    let mut source = unstitched.clone();
    stitch::stitch(&mut source, &seams, &stitch_settings).unwrap();
    let plain = source
        .iter()
        .map(|m| {
            let rgb: Vec<[f32; 3]> = m.data.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
            let (blocks, _) =
                encode_bc6h(&rgb, m.width as usize, m.height as usize, quality).unwrap();
            CompressedPage {
                width: m.width,
                height: m.height,
                blocks,
            }
        })
        .collect();
    SeamScene {
        seams,
        stitch_settings,
        unstitched,
        source,
        plain,
    }
}

/// [`seam_scene_with`] with [`radiance`] and the `basic` preset.
pub fn seam_scene(resolution: u32, segments: u32, rings: u32) -> SeamScene {
    seam_scene_with(resolution, segments, rings, Quality::basic(), &radiance)
}
