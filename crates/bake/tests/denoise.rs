//! The filter across texels (`bake::DenoiseSettings`, issue 13 item 4): it lowers the error
//! against a converged bake where neighbours see the same light, and does not carry light
//! across a shadow edge.

mod common;

use bake::{BakeSettings, DenoiseSettings, PageBake, Sky};
use common::{fixed, level};
use glam::Vec3;
use scene::procedural::GltfBuilder;
use serde_json::json;

/// A white floor of 32^2 texels under a sky of 1 with a white box on it, 2 bounces: smooth
/// light (the sky, the box's bounce) that 32 samples leave noisy.
fn floor_with_box(sun: bool) -> GltfBuilder {
    let mut b = common::quad_with_box(32, [-0.2, 0.15, 0.0], 0.3);
    if sun {
        b.lights
            .push(json!({"type": "directional", "intensity": 3.0, "color": [1.0, 1.0, 1.0]}));
        b.nodes.push(fixtures::light_node(
            "sun",
            0,
            Vec3::Y,
            Vec3::new(1.0, -1.0, 0.0),
        ));
    }
    b
}

/// Relative RMS of `E_N` against `reference` over texels valid in both.
fn error(page: &PageBake, reference: &PageBake) -> f64 {
    let (mut num, mut den) = (0.0f64, 0.0f64);
    for t in 0..page.valid.len() {
        if page.valid[t] && reference.valid[t] {
            for c in 0..3 {
                let (a, b) = (page.irradiance[t * 3 + c], reference.irradiance[t * 3 + c]);
                num += ((a - b) as f64).powi(2);
                den += (b as f64).powi(2);
            }
        }
    }
    (num / den).sqrt()
}

/// With 32 samples (two rounds of 16: the variance estimates have one degree of freedom
/// each, before pooling) and with 16 (one round: four batches of 4, three degrees of freedom),
/// the default filter takes the error against a 2048-sample bake to under 70% of the raw
/// bake's, for seeds 0..3; the mean level stays within 0.5% (the filter moves no light around
/// on average); most texels mix with a neighbour. Observed at 32: raw 2.4% to 2.6%, filtered
/// 1.2% to 1.5%; at 16: raw 3.8% to 4.0%, filtered 2.1% to 2.4% (before the batches the
/// filter did nothing at 16: a texel of one round reported no variance).
#[test]
fn the_filter_lowers_the_error_where_the_light_is_smooth() {
    let lv = level(&floor_with_box(false), "quad");
    let sky = || Sky::Constant([1.0; 3]);
    let reference = lv.bake(sky(), &fixed(2048, 2));
    for (samples, seed) in [32, 16]
        .into_iter()
        .flat_map(|n| (0..3).map(move |s| (n, s)))
    {
        let raw = BakeSettings {
            seed,
            ..fixed(samples, 2)
        };
        let filtered = BakeSettings {
            denoise: DenoiseSettings::DEFAULT,
            ..raw
        };
        let (a, b) = (lv.bake(sky(), &raw), lv.bake(sky(), &filtered));
        let (ea, eb) = (error(&a, &reference), error(&b, &reference));
        eprintln!("{samples} samples, seed {seed}: raw {ea:.4}, filtered {eb:.4}");
        assert!(
            eb < 0.7 * ea,
            "{samples} samples, seed {seed}: raw {ea}, filtered {eb}"
        );
        let level = |p: &PageBake| {
            (0..p.valid.len())
                .filter(|&t| p.valid[t])
                .map(|t| p.irradiance[t * 3 + 1] as f64)
                .sum::<f64>()
        };
        assert!((level(&b) / level(&a) - 1.0).abs() < 0.005);
        assert!(
            b.stats.denoised_texels * 2 > b.stats.covered_texels,
            "{:?}",
            b.stats
        );
        assert_eq!(a.stats.denoised_texels, 0);
    }
}

/// The same floor with a sun of 3 at 45 degrees: the box's shadow has a sharp edge, lit
/// texels about `3 cos 45 = 2.1` brighter than shadowed ones (1.7 times) against a noise of a
/// few percent. No light crosses the edge: every texel that the reference puts in full sun or
/// full shadow (its 3 x 3 neighbours within 5% of it: the edge's texels are not) is, after the
/// filter, within 4 noise sigmas of the reference (the raw bake's own error there, 1 sigma),
/// and the filter lowers the error over the page.
#[test]
fn no_light_crosses_a_shadow_edge() {
    let lv = level(&floor_with_box(true), "quad");
    let sky = || Sky::Constant([1.0; 3]);
    let reference = lv.bake(sky(), &fixed(2048, 2));
    let raw = lv.bake(sky(), &fixed(64, 2));
    let filtered = lv.bake(
        sky(),
        &BakeSettings {
            denoise: DenoiseSettings::DEFAULT,
            ..fixed(64, 2)
        },
    );
    let w = lv.raster.width as usize;
    let g = |p: &PageBake, t: usize| p.irradiance[t * 3 + 1];
    let mut flat = Vec::new();
    for t in 0..reference.valid.len() {
        let (x, y) = (t % w, t / w);
        if x == 0 || y == 0 || x + 1 >= w || y + 1 >= reference.valid.len() / w {
            continue;
        }
        let around: Vec<usize> = (0..9)
            .map(|k| (y + k / 3 - 1) * w + x + k % 3 - 1)
            .collect();
        if around.iter().all(|&j| {
            reference.valid[j]
                && lv.raster.chart[j] == lv.raster.chart[t]
                && (g(&reference, j) / g(&reference, t) - 1.0).abs() < 0.05
        }) {
            flat.push(t);
        }
    }
    assert!(flat.len() > 200, "{}", flat.len());
    let sigma = (flat
        .iter()
        .map(|&t| ((g(&raw, t) - g(&reference, t)) / g(&reference, t)).powi(2) as f64)
        .sum::<f64>()
        / flat.len() as f64)
        .sqrt();
    for &t in &flat {
        let rel = (g(&filtered, t) / g(&reference, t) - 1.0).abs() as f64;
        assert!(
            rel < 4.0 * sigma,
            "texel {t}: filtered {} vs reference {} (sigma {sigma})",
            g(&filtered, t),
            g(&reference, t)
        );
    }
    // Both sides of the edge exist among those texels.
    let (lo, hi) = flat.iter().fold((f32::MAX, 0.0f32), |(lo, hi), &t| {
        (lo.min(g(&reference, t)), hi.max(g(&reference, t)))
    });
    assert!(hi > 1.5 * lo, "{lo} {hi}");
    assert!(error(&filtered, &reference) < error(&raw, &reference));
}

/// `[bake] denoise_radius` and `denoise_k` are read from the sidecar's table, checked, and
/// default to the filter of the presets.
#[test]
fn settings_from_the_sidecar() {
    let t: toml::Value = toml::from_str("denoise_radius = 0\ndenoise_k = 2.5").unwrap();
    let s = BakeSettings::from_stage_table(BakeSettings::draft(), Some(&t)).unwrap();
    assert_eq!(s.denoise, DenoiseSettings { radius: 0, k: 2.5 });
    let none = BakeSettings::from_stage_table(BakeSettings::draft(), None).unwrap();
    assert_eq!(none.denoise, DenoiseSettings::DEFAULT);
    for bad in ["denoise_radius = 17", "denoise_k = 0", "denoise_k = \"x\""] {
        let t: toml::Value = toml::from_str(bad).unwrap();
        let e = BakeSettings::from_stage_table(BakeSettings::draft(), Some(&t)).unwrap_err();
        assert!(e.message().contains(bad.split(' ').next().unwrap()), "{e}");
    }
}
