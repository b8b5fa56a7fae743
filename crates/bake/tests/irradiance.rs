//! `E_N`, the exact-cosine irradiance at each texel's normal (issue 12, step 1), against
//! analytic answers and against the SH's band-limited irradiance at the same normal.

mod common;

use std::f32::consts::PI;

use bake::{BakeScene, BakeSettings, PageBake, Sky, bake_page};
use common::{add_sun, fixed, level, on_threads, texel_normal, texel_sh};
use glam::Vec3;
use scene::procedural::open_quad;
use serde_json::json;

fn covered(raster: &texel::PageRaster) -> Vec<usize> {
    (0..raster.chart.len())
        .filter(|&t| raster.chart[t] != texel::UNCOVERED)
        .collect()
}

fn e_n(page: &PageBake, t: usize) -> [f32; 3] {
    [0, 1, 2].map(|c| page.irradiance[t * 3 + c])
}

/// An open quad facing +Y under a uniform sky of radiance `L = (0.5, 1, 2)`: the incoming
/// radiance is `L` over the whole hemisphere, so `E_N = L integral cos dw = pi L`.
///
/// Noise bound: each sample's estimate is `2 pi L g(u1)` with `g = z / (1 - a + 2 a z)` at the
/// mixture gather's `z = cos(theta)` (`bake::sampling`), an increasing function of `u1`, the
/// first (van der Corput, digit-scrambled) coordinate of the gather point, from `g(0) = 0` to
/// `g(1) = 1 / (1 + a)`, with `integral_0^1 g du = 1/2`. 256 samples put exactly one `u1` in
/// each interval `[j/256, (j+1)/256)`, so their mean of `g` is within `g(1) / 256` of `1/2` and
/// `E_N / (pi L)` within `2 / (256 (1 + a)) = 0.52%` of 1 (`a = 1/2`), at every texel, for any
/// scramble. The SH's L2 irradiance at the normal is the same integral with the cosine
/// truncated to L2 (0.1% here, the kernel's L4 term), from the same samples: the two agree
/// within 0.5%.
#[test]
fn uniform_sky_gives_pi_l_and_matches_the_sh() {
    let lv = level(&open_quad(8), "quad");
    let sky = [0.5, 1.0, 2.0];
    let page = lv.bake(Sky::Constant(sky), &fixed(256, 1));
    assert_eq!(page.irradiance.len(), 3 * page.valid.len());
    for t in covered(&lv.raster) {
        assert!(page.valid[t]);
        let e = e_n(&page, t);
        let sh = texel_sh(&page, t).eval_irradiance(Vec3::Y);
        for c in 0..3 {
            let exact = PI * sky[c];
            let a = bake::integrator::GATHER_COSINE_WEIGHT;
            assert!(
                (e[c] / exact - 1.0).abs() <= 2.0 / (256.0 * (1.0 + a)),
                "texel {t}: E_N {e:?} vs pi L = {exact}"
            );
            assert!(
                (e[c] / sh[c] - 1.0).abs() < 0.005,
                "texel {t}: E_N {e:?} vs SH {sh:?}"
            );
        }
    }
    // Uncovered texels stay 0.
    for t in 0..page.valid.len() {
        if lv.raster.chart[t] == texel::UNCOVERED {
            assert_eq!(e_n(&page, t), [0.0; 3]);
        }
    }
}

/// A quad under a sun of illuminance `E_sun = 2` at 60 degrees from the normal (disc of 0.27
/// degrees), plus a dim uniform sky `L_sky = 0.05`, no bounces. The analytic irradiance at the
/// normal is `E = E_sun cos 60 + pi L_sky = 1 + 0.05 pi = 1.1571`: the sun's NEE deposits
/// `E_sun max(N . l, 0)` at a uniform point `l` of the disc, whose mean is
/// `cos 60 (1 + cos 0.27) / 2` (the mean of a unit vector on a cap), 6e-6 relative under
/// `cos 60`; the sky part is within 0.52% of `pi L_sky` (the stratification bound of the
/// uniform-sky test), 7e-4 of `E`. So `E_N` is within 0.1% of `E`; asserted at 0.2%.
///
/// The SH cannot carry the sun: its L2 irradiance at the normal of a delta light at angle
/// `theta` is `1/4 + cos(theta)/2 + 5/32 (3 cos^2(theta) - 1) = 0.4609` at 60 degrees (computed
/// here with `sh`'s own projection and convolution), 7.8% under the cosine law's 0.5. So the
/// SH's value at the normal is `E_sun 0.4609 + pi L_sky` (within the same bounds), lower than
/// `E_N` by `E_sun (0.5 - 0.4609) = 0.078`, 6.8% of `E`.
#[test]
fn sun_at_60_degrees_exact_where_the_sh_is_band_limited() {
    let (e_sun, l_sky) = (2.0f32, 0.05f32);
    let mut b = open_quad(4);
    b.lights
        .push(json!({"type": "directional", "intensity": e_sun, "color": [1.0, 1.0, 1.0]}));
    let a = 60f32.to_radians();
    let towards = Vec3::new(a.sin(), a.cos(), 0.0);
    b.nodes
        .push(fixtures::light_node("sun", 0, Vec3::Y, -towards));
    let lv = level(&b, "quad");
    let page = lv.bake(Sky::Constant([l_sky; 3]), &fixed(256, 0));

    let exact = e_sun * a.cos() + PI * l_sky;
    // The band limit, from sh's own functions: a unit delta light's L2 irradiance at the normal.
    let delta = sh::Sh9::project_direction(towards, 1.0)
        .unwrap()
        .eval_irradiance(Vec3::Y);
    assert!((delta - 0.4609).abs() < 1e-3, "{delta}");
    assert!(delta < a.cos(), "L2 is under the cosine law at 60 degrees");
    let band_limited = e_sun * delta + PI * l_sky;
    for t in covered(&lv.raster) {
        let n = texel_normal(&lv.raster, t);
        assert!(n.angle_between(Vec3::Y) < 1e-3);
        let e = e_n(&page, t);
        let sh = texel_sh(&page, t).eval_irradiance(n);
        for c in 0..3 {
            assert!(
                (e[c] / exact - 1.0).abs() < 0.002,
                "texel {t}: E_N {e:?} vs {exact}"
            );
            assert!(
                (sh[c] / band_limited - 1.0).abs() < 0.002,
                "texel {t}: SH {sh:?} vs {band_limited}"
            );
            // The direction the band limit predicts: the SH is low by E_sun (cos 60 - 0.4609).
            let gap = e[c] - sh[c];
            let predicted = e_sun * (a.cos() - delta);
            assert!(
                gap > 0.0 && (gap / predicted - 1.0).abs() < 0.05,
                "texel {t}: gap {gap} vs {predicted}"
            );
        }
    }
}

/// `E_N` is carried by the same per-texel random sequences and summed per texel in sample
/// order: the same bits on 1 and 2 rayon threads, with bounces, a sun, an emissive box, sky and
/// adaptive stopping in play; another seed gives other bits (the test can fail). Invalid texels
/// (inside the box) are dilated like the SH: non-zero, finite, no brighter than the brightest
/// valid texel.
#[test]
fn irradiance_bits_do_not_depend_on_threads() {
    let mut b = scene::procedural::GltfBuilder::default();
    b.materials.push(scene::procedural::material(
        "white", [0.8; 3], [0.0; 3], false,
    ));
    b.materials.push(scene::procedural::material(
        "glow",
        [0.5; 3],
        [2.0, 1.5, 1.0],
        false,
    ));
    let mut q = scene::procedural::quad();
    q.material = Some(0);
    let qm = b.add_mesh("quad", q);
    let mut c = scene::procedural::hard_box();
    c.material = Some(1);
    let cm = b.add_mesh("box", c);
    b.nodes
        .push(scene::procedural::NodeSpec::mesh("quad", qm).resolution(16));
    b.nodes.push(scene::procedural::NodeSpec {
        translation: [0.0, 0.25, 0.0],
        scale: [0.5; 3],
        extras: Some(json!({"kiln": {"receive": false}})),
        ..scene::procedural::NodeSpec::mesh("box", cm)
    });
    add_sun(&mut b);
    let lv = level(&b, "quad");
    let scene = BakeScene::new(&lv.scene, Sky::Constant([0.2, 0.3, 0.5])).unwrap();
    let settings = BakeSettings {
        error_target: 0.05,
        ..BakeSettings::preview()
    };
    let run = |threads: usize, settings: &BakeSettings| on_threads(threads, &scene, &lv, settings);
    let bits = |p: &PageBake| p.irradiance.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    let one = run(1, &settings);
    let two = run(2, &settings);
    assert_eq!(bits(&one), bits(&two));
    assert_eq!(one.sh, two.sh);
    let other = run(
        2,
        &BakeSettings {
            seed: 99,
            ..settings
        },
    );
    assert_ne!(bits(&one), bits(&other));

    assert!(one.stats.invalid_texels >= 16, "{:?}", one.stats);
    let luminance = |t: usize| sh::luminance(e_n(&one, t));
    let max_valid = (0..one.valid.len())
        .filter(|&t| one.valid[t])
        .map(luminance)
        .fold(0.0f32, f32::max);
    for t in covered(&lv.raster) {
        assert!(e_n(&one, t).iter().all(|v| v.is_finite()));
        if !one.valid[t] {
            let e = luminance(t);
            assert!(e > 0.0 && e <= max_valid, "texel {t}: {e} vs {max_valid}");
        }
    }
}

/// The cancellable path fills `irradiance` too: uncancelled, it returns the same page as
/// `bake_page`.
#[test]
fn cancellable_bake_carries_irradiance() {
    let lv = level(&open_quad(4), "quad");
    let scene = BakeScene::new(&lv.scene, Sky::Constant([1.0; 3])).unwrap();
    let settings = fixed(32, 0);
    let plain = bake_page(&scene, &lv.raster, 0, &settings, &|_, _| {});
    let mut c =
        bake::bake_page_cancellable(&scene, &lv.raster, 0, &settings, &|_, _| {}, &|| false)
            .unwrap();
    c.stats.bake_seconds = plain.stats.bake_seconds;
    assert_eq!(c, plain);
    assert!(c.irradiance.iter().any(|&v| v > 0.0));
}
