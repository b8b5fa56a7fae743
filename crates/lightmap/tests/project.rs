//! Analytic and property tests of `project` and `filter_directions`.

#[path = "../examples/baked/mod.rs"]
mod baked;
#[path = "../examples/fields/mod.rs"]
mod fields;

use baked::{add_sun, baked_page, shadow_edge_page};

use glam::Vec3;
use lightmap::{Anchor, ProjectSettings, TexelFrame, filter_directions, project};
use proptest::prelude::*;
use sh::{FitDomain, Fitter, ShRgb};
use std::f32::consts::PI;
use texel::UNCOVERED;

fn settings(domain: FitDomain, filter_radius: f32, refine_direction: bool) -> ProjectSettings {
    ProjectSettings {
        domain,
        filter_radius,
        refine_direction,
        ..ProjectSettings::default_settings()
    }
}

fn page(sh: &ShRgb, n: usize) -> Vec<f32> {
    (0..n).flat_map(|_| sh.to_flat()).collect()
}

/// A uniform sky of radiance 1 over every texel of a tilted chart: the irradiance is pi for every
/// normal (integral of cos over the hemisphere), so the fit is C_amb = pi, C_dir = 0 (up to f32
/// rounding of the quadrature), on both domains and with or without filtering. Without
/// refinement the direction is the texel normal (no L1: the documented fallback of
/// `dominant_direction`); with it, the objective is flat in L, so any finite unit vector is right.
#[test]
fn uniform_sky_is_all_ambient() {
    let normal = Vec3::new(0.3, 0.9, -0.2).normalize();
    let frame = TexelFrame::uniform(6, 5, normal);
    let mut sky = ShRgb::ZERO;
    sky.coeffs[0] = [(4.0 * PI).sqrt(); 3];
    let sh = page(&sky, 30);
    for domain in [FitDomain::Hemisphere, FitDomain::Sphere] {
        for (radius, refine) in [(0.0, false), (2.0, false), (2.0, true)] {
            let out = project(&sh, &frame, &settings(domain, radius, refine)).unwrap();
            out.validate(30).unwrap();
            for t in 0..30 {
                for c in 0..3 {
                    assert!(
                        (out.ambient[t][c] - PI).abs() < 1e-4,
                        "{:?}",
                        out.ambient[t]
                    );
                    assert!(out.directional[t][c].abs() < 1e-4);
                }
                if !refine {
                    assert!(out.direction[t].distance(normal) < 1e-6);
                }
            }
            assert_eq!(out.stats.texels, 30);
            assert_eq!(out.stats.degenerate_texels, 0);
        }
    }
}

/// A single delta light of intensity I from d over a flat chart. Its SH is L_lm = I Y_lm(d), so
/// at L = d the irradiance bands are E0 = I/4, E1 = (2 pi / 3)(3 / 4 pi) I = I/2,
/// E2 = (pi / 4)(5 / 4 pi) I = 5 I / 16, and the sphere closed form gives
/// C_dir = 1.6 E1 + 0.6 E2 = 0.9875 I, C_amb = E0 - 0.4 E1 - 0.15 E2 = 0.003125 I.
/// The direction is d exactly (to f32), filtering identical directions changes nothing, and the
/// hemisphere result equals `sh`'s fit of the same texel.
#[test]
fn single_light_matches_closed_form_and_sh_fit() {
    let d = Vec3::new(0.3, 0.8, -0.5).normalize();
    let i = [2.0f32, 1.5, 0.5];
    let light = ShRgb::project_direction(d, i).unwrap();
    let frame = TexelFrame::uniform(5, 4, Vec3::Y);
    let sh = page(&light, 20);

    let out = project(&sh, &frame, &settings(FitDomain::Sphere, 2.0, false)).unwrap();
    let (amb_cf, dir_cf) = sh::sphere_closed_form(&light, d);
    for t in 0..20 {
        assert!(out.direction[t].distance(d) < 1e-6, "{}", out.direction[t]);
        for c in 0..3 {
            assert!((out.directional[t][c] - 0.9875 * i[c]).abs() < 1e-5 * i[c]);
            assert!((out.ambient[t][c] - 0.003125 * i[c]).abs() < 1e-5 * i[c]);
            assert!((out.directional[t][c] - dir_cf[c]).abs() < 1e-5);
            assert!((out.ambient[t][c] - amb_cf[c]).abs() < 1e-5);
        }
    }
    assert_eq!(out.stats.bounded_channels, 0);

    let fitter = Fitter::new();
    let reference = fitter.fit(&light, Vec3::Y, d, FitDomain::Hemisphere);
    for radius in [0.0, 2.0] {
        let out = project(&sh, &frame, &settings(FitDomain::Hemisphere, radius, false)).unwrap();
        for t in 0..20 {
            for c in 0..3 {
                assert!((out.ambient[t][c] - reference.ambient[c]).abs() < 1e-5);
                assert!((out.directional[t][c] - reference.directional[c]).abs() < 1e-5);
            }
            assert!(out.direction[t].distance(d) < 1e-6);
        }
    }
}

proptest! {
    /// Filtering a field of identical directions returns that direction everywhere (within
    /// 1e-6), whatever the strengths and the radius: a weighted mean of equal unit vectors is the
    /// vector itself.
    #[test]
    fn filtering_identical_directions_changes_nothing(
        d in (-1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0)
            .prop_filter("normalizable", |v| Vec3::new(v.0, v.1, v.2).length() > 0.1),
        strengths in proptest::collection::vec(0.0f32..10.0, 48),
        radius in 0.0f32..5.0,
    ) {
        let d = Vec3::new(d.0, d.1, d.2).normalize();
        let frame = TexelFrame::uniform(8, 6, Vec3::Y);
        let out = filter_directions(&[d; 48], &strengths, &frame, radius);
        for v in out {
            prop_assert!(v.distance(d) < 1e-6, "{v} vs {d}");
        }
    }
}

proptest! {
    /// Whatever the inputs (directions that are zero or NaN, strengths that are negative, NaN or
    /// infinite, charts and validity at random), every filtered direction of a valid texel is a
    /// finite unit vector, and invalid texels keep their input bit for bit.
    #[test]
    fn filtered_directions_are_unit_for_any_input(
        texels in proptest::collection::vec(
            (
                prop_oneof![
                    (-1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0).prop_map(|v| Vec3::new(v.0, v.1, v.2)),
                    Just(Vec3::ZERO),
                    Just(Vec3::NAN),
                ],
                prop_oneof![0.0f32..5.0, Just(-1.0), Just(f32::NAN), Just(f32::INFINITY)],
                0u32..3,
                any::<bool>(),
            ),
            30,
        ),
        radius in 0.01f32..4.0,
    ) {
        // (Radius 0 means no filtering: the input comes back as it is, as documented.)
        let mut frame = TexelFrame::uniform(6, 5, Vec3::Z);
        let mut dirs = Vec::new();
        let mut strength = Vec::new();
        for (t, (d, s, chart, valid)) in texels.iter().enumerate() {
            dirs.push(*d);
            strength.push(*s);
            frame.chart[t] = *chart;
            frame.valid[t] = *valid;
        }
        let out = filter_directions(&dirs, &strength, &frame, radius);
        for t in 0..30 {
            if frame.valid[t] {
                prop_assert!(out[t].is_finite() && (out[t].length() - 1.0).abs() < 1e-5, "{}", out[t]);
            } else {
                prop_assert_eq!(out[t].to_array().map(f32::to_bits), dirs[t].to_array().map(f32::to_bits));
            }
        }
    }
}

/// Two charts side by side (left half chart 0 with direction a, right half chart 1 with b): each
/// keeps its own direction exactly after filtering with radius 3. Control: when both halves are
/// one chart, the texels next to the border do mix (so the test can fail).
#[test]
fn filtering_never_mixes_charts() {
    let (w, h) = (10u32, 6u32);
    let a = Vec3::new(1.0, 1.0, 0.0).normalize();
    let b = Vec3::new(-1.0, 0.5, 0.3).normalize();
    let mut frame = TexelFrame::uniform(w, h, Vec3::Y);
    let mut dirs = Vec::new();
    for t in 0..(w * h) as usize {
        let left = (t % w as usize) < 5;
        frame.chart[t] = if left { 0 } else { 1 };
        dirs.push(if left { a } else { b });
    }
    let strength = vec![1.0; dirs.len()];
    let out = filter_directions(&dirs, &strength, &frame, 3.0);
    for t in 0..dirs.len() {
        assert!(out[t].distance(dirs[t]) < 1e-6, "texel {t}: {}", out[t]);
    }
    frame.chart.fill(0);
    let mixed = filter_directions(&dirs, &strength, &frame, 3.0);
    assert!(mixed[4].distance(a) > 0.1 && mixed[5].distance(b) > 0.1);
}

/// Opposite directions of equal strength cancel: the sum vanishes and each texel keeps its own.
/// Invalid texels never contribute and keep their direction.
#[test]
fn vanishing_sums_and_invalid_texels_keep_their_direction() {
    let mut frame = TexelFrame::uniform(2, 1, Vec3::Y);
    let out = filter_directions(&[Vec3::X, -Vec3::X], &[1.0, 1.0], &frame, 1.0);
    assert_eq!(out, vec![Vec3::X, -Vec3::X]);
    frame.valid[1] = false;
    let out = filter_directions(&[Vec3::X, Vec3::Z], &[1.0, 5.0], &frame, 1.0);
    assert_eq!(out, vec![Vec3::X, Vec3::Z]);
    // Mismatched sizes: the directions come back unchanged.
    assert_eq!(
        filter_directions(&[Vec3::X], &[1.0, 1.0], &frame, 1.0),
        vec![Vec3::X]
    );
}

/// The mean irradiance over the hemisphere of the fitted model, (C_amb m0 + C_dir m1) / m0 with
/// m0 = 2 pi and m1 = integral_H max(n . L, 0), against the SH's, r0 / m0 = sum_k E_k b0_k / m0,
/// for every texel of a noisy smooth field whose fit has no active bound: equal to f32 rounding
/// (1e-5 relative), with and without filtering. Filtering must also actually move directions
/// (so the test is not vacuous), and some light between the terms.
#[test]
fn filtering_keeps_hemisphere_mean_irradiance() {
    let field = fields::interior(24, 20, 0.4, 7);
    let n = field.frame.texels();
    let fitter = Fitter::new();
    let unfiltered = project(
        &field.noisy,
        &field.frame,
        &settings(FitDomain::Hemisphere, 0.0, false),
    )
    .unwrap();
    let filtered = project(
        &field.noisy,
        &field.frame,
        &settings(FitDomain::Hemisphere, 3.0, false),
    )
    .unwrap();
    let mut checked = 0;
    let mut moved = 0;
    for out in [&unfiltered, &filtered] {
        for t in 0..n {
            let sh = fields::texel_sh(&field.noisy, t);
            let normal = field.frame.normals[t];
            let l = out.direction[t];
            let report = fitter.fit_report(&sh, normal, l, FitDomain::Hemisphere);
            if report.bounds.iter().any(|&b| b != sh::Bound::Free) {
                continue;
            }
            checked += 1;
            let m = fitter.moments(normal, l, FitDomain::Hemisphere);
            let e = sh.convolve_irradiance();
            for c in 0..3 {
                let r0: f64 = (0..9).map(|k| e.coeffs[k][c] as f64 * m.b0[k]).sum();
                let sh_mean = r0 / m.m0;
                let model_mean =
                    (out.ambient[t][c] as f64 * m.m0 + out.directional[t][c] as f64 * m.m1) / m.m0;
                assert!(
                    (model_mean - sh_mean).abs() < 1e-5 * sh_mean.abs().max(1e-3),
                    "texel {t} channel {c}: {model_mean} vs {sh_mean}"
                );
            }
        }
    }
    for t in 0..n {
        if unfiltered.direction[t].angle_between(filtered.direction[t]) > 0.02 {
            moved += 1;
        }
    }
    assert!(checked > n, "only {checked} of {} fits were free", 2 * n);
    assert!(moved > n / 4, "filtering moved only {moved} directions");
    assert_ne!(unfiltered.ambient, filtered.ambient);
}

/// Degenerate texels on a 12x12 chart whose other texels hold one sky-and-sun SH:
/// - all-zero SH at (2, 9): ambient = directional = 0, direction = the normal without filtering
///   (its strength is 0; with filtering it takes its neighbours' direction, which C_dir = 0 hides);
/// - NaN at (2, 2) and +inf at (9, 9): treated as rejected and filled by dilation from their 8
///   neighbours, all equal, so they get exactly the neighbours' value;
/// - negative L0 at (9, 2) (irradiance < 0 over the whole hemisphere): both terms 0.
///
/// No output is NaN, the layers validate, and all four count as degenerate.
#[test]
fn degenerate_input_gives_documented_values() {
    let (w, h) = (12usize, 12usize);
    let frame = TexelFrame::uniform(w as u32, h as u32, Vec3::Y);
    let good = ShRgb::project_direction(Vec3::new(0.2, 1.0, 0.1).normalize(), [3.0; 3])
        .unwrap()
        .add(&ShRgb::from_lobe(
            &sh::Sh9::cap(Vec3::Y, 1.0).unwrap(),
            [0.3, 0.4, 0.5],
        ));
    let mut sh = page(&good, w * h);
    let at = |x: usize, y: usize| (y * w + x) * 27;
    sh[at(2, 9)..at(2, 9) + 27].fill(0.0);
    sh[at(2, 2) + 5] = f32::NAN;
    sh[at(9, 9) + 20] = f32::INFINITY;
    sh[at(9, 2)..at(9, 2) + 27].fill(0.0);
    sh[at(9, 2)] = -1.0;
    sh[at(9, 2) + 1] = -1.0;
    sh[at(9, 2) + 2] = -1.0;
    let unfiltered = project(&sh, &frame, &settings(FitDomain::Hemisphere, 0.0, false)).unwrap();
    unfiltered.validate(w * h).unwrap();
    let out = project(&sh, &frame, &ProjectSettings::default_settings()).unwrap();
    out.validate(w * h).unwrap();
    let reference = out.texel(0).unwrap();
    let t = |x: usize, y: usize| y * w + x;
    assert_eq!(out.ambient[t(2, 9)], [0.0; 3]);
    assert_eq!(out.directional[t(2, 9)], [0.0; 3]);
    assert_eq!(unfiltered.direction[t(2, 9)], Vec3::Y);
    assert_eq!(out.ambient[t(9, 2)], [0.0; 3]);
    assert_eq!(out.directional[t(9, 2)], [0.0; 3]);
    for bad in [t(2, 2), t(9, 9)] {
        assert_eq!(out.ambient[bad], reference.ambient);
        assert_eq!(out.directional[bad], reference.directional);
        assert!(out.direction[bad].distance(reference.direction) < 1e-6);
    }
    assert_eq!(out.stats.degenerate_texels, 4);
    assert_eq!(out.stats.dilated_texels, 2);
    assert_eq!(out.stats.texels, (w * h) as u64);
}

/// Uncovered texels: one ring away from a chart they take the chart's (uniform) value by
/// dilation; beyond `DILATION_RINGS` rings they stay zero with direction +Y. Coverage (the
/// frame) is not changed.
#[test]
fn uncovered_texels_are_dilated_a_few_rings() {
    let (w, h) = (12usize, 3usize);
    let mut frame = TexelFrame::uniform(w as u32, h as u32, Vec3::Y);
    for y in 0..h {
        for x in 2..w {
            frame.chart[y * w + x] = UNCOVERED;
            frame.valid[y * w + x] = false;
        }
    }
    let light = ShRgb::project_direction(Vec3::new(0.0, 1.0, 1.0).normalize(), [1.0; 3]).unwrap();
    let before = frame.clone();
    let out = project(
        &page(&light, w * h),
        &frame,
        &ProjectSettings::default_settings(),
    )
    .unwrap();
    assert_eq!(frame, before);
    out.validate(w * h).unwrap();
    let rings = lightmap::DILATION_RINGS as usize;
    for y in 0..h {
        for x in 0..w {
            let t = y * w + x;
            if x < 2 + rings {
                assert_eq!(out.ambient[t], out.ambient[0], "x {x}");
                assert!(out.direction[t].distance(out.direction[0]) < 1e-6);
            } else {
                assert_eq!(out.ambient[t], [0.0; 3]);
                assert_eq!(out.directional[t], [0.0; 3]);
                assert_eq!(out.direction[t], Vec3::Y);
            }
        }
    }
    assert_eq!(out.stats.dilated_texels, (rings * h) as u64);
    assert_eq!(out.stats.texels, (2 * h) as u64);
}

/// Bad buffers and frames are errors, not panics.
#[test]
fn bad_input_is_an_error() {
    let frame = TexelFrame::uniform(3, 3, Vec3::Y);
    let e = project(&[0.0; 26], &frame, &ProjectSettings::default_settings()).unwrap_err();
    assert_eq!(e.kind(), lightmap::ErrorKind::WrongLength);
    assert!(e.message().contains("243"));
    let mut broken = frame.clone();
    broken.normals[4] = Vec3::ZERO;
    let e = project(&[0.0; 243], &broken, &ProjectSettings::default_settings()).unwrap_err();
    assert_eq!(e.kind(), lightmap::ErrorKind::InvalidFrame);
    let e = project(
        &[0.0; 243],
        &frame,
        &settings(FitDomain::Sphere, f32::NAN, false),
    )
    .unwrap_err();
    assert_eq!(e.kind(), lightmap::ErrorKind::InvalidSetting);
}

/// Same bytes for 1 and 2 rayon threads (every field but the timing), with filtering and
/// refinement on a noisy sun-and-shadow page.
#[test]
fn deterministic_across_thread_counts() {
    let field = fields::sun_scene(24, 16, 0.5, 3);
    let s = settings(FitDomain::Hemisphere, 2.0, true);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let mut out = pool
            .install(|| project(&field.noisy, &field.frame, &s))
            .unwrap();
        out.stats.seconds = 0.0;
        out
    };
    let (a, b) = (run(1), run(2));
    let bits = |p: &lightmap::Projected| -> Vec<u32> {
        p.ambient
            .iter()
            .chain(&p.directional)
            .flatten()
            .copied()
            .chain(p.direction.iter().flat_map(|d| d.to_array()))
            .map(f32::to_bits)
            .collect()
    };
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(a.stats, b.stats);
}

fn anchored(anchor: Anchor) -> ProjectSettings {
    ProjectSettings {
        anchor,
        ..ProjectSettings::default_settings()
    }
}

/// Issue 12: a quad facing +Y under a sun of illuminance E_sun = 2 at 60 degrees from the normal
/// plus a dim uniform sky L_sky = 0.05, no bounces, 256 samples (the scene of bake's
/// `sun_at_60_degrees_exact_where_the_sh_is_band_limited`). The analytic irradiance at the
/// normal is E = E_sun cos 60 + pi L_sky = 1.1571, and the bake's E_N is within 0.1% of it
/// (shown there). Anchored, the final pair at the normal equals E_N up to f32 rounding, so it is
/// within 0.5% of E at every covered texel; the unanchored fit misses it by several percent (the
/// L2 band limit puts the SH's own value 6.8% low, and the hemisphere fit spreads its error
/// further), which the stats show as before/after.
///
/// The direction is the luminance L1 direction (filtered; all texels agree): the sun's L1 is
/// E_sun Y_1(s) and the sky's over the visible hemisphere pi L_sky Y_1(N), so the L1 vector is
/// parallel to E_sun s + pi L_sky N, 3.75 degrees from the sun towards the normal. That is
/// asserted within 0.5 degrees; the brief's "within 0.5 degrees of the sun" needs the exact
/// light directions of issue 12's step 2 (the directional term on the baked light), not the
/// anchor.
#[test]
fn issue_12_anchor_holds_the_sun_at_60_degrees() {
    let (e_sun, l_sky) = (2.0f32, 0.05f32);
    let mut b = scene::procedural::open_quad(4);
    // The courtyard's sun, made white with illuminance E_sun (this crate has no JSON
    // dependency of its own to write one).
    let mut sun = fixtures::courtyard(1, 4).lights[0].clone();
    sun["intensity"] = e_sun.into();
    sun["color"] = vec![1.0f32; 3].into();
    b.lights.push(sun);
    let a = 60f32.to_radians();
    let towards = Vec3::new(a.sin(), a.cos(), 0.0);
    b.nodes
        .push(fixtures::light_node("sun", 0, Vec3::Y, -towards));
    let (frame, page) = baked_page(&b, bake::Sky::Constant([l_sky; 3]), 256);
    let exact = e_sun * a.cos() + PI * l_sky;
    let l1 = (e_sun * towards + PI * l_sky * Vec3::Y).normalize();
    assert!((l1.angle_between(towards).to_degrees() - 3.75).abs() < 0.01);

    let before = lightmap::project_with_irradiance(
        &page.sh,
        Some(&page.irradiance),
        &frame,
        &anchored(Anchor::None),
    )
    .unwrap();
    let after = lightmap::project_with_irradiance(
        &page.sh,
        Some(&page.irradiance),
        &frame,
        &anchored(Anchor::Normal),
    )
    .unwrap();
    after.validate(frame.texels()).unwrap();
    let mut checked = 0;
    let mut worst_before = 0.0f32;
    for t in (0..frame.texels()).filter(|&t| frame.valid[t]) {
        let n = frame.normals[t];
        let at_normal = after.texel(t).unwrap().eval(n);
        let unanchored = before.texel(t).unwrap().eval(n);
        for c in 0..3 {
            let e_n = page.irradiance[3 * t + c];
            assert!(
                (at_normal[c] / exact - 1.0).abs() < 0.005,
                "texel {t}: pair {at_normal:?} at the normal vs E = {exact}"
            );
            assert!((at_normal[c] / e_n - 1.0).abs() < 1e-5, "texel {t}");
            worst_before = worst_before.max((unanchored[c] / exact - 1.0).abs());
        }
        let d = after.direction[t];
        assert!(
            d.angle_between(l1).to_degrees() < 0.5,
            "texel {t}: direction {d} is {} deg from the L1 prediction",
            d.angle_between(l1).to_degrees()
        );
        checked += 1;
    }
    assert!(checked >= 16, "{checked} texels");
    assert!(
        worst_before > 0.03,
        "the unanchored fit is {worst_before} off"
    );
    let s = after.stats.anchor.unwrap();
    assert_eq!(s.anchor, Anchor::Normal);
    assert_eq!(s.measured_texels, checked);
    assert!(s.after.normal_max < 1e-5, "{s:?}");
    assert!(s.before.normal_mean > 0.03, "{s:?}");
    assert!(s.after.hemisphere >= s.before.hemisphere, "{s:?}");
    assert_eq!((s.rejected_negative, s.rejected_non_finite), (0, 0));
    let s0 = before.stats.anchor.unwrap();
    assert_eq!(s0.before, s0.after);
    assert_eq!(s0.before, s.before);
}

/// Issue 12: an open floor facing +Y under a uniform sky of radiance 1. The incoming radiance is
/// the hemisphere cap about +Y, whose L2 irradiance is exactly E(n) = pi/2 + (pi/2) n . Y (no L2
/// part), and on the hemisphere of normals max(n . Y, 0) = n . Y: the fit is C_amb = C_dir =
/// pi/2 along +Y, and its value at the normal, pi, is already the exact irradiance there. So the
/// anchor changes nothing beyond the bake's noise. At 256 samples the unanchored terms are within
/// 0.9% of pi/2 (measured: the SH's L1 noise moves light between the two terms), their sum
/// within 0.1% of E_N (the SH and E_N come from the same samples; E_N itself is within 1/256 of
/// pi, bake's stratification bound): the anchor moves the sum by that 0.1% only. Asserted: both
/// fits within 1.5% of pi/2 per term and 0.5 degrees of +Y, their sums within 0.5% of each
/// other, and the unanchored error at the normal (the stats' "before") under 0.5%.
#[test]
fn issue_12_anchor_keeps_the_uniform_sky_over_an_open_floor() {
    let (frame, page) = baked_page(
        &scene::procedural::open_quad(8),
        bake::Sky::Constant([1.0; 3]),
        256,
    );
    let run = |a: Anchor| {
        lightmap::project_with_irradiance(&page.sh, Some(&page.irradiance), &frame, &anchored(a))
            .unwrap()
    };
    let (before, after) = (run(Anchor::None), run(Anchor::Normal));
    let half = PI / 2.0;
    let mut checked = 0;
    for t in (0..frame.texels()).filter(|&t| frame.valid[t]) {
        for out in [&before, &after] {
            for c in 0..3 {
                assert!(
                    (out.ambient[t][c] / half - 1.0).abs() < 0.015,
                    "texel {t}: {:?}",
                    out.ambient[t]
                );
                assert!(
                    (out.directional[t][c] / half - 1.0).abs() < 0.015,
                    "texel {t}: {:?}",
                    out.directional[t]
                );
            }
            assert!(out.direction[t].angle_between(Vec3::Y).to_degrees() < 0.5);
        }
        for c in 0..3 {
            let sum = |o: &lightmap::Projected| o.ambient[t][c] + o.directional[t][c];
            assert!((sum(&after) / sum(&before) - 1.0).abs() < 0.005);
        }
        checked += 1;
    }
    assert!(checked >= 64, "{checked} texels");
    let s = after.stats.anchor.unwrap();
    assert!(
        s.before.normal_max < 0.005 && s.after.normal_max < 1e-5,
        "{s:?}"
    );
}

/// FNV-1a 64 of the layers' bits, in the order ambient, directional, direction.
fn layer_hash(p: &lightmap::Projected) -> u64 {
    let mut h = 0xcbf29ce484222325u64;
    for v in p
        .ambient
        .iter()
        .chain(&p.directional)
        .flatten()
        .copied()
        .chain(p.direction.iter().flat_map(|d| d.to_array()))
    {
        for b in v.to_bits().to_le_bytes() {
            h = (h ^ b as u64).wrapping_mul(0x100000001b3);
        }
    }
    h
}

/// Issue 12: `anchor = "none"`, or no E_N at all, gives the bytes of the projection before the
/// anchor existed. The two hashes are those of `project` at commit 1fc4b91 (the last commit
/// without the anchor) on this noisy sun-and-shadow page, filtered (default settings) and
/// unfiltered. Control: the anchored layers are different bytes (E_N here is the SH's own
/// irradiance at the normal scaled by 1.05, which the unanchored fit does not meet).
#[test]
fn issue_12_anchor_none_gives_the_previous_bytes() {
    const FILTERED: u64 = 0x29b2_1b3d_a085_b16b;
    const UNFILTERED: u64 = 0x851c_2a44_f005_4bf2;
    let field = fields::sun_scene(24, 16, 0.5, 3);
    let n = field.frame.texels();
    let e_n: Vec<f32> = (0..n)
        .flat_map(|t| {
            fields::texel_sh(&field.noisy, t)
                .eval_irradiance(field.frame.normals[t])
                .map(|v| 1.05 * v.max(0.0))
        })
        .collect();
    for radius in [2.0, 0.0] {
        let pin = if radius > 0.0 { FILTERED } else { UNFILTERED };
        let base = ProjectSettings {
            filter_radius: radius,
            ..ProjectSettings::default_settings()
        };
        let none = ProjectSettings {
            anchor: Anchor::None,
            ..base
        };
        let plain = project(&field.noisy, &field.frame, &base).unwrap();
        assert_eq!(layer_hash(&plain), pin, "radius {radius}");
        assert_eq!(plain.stats.anchor, None);
        let with_none =
            lightmap::project_with_irradiance(&field.noisy, Some(&e_n), &field.frame, &none)
                .unwrap();
        assert_eq!(layer_hash(&with_none), pin, "radius {radius}");
        let without =
            lightmap::project_with_irradiance(&field.noisy, None, &field.frame, &base).unwrap();
        assert_eq!(layer_hash(&without), pin, "radius {radius}");
        let anchored =
            lightmap::project_with_irradiance(&field.noisy, Some(&e_n), &field.frame, &base)
                .unwrap();
        assert_ne!(layer_hash(&anchored), pin, "radius {radius}");
        anchored.validate(n).unwrap();
        let s = anchored.stats.anchor.unwrap();
        assert!(
            s.after.normal_max < 1e-5 && s.before.normal_mean > 1e-3,
            "{s:?}"
        );
    }
}

/// Anchors that are negative or not finite are rejected per texel, counted by reason, and never
/// an error: those texels are fitted unanchored (the same as `anchor = "none"` there). A buffer
/// of the wrong length is an error naming the expected size.
#[test]
fn issue_12_rejected_anchors_are_counted_not_fatal() {
    let field = fields::sun_scene(8, 6, 0.0, 1);
    let n = field.frame.texels();
    let mut e_n: Vec<f32> = (0..n)
        .flat_map(|t| fields::texel_sh(&field.noisy, t).eval_irradiance(field.frame.normals[t]))
        .collect();
    e_n[3 * 5 + 1] = -1.0;
    e_n[3 * 7] = f32::NAN;
    e_n[3 * 9 + 2] = f32::INFINITY;
    let s = ProjectSettings {
        filter_radius: 0.0,
        ..ProjectSettings::default_settings()
    };
    let out =
        lightmap::project_with_irradiance(&field.noisy, Some(&e_n), &field.frame, &s).unwrap();
    out.validate(n).unwrap();
    let a = out.stats.anchor.unwrap();
    assert_eq!((a.rejected_negative, a.rejected_non_finite), (1, 2));
    assert_eq!(a.measured_texels, n as u64 - 3);
    let none = project(&field.noisy, &field.frame, &s).unwrap();
    for t in [5, 7, 9] {
        for c in 0..3 {
            // The other channels of these texels stay anchored; the rejected one is unanchored.
            let rejected = e_n[3 * t + c] < 0.0 || !e_n[3 * t + c].is_finite();
            if rejected {
                assert_eq!(out.ambient[t][c], none.ambient[t][c]);
                assert_eq!(out.directional[t][c], none.directional[t][c]);
            }
        }
    }
    let e = lightmap::project_with_irradiance(&field.noisy, Some(&e_n[1..]), &field.frame, &s)
        .unwrap_err();
    assert_eq!(e.kind(), lightmap::ErrorKind::WrongLength);
    assert!(
        e.message().contains(&format!("{}", 3 * n)),
        "{}",
        e.message()
    );
}

/// The hemisphere error of the stats (the fit objective from the fitter's moments plus an exact
/// 15-node rule for int_H E^2) is `sh::metrics::hemisphere_irradiance_error` integrated exactly:
/// on single-texel pages of the noisy interior field (broad lobes, bumped normals), both fits agree with the
/// metric's equal-area grid at res 256 (midpoint error O(res^-2), about 1e-5 of the value here)
/// within 1e-3 relative.
#[test]
fn issue_12_hemisphere_error_matches_the_metric() {
    let field = fields::interior(6, 5, 0.3, 9);
    let fitter = Fitter::new();
    for t in 0..field.frame.texels() {
        let sh = fields::texel_sh(&field.noisy, t);
        let normal = field.frame.normals[t];
        let frame = TexelFrame::uniform(1, 1, normal);
        let e_n = sh.eval_irradiance(normal).map(|v| 1.1 * v.max(0.0));
        let s = ProjectSettings {
            filter_radius: 0.0,
            ..ProjectSettings::default_settings()
        };
        let out = lightmap::project_with_irradiance(&sh.to_flat(), Some(&e_n), &frame, &s).unwrap();
        let stats = out.stats.anchor.unwrap();
        let l = sh::dominant_direction(&sh, normal);
        let before = fitter.fit(&sh, normal, l, FitDomain::Hemisphere);
        let after = out.texel(0).unwrap();
        for (model, got) in [
            (before, stats.before.hemisphere),
            (after, stats.after.hemisphere),
        ] {
            let grid =
                sh::metrics::hemisphere_irradiance_error(&sh, normal, 256, |n| model.eval(n));
            assert!(
                (got / grid - 1.0).abs() < 1e-3,
                "texel {t}: {got} vs the grid's {grid}"
            );
        }
    }
}

fn with_lights(lights: lightmap::Lights) -> ProjectSettings {
    ProjectSettings {
        lights,
        ..ProjectSettings::default_settings()
    }
}

/// Issue 12, step 2: the quad under a sun at 60 degrees with a dim sky (E_sun = 2, L_sky =
/// 0.05; the scene of `issue_12_anchor_holds_the_sun_at_60_degrees`). With the bake's light
/// layer and `lights = "exact"`, the sun carries 86% of the value at the normal, so every
/// texel's pair lies on it: the direction is the sun's within 0.5 degrees (without it, the
/// filtered L1 direction is 3.75 degrees off), and the pair at the normal is within 0.5% of the
/// analytic E_sun cos 60 + pi L_sky. C_dir holds the sun's E_sun (0.5% noise allowed) plus what
/// of the sky's directional part the model carries along the sun (measured 0.043 of the sky's
/// 0.157; bounded by half of it). `lights = "sh"` gives `project_with_irradiance`'s bytes.
#[test]
fn issue_12_exact_light_holds_the_sun_at_60_degrees() {
    let (e_sun, l_sky) = (2.0f32, 0.05f32);
    let mut b = scene::procedural::open_quad(4);
    let a = 60f32.to_radians();
    let towards = Vec3::new(a.sin(), a.cos(), 0.0);
    add_sun(&mut b, e_sun, towards);
    let (frame, page) = baked_page(&b, bake::Sky::Constant([l_sky; 3]), 256);
    let exact = e_sun * a.cos() + PI * l_sky;
    let run = |lights| {
        lightmap::project_with_lights(
            &page.sh,
            Some(&page.irradiance),
            Some(&page.light),
            &frame,
            &with_lights(lights),
        )
        .unwrap()
    };
    let out = run(lightmap::Lights::Exact);
    out.validate(frame.texels()).unwrap();
    let mut checked = 0;
    for t in (0..frame.texels()).filter(|&t| frame.valid[t]) {
        let n = frame.normals[t];
        let at_normal = out.texel(t).unwrap().eval(n);
        for c in 0..3 {
            assert!(
                (at_normal[c] / exact - 1.0).abs() < 0.005,
                "texel {t}: pair {at_normal:?} at the normal vs E = {exact}"
            );
            let extra = out.directional[t][c] - e_sun;
            assert!(
                (-0.005 * e_sun..=0.5 * PI * l_sky).contains(&extra),
                "texel {t}: C_dir {:?} vs the sun's {e_sun}",
                out.directional[t]
            );
        }
        let d = out.direction[t];
        assert!(
            d.angle_between(towards).to_degrees() < 0.5,
            "texel {t}: direction {d} is {} deg from the sun",
            d.angle_between(towards).to_degrees()
        );
        checked += 1;
    }
    assert!(checked >= 16, "{checked} texels");
    let l = out.stats.lights.unwrap();
    assert_eq!((l.lit_texels, l.exact_texels), (checked, checked), "{l:?}");
    let sh_mode = run(lightmap::Lights::Sh);
    let plain = lightmap::project_with_irradiance(
        &page.sh,
        Some(&page.irradiance),
        &frame,
        &with_lights(lightmap::Lights::Exact),
    )
    .unwrap();
    assert_eq!(layer_hash(&sh_mode), layer_hash(&plain));
    assert_eq!(sh_mode.stats.lights, None);
    assert!(sh_mode.direction[5].angle_between(towards).to_degrees() > 3.0);
}

/// Issue 12, step 2: across the wall's shadow edge (`shadow_edge_page`), with exact lights:
/// - the pair at the normal is within 1% of E_N at every floor texel (the anchor);
/// - in full sun (x > 0.25) the direction is the sun's within 0.5 degrees;
/// - along every row, from the lit side into the shadow, the angle between the direction and
///   the sun never falls back by more than 1 degree (no flip: it turns once, from the sun to
///   the rest's direction), and no texel's direction is further from the sun than the furthest
///   of the shadow side (the rest: the sky the wall leaves) plus 2 degrees, nor below the floor.
#[test]
fn issue_12_exact_light_turns_smoothly_across_a_shadow_edge() {
    let baked::ShadowEdge {
        frame,
        page,
        floor_xz: xz,
        sun,
    } = shadow_edge_page(128);
    let out = lightmap::project_with_lights(
        &page.sh,
        Some(&page.irradiance),
        Some(&page.light),
        &frame,
        &ProjectSettings::default_settings(),
    )
    .unwrap();
    out.validate(frame.texels()).unwrap();
    let floor: Vec<usize> = (0..frame.texels())
        .filter(|&t| frame.valid[t] && xz[t].is_some())
        .collect();
    assert!(floor.len() >= 900, "{} floor texels", floor.len());
    // How far the rest alone turns the direction from the sun: the most over the shadow side
    // (x < -0.5, no sun: its direction is the rest's, which the wall tilts away from itself).
    let turn = floor
        .iter()
        .filter(|&&t| xz[t].unwrap().0 < -0.5)
        .map(|&t| out.direction[t].angle_between(sun).to_degrees())
        .fold(0.0f32, f32::max);
    assert!(
        turn > 20.0,
        "the shadow side's direction is {turn} deg from the sun"
    );
    for &t in &floor {
        let n = frame.normals[t];
        let at_normal = out.texel(t).unwrap().eval(n);
        for c in 0..3 {
            let e = page.irradiance[3 * t + c];
            assert!(
                (at_normal[c] / e - 1.0).abs() < 0.01,
                "texel {t}: {at_normal:?} vs {e}"
            );
        }
        let d = out.direction[t];
        let (x, _) = xz[t].unwrap();
        assert!(
            d.dot(n) > 0.0,
            "texel {t} at x = {x}: {d} is below the floor"
        );
        let a = d.angle_between(sun).to_degrees();
        assert!(
            a <= turn + 2.0,
            "texel {t} at x = {x}: {a} deg from the sun (shadow side {turn})"
        );
        if x > 0.25 {
            assert!(
                a < 0.5,
                "texel {t} at x = {x}: {a} deg from the sun in full sun"
            );
        }
    }
    // Rows: texels of equal z, ordered from the lit side (+x) into the shadow.
    let mut rows: std::collections::BTreeMap<i32, Vec<(f32, f32)>> = Default::default();
    for &t in &floor {
        let (x, z) = xz[t].unwrap();
        let a = out.direction[t].angle_between(sun).to_degrees();
        rows.entry((z * 1000.0).round() as i32)
            .or_default()
            .push((x, a));
    }
    for (z, mut row) in rows {
        row.sort_by(|p, q| q.0.total_cmp(&p.0));
        let mut most = 0.0f32;
        for &(x, a) in &row {
            assert!(
                a >= most - 1.0,
                "row z = {z}: at x = {x} the direction turns back to the sun ({a} after {most} deg)"
            );
            most = most.max(a);
        }
    }
}

/// The exact-light projection is the same bytes and stats on 1 and 2 threads (the shadow-edge
/// page, where lit, blended and shadowed texels meet).
#[test]
fn exact_lights_are_deterministic_across_thread_counts() {
    let edge = shadow_edge_page(32);
    let run = |threads| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let mut out = pool
            .install(|| {
                lightmap::project_with_lights(
                    &edge.page.sh,
                    Some(&edge.page.irradiance),
                    Some(&edge.page.light),
                    &edge.frame,
                    &ProjectSettings::default_settings(),
                )
            })
            .unwrap();
        out.stats.seconds = 0.0;
        out
    };
    let (a, b) = (run(1), run(2));
    assert_eq!(layer_hash(&a), layer_hash(&b));
    assert_eq!(a.stats, b.stats);
    assert!(a.stats.lights.unwrap().exact_texels > 0);
}
