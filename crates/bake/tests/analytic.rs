//! Analytic answers the integrator must reproduce.

// Index loops over coefficient k and channel c mirror the coefficient-major layout.
#![allow(clippy::needless_range_loop)]

mod common;

use std::f32::consts::PI;

use bake::{BakeSettings, Sky};
use common::{fixed, level, texel_normal, texel_sh};
use glam::Vec3;
use scene::procedural::{GltfBuilder, NodeSpec, inward_sphere, material, open_quad, quad};
use serde_json::json;

fn covered(raster: &texel::PageRaster) -> Vec<usize> {
    (0..raster.chart.len())
        .filter(|&t| raster.chart[t] != texel::UNCOVERED)
        .collect()
}

/// An open quad facing +Y under a uniform sky of radiance 1 and nothing else: the incoming
/// radiance is 1 over the whole hemisphere, so the irradiance at the normal is
/// integral cos dw = pi (the L2 truncation of the hemisphere's irradiance at its axis is exact
/// to 0.1%: the cosine kernel's L4 term is the first one left out). Within 1% at every texel
/// with 256 samples; within 5% with every preset (the preview stops at 32 samples).
#[test]
fn open_quad_under_uniform_sky_gets_pi() {
    let lv = level(&open_quad(8), "quad");
    let presets = BakeSettings::all().map(|(name, s)| (name, s, 0.05));
    for (name, settings, tolerance) in [("fixed 256", fixed(256, 1), 0.01)]
        .into_iter()
        .chain(presets)
    {
        let page = lv.bake(Sky::Constant([1.0; 3]), &settings);
        assert_eq!(page.stats.covered_texels, 64);
        assert_eq!(page.stats.invalid_texels, 0);
        for t in covered(&lv.raster) {
            assert!(page.valid[t]);
            let e = texel_sh(&page, t).eval_irradiance(Vec3::Y);
            for c in e {
                assert!((c / PI - 1.0).abs() < tolerance, "{name}: texel {t}: {e:?}");
            }
        }
    }
}

/// White furnace: a closed sphere with inward faces, albedo 0.5 and emission 0.5 everywhere.
/// Radiance L solves L = 0.5 + 0.5 L, so L = 1 in every direction; with `b` bounces the path
/// sum is 1 - 0.5^(b+1), so 8 bounces leave 0.2%. `E_N` is pi within 2% at every texel.
/// (Smooth normals on the 12-segment sphere tilt up to 15 degrees off the facets: this also
/// checks that directions under a facet's plane are not lost.) The SH's irradiance at the
/// texel's mean normal is within 3.5%: a texel spans up to a facet, its samples start all over
/// it and each sees the hemisphere of its own shading normal, so the SH at the mean normal
/// misses the slivers of its hemisphere under those horizons (1.0% and 2.8% worst as baked).
#[test]
fn white_furnace_sphere() {
    let mut b = GltfBuilder::default();
    b.materials
        .push(material("furnace", [0.5; 3], [0.5; 3], false));
    let mut s = inward_sphere(12, 12);
    s.material = Some(0);
    let m = b.add_mesh("sphere", s);
    b.nodes.push(NodeSpec::mesh("sphere", m).resolution(12));
    let lv = level(&b, "sphere");
    let settings = fixed(512, 8);
    let page = lv.bake(Sky::Constant([0.0; 3]), &settings);
    assert!(page.stats.covered_texels > 100);
    assert_eq!(page.stats.invalid_texels, 0);
    let (mut worst_e_n, mut worst_sh) = (0.0f32, 0.0f32);
    for t in covered(&lv.raster) {
        let n = texel_normal(&lv.raster, t);
        let sh = texel_sh(&page, t).eval_irradiance(n);
        for c in 0..3 {
            worst_e_n = worst_e_n.max((page.irradiance[t * 3 + c] / PI - 1.0).abs());
            worst_sh = worst_sh.max((sh[c] / PI - 1.0).abs());
        }
    }
    assert!(worst_e_n < 0.02, "worst relative E_N error {worst_e_n}");
    assert!(
        worst_sh < 0.035,
        "worst relative SH irradiance error {worst_sh}"
    );
}

fn quad_with_sun(angle_degrees: f32) -> (GltfBuilder, Vec3) {
    let mut b = open_quad(4);
    b.lights
        .push(json!({"type": "directional", "intensity": 1.0, "color": [1.0, 1.0, 1.0]}));
    let a = angle_degrees.to_radians();
    let towards = Vec3::new(a.sin(), a.cos(), 0.0);
    b.nodes
        .push(fixtures::light_node("sun", 0, Vec3::Y, -towards));
    (b, towards)
}

/// A quad under a directional light of illuminance 1 at 60 degrees from the normal, no sky:
/// the SH coefficients are the light's projection Y_lm(L) (the 0.27-degree disc changes them by
/// ~1e-5), within 1% of the largest; so the L2 irradiance at the normal is
/// 1/4 + 1/4 - 5/128 = 0.461, not cos 60 = 0.5; the dominant direction is L within 1 degree.
#[test]
fn directional_light_projects_exactly() {
    let (b, l) = quad_with_sun(60.0);
    let lv = level(&b, "quad");
    let page = lv.bake(Sky::Constant([0.0; 3]), &fixed(32, 0));
    let expected = sh::basis(l);
    let scale = expected.iter().fold(0.0f32, |a, &v| a.max(v.abs()));
    for t in covered(&lv.raster) {
        let got = texel_sh(&page, t);
        for k in 0..9 {
            for c in 0..3 {
                assert!(
                    (got.coeffs[k][c] - expected[k]).abs() < 0.01 * scale,
                    "texel {t} coeff {k}: {} vs {}",
                    got.coeffs[k][c],
                    expected[k]
                );
            }
        }
        let e = got.eval_irradiance(Vec3::Y)[0];
        assert!((e - 0.4609).abs() < 0.005, "{e}");
        let d = sh::dominant_direction(&got, Vec3::Y);
        assert!(d.angle_between(l).to_degrees() < 1.0, "{d} vs {l}");
    }
}

/// An `indirect` light deposits nothing at the texel itself (only its bounced light is baked):
/// the same quad, with the sun overridden to indirect in the sidecar, bakes to zero (no
/// geometry to bounce from).
#[test]
fn indirect_light_is_not_deposited() {
    let (b, _) = quad_with_sun(60.0);
    let mut lv = level(&b, "quad");
    lv.scene.lights[0].mode = scene::LightMode::Indirect;
    let page = lv.bake(Sky::Constant([0.0; 3]), &fixed(16, 2));
    assert!(page.sh.iter().all(|&v| v == 0.0));
}

/// A black double-sided sphere of radius 0.5 centred 1.0 above the middle texel of a quad, under
/// a uniform sky of radiance 1, no bounces. From that texel the sphere is a cap of half-angle
/// alpha = asin(0.5 / d) (d its distance to the sphere's centre, alpha ~ 30 degrees), so the
/// incoming radiance is the hemisphere minus that cap: its SH is cap(n, 90) - cap(axis, alpha)
/// (`sh::Sh9::cap`) within 1% of the largest coefficient, and its irradiance the closed form
/// pi - pi sin^2(alpha) (a cap about the normal) within 2.5% (L2 truncation is ~1.3% here).
/// The sphere is 96 x 96 segments: its polygon silhouette is within 0.05% of the true radius,
/// so the comparison is against the true sphere.
#[test]
fn sphere_over_quad_matches_visible_sky() {
    let mut b = GltfBuilder::default();
    b.materials
        .push(material("ground", [0.0; 3], [0.0; 3], false));
    b.materials
        .push(material("black", [0.0; 3], [0.0; 3], true));
    let mut q = quad();
    q.material = Some(0);
    let qm = b.add_mesh("quad", q);
    let mut s = inward_sphere(96, 96);
    s.material = Some(1);
    let sm = b.add_mesh("sphere", s);
    b.nodes.push(NodeSpec::mesh("quad", qm).resolution(9));
    b.nodes.push(NodeSpec {
        translation: [0.0, 1.0, 0.0],
        scale: [0.5; 3],
        extras: Some(json!({"kiln": {"receive": false}})),
        ..NodeSpec::mesh("sphere", sm)
    });
    let lv = level(&b, "quad");
    let page = lv.bake(Sky::Constant([1.0; 3]), &fixed(1024, 0));
    // The texel whose sample point is nearest the axis.
    let t = covered(&lv.raster)
        .into_iter()
        .min_by(|&a, &b| {
            let p = |t: usize| lv.raster.samples[lv.raster.sample_offsets[t] as usize].position;
            p(a).length().total_cmp(&p(b).length())
        })
        .unwrap();
    let p = lv.raster.samples[lv.raster.sample_offsets[t] as usize].position;
    let to_centre = Vec3::new(0.0, 1.0, 0.0) - p;
    let alpha = (0.5 / to_centre.length()).asin();
    assert!(alpha.to_degrees() <= 30.0 + 1e-3);
    let expected = sh::Sh9::cap(Vec3::Y, PI / 2.0).unwrap().add(
        &sh::Sh9::cap(to_centre.normalize(), alpha)
            .unwrap()
            .scaled(-1.0),
    );
    let got = texel_sh(&page, t);
    let scale = expected.coeffs.iter().fold(0.0f32, |a, &v| a.max(v.abs()));
    for k in 0..9 {
        assert!(
            (got.coeffs[k][1] - expected.coeffs[k]).abs() < 0.01 * scale,
            "coeff {k}: {} vs {}",
            got.coeffs[k][1],
            expected.coeffs[k]
        );
    }
    let closed = PI * (1.0 - alpha.sin().powi(2));
    let e = got.eval_irradiance(Vec3::Y)[1];
    assert!((e / closed - 1.0).abs() < 0.025, "{e} vs {closed}");
}

/// A point light of 2 candela 0.5 above the middle of a quad, range 1 (KHR window
/// `1 - (d / range)^4`), no sky: the middle texel's SH is the mean over its area of the delta
/// projection `I / d^2 * window * Y_lm(l)` towards the light (a 64 x 64 midpoint rule over the
/// texel's square), within 1% of the largest coefficient with 16 samples (their start points a
/// (0, 4, 2)-net over the texel).
#[test]
fn point_light_inverse_square_and_range() {
    let mut b = open_quad(9);
    b.lights
        .push(json!({"type": "point", "intensity": 2.0, "range": 1.0, "color": [1.0, 1.0, 1.0]}));
    let light = Vec3::new(0.0, 0.5, 0.0);
    b.nodes
        .push(fixtures::light_node("bulb", 0, light, Vec3::NEG_Y));
    let lv = level(&b, "quad");
    let page = lv.bake(Sky::Constant([0.0; 3]), &fixed(16, 0));
    let points = |t: usize| {
        &lv.raster.samples
            [lv.raster.sample_offsets[t] as usize..lv.raster.sample_offsets[t + 1] as usize]
    };
    // A covered texel's centre: its sample points' area-weighted centroid.
    let centre = |t: usize| {
        let p = points(t);
        p.iter().map(|p| p.position * p.weight).sum::<Vec3>()
            / p.iter().map(|p| p.weight).sum::<f32>()
    };
    let texels = covered(&lv.raster);
    let t = *texels
        .iter()
        .min_by(|&&a, &&b| centre(a).length().total_cmp(&centre(b).length()))
        .unwrap();
    // The quad is 1 x 1 and square in UV: a texel is 1 / side wide.
    let side = (texels.len() as f32).sqrt();
    let (c, h) = (centre(t), 1.0 / side);
    let mut expected = [0.0f32; 9];
    let m = 64;
    for i in 0..m {
        for j in 0..m {
            let p = c + Vec3::new(
                ((i as f32 + 0.5) / m as f32 - 0.5) * h,
                0.0,
                ((j as f32 + 0.5) / m as f32 - 0.5) * h,
            );
            let to_light = light - p;
            let d = to_light.length();
            let value = 2.0 / (d * d) * (1.0 - d.powi(4));
            for (e, y) in expected.iter_mut().zip(sh::basis(to_light.normalize())) {
                *e += y * value / (m * m) as f32;
            }
        }
    }
    let got = texel_sh(&page, t);
    let scale = expected.iter().fold(0.0f32, |a, &v| a.max(v.abs()));
    for k in 0..9 {
        assert!(
            (got.coeffs[k][0] - expected[k]).abs() < 0.01 * scale,
            "coeff {k}: {} vs {}",
            got.coeffs[k][0],
            expected[k]
        );
    }
}

/// A lat-long sky map of constant radiance 1 (rotated, so the mapping's rotation is exercised)
/// is the uniform sky: through the map's importance sampling and MIS with the gather, the quad
/// still gets irradiance pi within 1%.
#[test]
fn constant_sky_map_equals_constant_sky() {
    let lv = level(&open_quad(8), "quad");
    let sky = Sky::LatLong {
        width: 16,
        height: 8,
        texels: vec![[1.0; 3]; 128],
        rotation_degrees: 37.0,
        intensity: 1.0,
    };
    let page = lv.bake(sky, &fixed(256, 1));
    for t in covered(&lv.raster) {
        let e = texel_sh(&page, t).eval_irradiance(Vec3::Y)[0];
        assert!((e / PI - 1.0).abs() < 0.01, "texel {t}: {e}");
    }
}

/// A texel is the mean over its footprint, not the value at its centre: its samples start all
/// over the central box of half its side (`bake::footprint`, Cycles' footprint). A quad of
/// 8 x 8 texels (each 0.125 wide) under a sun at normal incidence (illuminance 1, a point-like
/// disc, black sky, no bounces), and a strip above it at height 0.5 whose shadow covers `x` in
/// `[-0.45, -0.175]`. The first column of texels (`x` in `[-0.5, -0.375]`, central box
/// `[-0.469, -0.406]`) has 30% of its box lit; the second is in shadow, the third
/// (`[-0.25, -0.125]`, box `[-0.219, -0.156]`) has 30% lit, the rest are lit. The whole columns
/// get 0 and 1 exactly, the first and third 0.3 within 0.01 (their centres' value is 0): the
/// start points of 256 samples are a (0, 8, 2)-net over the box, so the lit fraction is within
/// 1/256 of its own. No texel is taken for one inside geometry: the strip's back face, which
/// the gather's rays about the normal meet more often than uniform rays would, fills under half
/// of any texel's hemisphere.
#[test]
fn a_texel_is_the_mean_over_its_footprint() {
    let mut b = GltfBuilder::default();
    let m = b.add_mesh("quad", quad());
    b.nodes.push(NodeSpec::mesh("quad", m).resolution(8));
    let (left, right) = (-0.45f32, -0.175f32);
    b.nodes.push(NodeSpec {
        translation: [0.5 * (left + right), 0.5, 0.0],
        scale: [right - left, 1.0, 4.0],
        ..NodeSpec::mesh("blocker", m)
    });
    b.lights
        .push(json!({"type": "directional", "intensity": 1.0, "color": [1.0, 1.0, 1.0]}));
    b.nodes.push(fixtures::light_node(
        "sun",
        0,
        Vec3::new(0.0, 2.0, 0.0),
        -Vec3::Y,
    ));
    let mut lv = level(&b, "quad");
    lv.scene.lights[0].kind = scene::LightKind::Directional {
        angular_radius: 0.0,
    };
    let page = lv.bake(Sky::Constant([0.0; 3]), &fixed(256, 0));
    let mut columns: [Vec<f32>; 8] = Default::default();
    for t in covered(&lv.raster) {
        let points = &lv.raster.samples
            [lv.raster.sample_offsets[t] as usize..lv.raster.sample_offsets[t + 1] as usize];
        if points[0].triangle >= 2 {
            continue; // the blocker's own texels
        }
        assert!(
            page.valid[t],
            "texel {t} under the blocker taken for inside geometry"
        );
        let x: f32 = points.iter().map(|p| p.position.x * p.weight).sum();
        let column = ((x + 0.5) / 0.125).floor().clamp(0.0, 7.0) as usize;
        columns[column].push(page.irradiance[t * 3]);
    }
    for (c, values) in columns.iter().enumerate() {
        assert_eq!(values.len(), 8, "column {c}: {values:?}");
        let want = [0.3, 0.0, 0.3, 1.0, 1.0, 1.0, 1.0, 1.0][c];
        for &e in values {
            let tolerance = if c == 0 || c == 2 { 0.01 } else { 1e-4 };
            assert!(
                (e - want).abs() <= tolerance,
                "column {c}: E_N {e}, want {want}"
            );
        }
    }
}
