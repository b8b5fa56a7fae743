//! Adaptive sampling against fixed sampling at equal mean samples (issue 12, step 5).

mod common;

use bake::{BakeSettings, PageBake, Sky};
use common::{level, texel_normal, texel_sh};
use scene::procedural::{GltfBuilder, NodeSpec, material, quad};
use serde_json::json;

/// A floor (16^2 texels) whose only light is a rare bounce path: a small single-sided emitter
/// (0.1 x 0.1, radiance 50) 0.35 above the floor's centre faces up, at a white reflector
/// (0.3 x 0.3, facing down) 0.5 above the floor. The floor never sees the emitter's face; it
/// is lit only by gather rays that hit the reflector (about 0.3 sr of its hemisphere seen
/// from the centre, so a few percent of its samples, fewer towards the edges), where NEE
/// finds the emitter. Black sky.
fn rare_bounce() -> GltfBuilder {
    let mut b = GltfBuilder::default();
    b.materials
        .push(material("white", [0.8; 3], [0.0; 3], false));
    b.materials
        .push(material("light", [0.0; 3], [50.0; 3], false));
    let mut floor = quad();
    floor.material = Some(0);
    let floor = b.add_mesh("floor", floor);
    let mut lamp = quad();
    lamp.material = Some(1);
    let lamp = b.add_mesh("lamp", lamp);
    b.nodes.push(NodeSpec::mesh("floor", floor).resolution(16));
    let hidden = Some(json!({"kiln": {"receive": false}}));
    b.nodes.push(NodeSpec {
        translation: [0.0, 0.5, 0.0],
        rotation: [1.0, 0.0, 0.0, 0.0],
        scale: [0.3, 1.0, 0.3],
        extras: hidden.clone(),
        ..NodeSpec::mesh("reflector", floor)
    });
    b.nodes.push(NodeSpec {
        translation: [0.0, 0.35, 0.0],
        scale: [0.1, 1.0, 0.1],
        extras: hidden,
        ..NodeSpec::mesh("lamp", lamp)
    });
    b
}

/// Relative RMS errors `sqrt(sum (a - b)^2 / sum b^2)` over valid texels, RGB, of the SH's
/// irradiance at the texel normal and of `E_N`, against `reference`.
fn errors(page: &PageBake, reference: &PageBake, raster: &texel::PageRaster) -> (f64, f64) {
    let (mut sh, mut en, mut sh_den, mut en_den) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for t in 0..page.valid.len() {
        if !(page.valid[t] && reference.valid[t]) {
            continue;
        }
        let n = texel_normal(raster, t);
        let (a, b) = (
            texel_sh(page, t).eval_irradiance(n),
            texel_sh(reference, t).eval_irradiance(n),
        );
        for c in 0..3 {
            sh += ((a[c] - b[c]) as f64).powi(2);
            sh_den += (b[c] as f64).powi(2);
            let (x, y) = (page.irradiance[t * 3 + c], reference.irradiance[t * 3 + c]);
            en += ((x - y) as f64).powi(2);
            en_den += (y as f64).powi(2);
        }
    }
    ((sh / sh_den).sqrt(), (en / en_den).sqrt())
}

/// Issue 12, step 5: on a floor lit by a uniform sky of 1 and a rare bounce path (the
/// reflector scene above), adaptive sampling at the default preset (draft: 64..256 samples,
/// target 0.02) has no larger error than fixed sampling at the mean sample count it took, in
/// both the SH's irradiance at the normal and `E_N`, against a 2048-sample reference (seed
/// 1000). Errors are the RMS over seeds 0..4 of `sqrt(sum (a - b)^2 / sum b^2)` over valid
/// texels, RGB; deterministic (fixed seeds), so not a timing test. Observed: the previous rule
/// (batch means of the SH irradiance, no confidence bound, black texels stop) took 230 to 235
/// mean samples for SH 0.0270 / E_N 0.0271 against fixed 0.0234 / 0.0232 (16% worse: texels
/// whose first rounds missed the reflector stopped); the 99%-bound rule keeps nearly every
/// texel to 256 (mean 255.8 to 256) and ties fixed: SH 0.02074, E_N 0.02048 both (at
/// `bake::VERSION` 6: mean 254.9 to 255.9, SH 0.01781 against 0.01782).
#[test]
fn issue_12_adaptive_is_never_worse_than_fixed() {
    let run = adaptive_against_fixed(1.0, BakeSettings::default());
    // The rare path is real: the floor's centre gets more than the whole unoccluded sky's pi
    // (the reflector hides part of the sky; the rest comes from the emitter through it).
    assert!(run.centre > 1.05 * std::f32::consts::PI, "{}", run.centre);
    // Adaptive sampling adapted somewhere (some texels stopped before max_samples).
    let max = BakeSettings::default().max_samples as f64;
    assert!(run.means.iter().any(|&m| m < max), "{:?}", run.means);
    let ([a_sh, a_en], [f_sh, f_en]) = (run.adaptive, run.fixed);
    assert!(a_sh <= f_sh, "SH: adaptive {a_sh} > fixed {f_sh}");
    assert!(a_en <= f_en, "E_N: adaptive {a_en} > fixed {f_en}");
}

/// The same floor under a black sky: the rare path is its only light, so some texels' first
/// rounds are black. At the default preset (`draft`, 64..256 samples) they sample on to
/// `max_samples` ("Black texels" in `bake::integrator`: nothing converges to 2% here, so
/// adaptive is fixed at 256). With `stop_black_texels` (this test's settings with the field
/// set) they stopped at 64 and adaptive was 10% worse than fixed at its mean samples
/// (observed: mean 246 to 252, SH 0.1865 against 0.1693): why `draft` does not stop black
/// texels. At `final`, which does, no texel of the floor is black after its first 256
/// samples, so the rule changes nothing (observed: mean 1024, SH 0.08298 with and without it).
#[test]
fn black_first_rounds_sample_on_at_the_default_preset() {
    let run = adaptive_against_fixed(0.0, BakeSettings::default());
    assert!(run.centre > 0.05, "{}", run.centre);
    let max = BakeSettings::default().max_samples as f64;
    assert!(run.means.iter().all(|&m| m == max), "{:?}", run.means);
    assert_eq!(run.adaptive, run.fixed);
    let preset = BakeSettings::final_quality();
    assert!(preset.stop_black_texels);
    let run = adaptive_against_fixed(0.0, preset);
    let max = preset.max_samples as f64;
    assert!(run.means.iter().all(|&m| m == max), "{:?}", run.means);
    assert_eq!(run.adaptive, run.fixed);
}

/// What [`adaptive_against_fixed`] measured.
struct Run {
    /// The reference's `E_N` at the floor's centre (green).
    centre: f32,
    /// The adaptive bakes' mean samples, per seed.
    means: Vec<f64>,
    /// RMS over the seeds of the adaptive bakes' errors: SH irradiance at the normal, `E_N`.
    adaptive: [f64; 2],
    /// The same for fixed sampling at each adaptive bake's mean samples.
    fixed: [f64; 2],
}

/// Bakes the rare-bounce floor under a uniform sky of `sky`, adaptive (`preset`, without the
/// filter across texels, which mixes both alike) and fixed at the adaptive bake's mean
/// samples, seeds 0..4, against a 2048-sample reference (seed 1000).
fn adaptive_against_fixed(sky: f32, preset: BakeSettings) -> Run {
    let lv = level(&rare_bounce(), "floor");
    let sky = || Sky::Constant([sky; 3]);
    let preset = BakeSettings {
        denoise: bake::DenoiseSettings::OFF,
        ..preset
    };
    let reference = lv.bake(
        sky(),
        &BakeSettings {
            min_samples: 2048,
            max_samples: 2048,
            error_target: 0.0,
            seed: 1000,
            ..preset
        },
    );
    let (mut adaptive_sq, mut fixed_sq) = ([0.0f64; 2], [0.0f64; 2]);
    let mut means = Vec::new();
    for seed in 0..4 {
        let s = BakeSettings { seed, ..preset };
        let adaptive = lv.bake(sky(), &s);
        let mean = adaptive.stats.samples_mean.round() as u32;
        let fixed = lv.bake(
            sky(),
            &BakeSettings {
                min_samples: mean,
                max_samples: mean,
                error_target: 0.0,
                ..s
            },
        );
        let (a, f) = (
            errors(&adaptive, &reference, &lv.raster),
            errors(&fixed, &reference, &lv.raster),
        );
        adaptive_sq[0] += a.0 * a.0;
        adaptive_sq[1] += a.1 * a.1;
        fixed_sq[0] += f.0 * f.0;
        fixed_sq[1] += f.1 * f.1;
        means.push(adaptive.stats.samples_mean);
    }
    let run = Run {
        centre: reference.irradiance[(8 * 16 + 8) * 3 + 1],
        means,
        adaptive: adaptive_sq.map(|e| (e / 4.0).sqrt()),
        fixed: fixed_sq.map(|e| (e / 4.0).sqrt()),
    };
    eprintln!(
        "means {:?} | adaptive SH {:.5} E_N {:.5} | fixed SH {:.5} E_N {:.5}",
        run.means, run.adaptive[0], run.adaptive[1], run.fixed[0], run.fixed[1]
    );
    run
}

/// A floor enclosed in a closed double-sided box (`common::quad_with_box`, the box around the
/// quad) under a sky of 1 sees no light: at the preview and final presets every valid texel is
/// black after `min_samples` and stops there ("Black texels"); without `stop_black_texels`, or
/// with fixed sampling (`error_target = 0`), it takes `max_samples`.
#[test]
fn black_texels_stop_at_min_samples() {
    // The box double-sided: its inside then reflects (single-sided, the floor would see back
    // faces only and count as inside geometry).
    let mut b = common::quad_with_box(8, [0.0, 0.5, 0.0], 2.0);
    b.materials[0]["doubleSided"] = json!(true);
    let lv = level(&b, "quad");
    let valid_samples = |page: &PageBake| -> Vec<u32> {
        (0..page.valid.len())
            .filter(|&t| page.valid[t])
            .map(|t| page.samples[t])
            .collect()
    };
    for preset in [BakeSettings::preview(), BakeSettings::final_quality()] {
        assert!(preset.stop_black_texels);
        let adaptive = lv.bake(Sky::Constant([1.0; 3]), &preset);
        let samples = valid_samples(&adaptive);
        assert_eq!(samples.len(), 64, "every texel of the floor is valid");
        assert!(
            samples.iter().all(|&s| s == preset.min_samples),
            "{samples:?}"
        );
        assert!(adaptive.irradiance.iter().all(|&e| e == 0.0));
        let fixed = lv.bake(
            Sky::Constant([1.0; 3]),
            &BakeSettings {
                error_target: 0.0,
                ..preset
            },
        );
        let samples = valid_samples(&fixed);
        assert!(
            samples.iter().all(|&s| s == preset.max_samples),
            "{samples:?}"
        );
        let sampled_on = lv.bake(
            Sky::Constant([1.0; 3]),
            &BakeSettings {
                stop_black_texels: false,
                ..preset
            },
        );
        assert_eq!(valid_samples(&sampled_on), samples);
        assert_eq!(sampled_on.irradiance, fixed.irradiance);
    }
}
