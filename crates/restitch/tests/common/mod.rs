//! The cut-cylinder seam scene shared by the re-stitch tests, benchmark and quality example:
//! `scene::procedural::cut_cylinder` written to a temporary glTF, imported, laid out, its seams
//! found; an HDR-ish RGB map that jumps across the cut, stitched with `stitch::stitch`, then
//! compressed with `encode_bc6h`.

#![allow(dead_code)]

use bcn::CompressedPage;
use bcn::encode::{Quality, encode_bc6h};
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
        settings: &restitch::RestitchSettings,
    ) -> (Vec<CompressedPage>, restitch::RestitchStats) {
        let mut pages = self.plain.clone();
        let stats = restitch::restitch_bc6h(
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
    seam_scene_of(&b, quality, fill)
}

/// `count` cut cylinders (16 segments, 4 rings) side by side, each a chart of `resolution`
/// texels with its own seam: one page whose seam blocks fall into `count` independent
/// components, [`radiance`], `basic`.
pub fn pillars_seam_scene(count: u32, resolution: u32) -> SeamScene {
    let mut b = GltfBuilder::default();
    let m = b.add_mesh("cyl", cut_cylinder(16, 4));
    for i in 0..count {
        b.nodes.push(NodeSpec {
            translation: [3.0 * i as f32, 0.0, 0.0],
            ..NodeSpec::mesh(&format!("cyl {i}"), m).resolution(resolution)
        });
    }
    seam_scene_of(&b, Quality::basic(), &radiance)
}

/// The level of `b` imported through a temporary glTF, its seams found, a map of `fill` over
/// texel coordinates divided by the page width (atlas `(u, v)` on a square page) stitched and
/// compressed with `quality`.
pub fn seam_scene_of(
    b: &GltfBuilder,
    quality: Quality,
    fill: &dyn Fn(f32, f32) -> [f32; 3],
) -> SeamScene {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("level.gltf");
    b.write(&path).unwrap();
    let scene = scene::import(&path).unwrap();
    let layout = atlas::layout(&scene);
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
                    // Both over the page's width: the fill's scale in texels does not depend
                    // on how tall the page is (it is as tall as its charts need).
                    let v = ((t / p.width) as f32 + 0.5) / p.width as f32;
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

/// The sun of [`sun_lit_cylinder`]: the direction its light travels (normalized in use).
pub const SUN_DIRECTION: [f32; 3] = [0.0, -0.4, -1.0];

/// Issue 12 step 6's sun-lit cut cylinder (sun travelling along [`SUN_DIRECTION`], sky radiance
/// 0.2, 0.25, 0.3 per channel, 128 samples) in closed form instead of a bake, as a map of atlas
/// `(u, v)`: the texel at atlas `u` has the outward normal `(cos 2 pi u, 0, sin 2 pi u)`
/// (`cut_cylinder`'s parametrization, the chart filling the page's width), so the sun (illuminance
/// 3 per channel) gives `3 max(N . L, 0)`, and a convex open tube sees the whole sky hemisphere,
/// irradiance `pi L_sky`, of which `sky_share` lands in this map (1 for the full irradiance, a
/// few percent for the layer that carries the sun, whose dark side is then dark). The noise of a
/// 128-sample bake is a deterministic hashed relative perturbation, uniform with standard
/// deviation `noise / sqrt(128)` (independent for the sky and sun parts and per channel). The
/// terminator `N . L = 0` lies on the cut (`u = 0`, the kink of `max`) and at `u = 1/2`.
pub fn sun_lit_cylinder(sky_share: f32, noise: f32) -> impl Fn(f32, f32) -> [f32; 3] {
    move |u, v| {
        let d = SUN_DIRECTION;
        let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        let l = [-d[0] / n, -d[2] / n];
        let a = std::f32::consts::TAU * u;
        let ndl = (a.cos() * l[0] + a.sin() * l[1]).max(0.0);
        // A splitmix64 hash of the texel position and stream: uniform in [-sqrt 3, sqrt 3).
        let hash = |stream: u32| -> f32 {
            let mut x = (u64::from((u * 65536.0) as u32) << 32) | u64::from((v * 65536.0) as u32);
            x = x.wrapping_add(0x9E37_79B9_7F4A_7C15u64.wrapping_mul(u64::from(stream) + 1));
            x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            x ^= x >> 31;
            ((x >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0) * 3f32.sqrt()
        };
        let rel = noise / 128f32.sqrt();
        let sky = [0.2f32, 0.25, 0.3];
        std::array::from_fn(|c| {
            let e_sky = sky_share * std::f32::consts::PI * sky[c] * (1.0 + rel * hash(c as u32));
            e_sky + 3.0 * ndl * (1.0 + rel * hash(c as u32 + 7))
        })
    }
}

/// The sun-lit cut cylinder of issue 12 step 6 as re-stitching sees it at its worst: a 64-texel
/// node (`cut_cylinder(16, 4)`) filled with the layer that carries the sun,
/// `sun_lit_cylinder(0.02, 1.0)` (2% of the sky, full 128-sample noise), stitched, compressed
/// with `basic`. Before the RMSLE bound re-stitching raised its RMSLE 15.2% over plain BC6H.
pub fn sun_lit_seam_scene() -> SeamScene {
    seam_scene_with(64, 16, 4, Quality::basic(), &sun_lit_cylinder(0.02, 1.0))
}

/// The same cylinder with the full sky irradiance and a quarter of the noise
/// (`sun_lit_cylinder(1.0, 0.25)`: an ambient-like map, 0.6 to 3.7): re-stitching raises its
/// RMSLE about 1% with or without the bound.
pub fn sun_lit_full_sky_seam_scene() -> SeamScene {
    seam_scene_with(64, 16, 4, Quality::basic(), &sun_lit_cylinder(1.0, 0.25))
}
