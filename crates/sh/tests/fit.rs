//! Analytic and property tests of the ambient + directional fit.

// Index loops over channel c mirror the per-channel formulas.
#![allow(clippy::needless_range_loop)]

mod common;

use common::{Rng, brute_force_hemisphere};
use glam::Vec3;
use sh::metrics::hemisphere_irradiance_error;
use sh::quadrature::GaussLegendre;
use sh::{
    Bound, FitDomain, FitFlags, Fitter, Refinement, Sh9, ShRgb, dominant_direction,
    sphere_closed_form,
};
use std::f64::consts::PI;

/// Hemisphere mean of E by an exact product rule about N (E is a degree-2 polynomial: Gauss–
/// Legendre of order 3 in t = n . N in [0, 1] and 8 equispaced phi are exact for it).
fn hemisphere_mean_irradiance(sh: &ShRgb, n: Vec3) -> [f64; 3] {
    let gl = GaussLegendre::new(3).unwrap();
    let (u, v) = n.any_orthonormal_pair();
    let mut sum = [0.0; 3];
    for (t, wt) in gl.on_interval(0.0, 1.0) {
        let s = (1.0 - t * t).sqrt();
        for j in 0..8 {
            let phi = (j as f64 + 0.5) * std::f64::consts::TAU / 8.0;
            let d = t as f32 * n + s as f32 * (phi.cos() as f32 * u + phi.sin() as f32 * v);
            let e = sh.eval_irradiance(d);
            for c in 0..3 {
                sum[c] += wt * std::f64::consts::TAU / 8.0 * e[c] as f64;
            }
        }
    }
    sum.map(|s| s / (2.0 * PI))
}

fn scale(sh: &ShRgb, n: Vec3) -> f64 {
    let b = sh.irradiance_bands(n);
    b.iter()
        .map(|b| (b.e0.abs() + b.e1.abs() + b.e2.abs()) as f64)
        .fold(1e-30, f64::max)
}

/// Uniform sky of radiance 1: E(n) = pi everywhere, so on both domains and for any direction the
/// fit is C_amb = pi, C_dir = 0 (a constant is represented exactly).
#[test]
fn uniform_sky_fits_to_pure_ambient_pi() {
    let mut sky = ShRgb::ZERO;
    sky.coeffs[0] = [(4.0 * PI).sqrt() as f32; 3];
    let fitter = Fitter::new();
    for normal in [Vec3::Y, Vec3::new(0.3, -0.4, 0.8).normalize()] {
        for l in [normal, Vec3::X, Vec3::new(-1.0, -1.0, 0.2).normalize()] {
            for domain in [FitDomain::Hemisphere, FitDomain::Sphere] {
                let r = fitter.fit_report(&sky, normal, l, domain);
                for c in 0..3 {
                    assert!((r.value.ambient[c] as f64 - PI).abs() < 1e-5, "{r:?}");
                    assert!(r.value.directional[c].abs() < 1e-5, "{r:?}");
                }
            }
        }
        assert_eq!(dominant_direction(&sky, normal), normal);
    }
}

/// A single delta light of unit radiance from d: E_0 = 1/4, E_1(d) = 1/2, E_2(d) = 5/16, so the
/// sphere fit at L = d is exactly C_dir = 1.6/2 + 0.6 * 5/16 = 0.9875 and
/// C_amb = 1/4 - 0.4/2 - 0.15 * 5/16 = 0.003125 per unit colour; the dominant direction is d.
#[test]
fn single_light_sphere_fit_is_the_closed_form() {
    let d = Vec3::new(0.2, 0.9, 0.3).normalize();
    let colour = [2.0f32, 1.0, 0.5];
    let sh = ShRgb::project_direction(d, colour).unwrap();
    let l = dominant_direction(&sh, Vec3::Y);
    assert!(l.distance(d) < 1e-6);
    let r = Fitter::new().fit_report(&sh, Vec3::Y, l, FitDomain::Sphere);
    for c in 0..3 {
        let k = colour[c] as f64;
        assert!(
            (r.value.directional[c] as f64 - 0.9875 * k).abs() < 1e-5 * k,
            "{r:?}"
        );
        assert!(
            (r.value.ambient[c] as f64 - 0.003125 * k).abs() < 1e-5 * k,
            "{r:?}"
        );
    }
    assert_eq!(r.bounds, [Bound::Free; 3]);
}

/// A single delta light on the hemisphere domain, for the light at the normal, 60 degrees and
/// 120 degrees (below the horizon) from it: the fit equals an independent brute-force least
/// squares on a dense equal-area grid (320k normals; its own error is O(1e-5)).
#[test]
fn single_light_hemisphere_fit_matches_brute_force() {
    let fitter = Fitter::new();
    let normal = Vec3::Y;
    for angle in [0.0f32, 60.0, 120.0] {
        let a = angle.to_radians();
        let d = Vec3::new(a.sin(), a.cos(), 0.0);
        let sh = ShRgb::project_direction(d, [1.0, 0.5, 0.25]).unwrap();
        let l = dominant_direction(&sh, normal);
        let r = fitter.fit_report(&sh, normal, l, FitDomain::Hemisphere);
        let bf = brute_force_hemisphere(&sh, normal, l, 400);
        // All three are unconstrained (C_amb > 0: the L2 ringing leaves some light everywhere
        // on the hemisphere), so the unbounded brute force is the right reference.
        assert_eq!(r.bounds, [Bound::Free; 3]);
        for c in 0..3 {
            let s = bf[c].0.abs() + bf[c].1.abs();
            assert!(
                (r.value.ambient[c] as f64 - bf[c].0).abs() < 2e-4 * s,
                "{angle}: {r:?} {bf:?}"
            );
            assert!(
                (r.value.directional[c] as f64 - bf[c].1).abs() < 2e-4 * s,
                "{angle}: {r:?} {bf:?}"
            );
        }
    }
}

/// The h-weighted moments have closed forms in the angle g between N and L (lune frame):
/// m1 = integral_H(N) max(n . L, 0) = pi (1 + cos g) / 2 and
/// m2 = integral_H(N) max(n . L, 0)^2 = (4/3) (pi/2 - g/2 + sin(2g)/4); the fitter's rule must
/// reproduce them for g from 0 to pi, and b1 must match a dense brute-force grid.
#[test]
fn hemisphere_moments_match_closed_forms_and_brute_force() {
    let fitter = Fitter::new();
    let n = Vec3::new(0.1, 0.9, -0.2).normalize();
    let (u, _) = n.any_orthonormal_pair();
    for g_deg in [0.0f64, 1e-7, 30.0, 89.0, 90.0, 135.0, 170.0, 179.9, 180.0] {
        let g = g_deg.to_radians();
        let l = (g.cos() as f32 * n + g.sin() as f32 * u).normalize();
        let g = (n.dot(l) as f64).clamp(-1.0, 1.0).acos();
        let m = fitter.moments(n, l, FitDomain::Hemisphere);
        assert!((m.m0 - 2.0 * PI).abs() < 1e-15);
        let m1 = PI * (1.0 + g.cos()) / 2.0;
        let m2 = 4.0 / 3.0 * (PI / 2.0 - g / 2.0 + (2.0 * g).sin() / 4.0);
        assert!((m.m1 - m1).abs() < 1e-6, "g={g_deg}: m1 {} vs {m1}", m.m1);
        assert!((m.m2 - m2).abs() < 1e-6, "g={g_deg}: m2 {} vs {m2}", m.m2);
        let grid = sh::metrics::hemisphere_grid(n, 300);
        let dw = PI / (300.0 * 300.0);
        for k in 0..9 {
            let bf: f64 = grid
                .iter()
                .map(|&d| dw * sh::basis::basis_f64(d.as_dvec3())[k] * d.dot(l).max(0.0) as f64)
                .sum();
            assert!(
                (m.b1[k] - bf).abs() < 1e-4,
                "g={g_deg} k={k}: {} vs {bf}",
                m.b1[k]
            );
        }
    }
}

/// Convergence of the fixed lune rule: doubling the order (10 to 20) changes the fitted
/// coefficients by less than 1e-6 relative (to the irradiance scale of the texel), for 100
/// random radiance functions, normals and directions, a third of them with L more than 120
/// degrees from N.
#[test]
fn hemisphere_quadrature_is_converged() {
    let lo = Fitter::new();
    let hi = Fitter::with_order(2 * Fitter::DEFAULT_ORDER).unwrap();
    let mut rng = Rng::new(7);
    let mut worst = 0.0f64;
    for i in 0..100 {
        let sh = if i % 2 == 0 {
            rng.radiance()
        } else {
            rng.wild()
        };
        let n = rng.dir();
        let mut l = rng.dir();
        if i % 3 == 0 {
            let (u, _) = n.any_orthonormal_pair();
            let g = rng.range(2.1, 3.13);
            l = (g.cos() * n + g.sin() * u).normalize();
        }
        let a = lo.fit(&sh, n, l, FitDomain::Hemisphere);
        let b = hi.fit(&sh, n, l, FitDomain::Hemisphere);
        let s = scale(&sh, n);
        for c in 0..3 {
            worst = worst.max((a.ambient[c] - b.ambient[c]).abs() as f64 / s);
            worst = worst.max((a.directional[c] - b.directional[c]).abs() as f64 / s);
        }
    }
    assert!(worst < 1e-6, "worst relative change {worst}");
}

/// For 100 random radiance functions (fixed seed), with L the dominant direction: the hemisphere
/// fit's error on the hemisphere is never larger than the sphere fit's (it is the minimizer
/// there; slack 1e-7 for the grid metric), and the sphere fit equals the closed form to 1e-6
/// relative whenever no bound is active (and no bound is active in most cases).
#[test]
fn hemisphere_fit_beats_sphere_fit_on_the_hemisphere() {
    let fitter = Fitter::new();
    let mut rng = Rng::new(11);
    let mut compared = 0;
    for _ in 0..100 {
        let sh = rng.radiance();
        let n = rng.dir();
        let l = dominant_direction(&sh, n);
        let hemi = fitter.fit(&sh, n, l, FitDomain::Hemisphere);
        let sphere = fitter.fit_report(&sh, n, l, FitDomain::Sphere);
        let e_h = hemisphere_irradiance_error(&sh, n, 64, |m| hemi.eval(m));
        let e_s = hemisphere_irradiance_error(&sh, n, 64, |m| sphere.value.eval(m));
        assert!(e_h <= e_s + 1e-7, "hemisphere {e_h} > sphere {e_s}");
        if sphere.bounds == [Bound::Free; 3] {
            compared += 1;
            let (amb, dir) = sphere_closed_form(&sh, l);
            let s = scale(&sh, l);
            for c in 0..3 {
                assert!((sphere.value.ambient[c] - amb[c]).abs() as f64 <= 1e-6 * s);
                assert!((sphere.value.directional[c] - dir[c]).abs() as f64 <= 1e-6 * s);
            }
        }
    }
    assert!(compared >= 80, "only {compared} unconstrained sphere fits");
}

/// With no bound active the model keeps the hemisphere's mean irradiance exactly:
/// C_amb + C_dir m1 / (2 pi) with m1 = pi (1 + cos g) / 2 equals the mean of E over H(N)
/// (computed by an exact rule). Checked over 100 random cases.
#[test]
fn mean_irradiance_is_preserved_without_active_bounds() {
    let fitter = Fitter::new();
    let mut rng = Rng::new(3);
    let mut checked = 0;
    for i in 0..100 {
        let sh = rng.radiance();
        let n = rng.dir();
        let l = if i % 2 == 0 {
            dominant_direction(&sh, n)
        } else {
            rng.dir()
        };
        let r = fitter.fit_report(&sh, n, l, FitDomain::Hemisphere);
        let mean_e = hemisphere_mean_irradiance(&sh, n);
        let g = (n.dot(l) as f64).clamp(-1.0, 1.0).acos();
        let mean_h = (1.0 + g.cos()) / 4.0;
        for c in 0..3 {
            if r.bounds[c] != Bound::Free {
                continue;
            }
            checked += 1;
            let mean_model = r.value.ambient[c] as f64 + r.value.directional[c] as f64 * mean_h;
            assert!(
                (mean_model - mean_e[c]).abs() < 1e-5 * mean_e[c].abs().max(1e-3),
                "{r:?}"
            );
        }
    }
    assert!(checked >= 200, "only {checked} unconstrained channels");
}

/// Bounds: for wild (ringing) SH and random directions every output is finite and >= 0, and an
/// active bound is a true constrained optimum: no feasible point on a grid around it has a lower
/// objective F(a, b) = a^2 m0 + 2ab m1 + b^2 m2 - 2 (a r0 + b r1).
#[test]
fn bounds_are_respected_and_optimal() {
    let fitter = Fitter::new();
    let mut rng = Rng::new(5);
    let mut active = 0;
    for _ in 0..100 {
        let sh = rng.wild();
        let n = rng.dir();
        let l = rng.dir();
        for domain in [FitDomain::Hemisphere, FitDomain::Sphere] {
            let r = fitter.fit_report(&sh, n, l, domain);
            let m = fitter.moments(n, l, domain);
            for c in 0..3 {
                let (a, b) = (r.value.ambient[c] as f64, r.value.directional[c] as f64);
                assert!(a >= 0.0 && b >= 0.0 && a.is_finite() && b.is_finite());
                if r.bounds[c] == Bound::Free {
                    continue;
                }
                active += 1;
                assert!(r.flags.contains(FitFlags::BOUND_ACTIVE));
                let e = sh.channel(c).convolve_irradiance().coeffs.map(|v| v as f64);
                let r0: f64 = (0..9).map(|k| e[k] * m.b0[k]).sum();
                let r1: f64 = (0..9).map(|k| e[k] * m.b1[k]).sum();
                let f = |a: f64, b: f64| {
                    a * a * m.m0 + 2.0 * a * b * m.m1 + b * b * m.m2 - 2.0 * (a * r0 + b * r1)
                };
                let best = f(a, b);
                let s = 1e-3 * (a + b + 1.0);
                for da in -2..=2 {
                    for db in -2..=2 {
                        let (x, y) = (a + da as f64 * s, b + db as f64 * s);
                        if x >= 0.0 && y >= 0.0 {
                            assert!(f(x, y) >= best - 1e-9 * best.abs().max(1.0), "{r:?}");
                        }
                    }
                }
            }
        }
    }
    assert!(active > 0, "the wild cases should activate some bound");
}

/// Degenerate inputs give defined, finite, flagged results.
#[test]
fn degenerate_inputs() {
    let fitter = Fitter::new();
    // All zero: zero output, no flag beyond "both bounds" (nothing to represent).
    let r = fitter.fit_report(&ShRgb::ZERO, Vec3::Y, Vec3::Y, FitDomain::Hemisphere);
    assert_eq!(r.value.ambient, [0.0; 3]);
    assert_eq!(r.value.directional, [0.0; 3]);
    assert_eq!(r.value.direction, Vec3::Y);
    assert!(!r.flags.contains(FitFlags::NON_FINITE_INPUT));

    // NaN and Inf coefficients are treated as 0 and flagged.
    let base = ShRgb::project_direction(Vec3::Y, [1.0; 3]).unwrap();
    for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
        let mut sh = base;
        sh.coeffs[4][1] = bad;
        let r = fitter.fit_report(&sh, Vec3::Y, Vec3::Y, FitDomain::Hemisphere);
        assert!(r.flags.contains(FitFlags::NON_FINITE_INPUT));
        let mut clean = base;
        clean.coeffs[4][1] = 0.0;
        assert_eq!(
            r.value,
            fitter.fit(&clean, Vec3::Y, Vec3::Y, FitDomain::Hemisphere)
        );
    }

    // Unusable normal: sphere domain, flagged; unusable direction: the normal is used.
    let r = fitter.fit_report(&base, Vec3::NAN, Vec3::Y, FitDomain::Hemisphere);
    assert!(r.flags.contains(FitFlags::INVALID_NORMAL));
    assert_eq!(
        r.value,
        fitter.fit(&base, Vec3::Y, Vec3::Y, FitDomain::Sphere)
    );
    let r = fitter.fit_report(&base, Vec3::X, Vec3::ZERO, FitDomain::Hemisphere);
    assert!(r.flags.contains(FitFlags::INVALID_DIRECTION));
    assert_eq!(r.value.direction, Vec3::X);
    let r = fitter.fit_report(&base, Vec3::ZERO, Vec3::INFINITY, FitDomain::Hemisphere);
    assert!(
        r.flags
            .contains(FitFlags::INVALID_NORMAL | FitFlags::INVALID_DIRECTION)
    );
    assert_eq!(r.value.direction, Vec3::Y);

    // L = -N on the hemisphere: the lune is empty, C_dir = 0 and C_amb is the hemisphere mean.
    let r = fitter.fit_report(&base, Vec3::Y, -Vec3::Y, FitDomain::Hemisphere);
    assert!(r.flags.contains(FitFlags::NO_DIRECTIONAL_SUPPORT));
    let mean = hemisphere_mean_irradiance(&base, Vec3::Y);
    for c in 0..3 {
        assert_eq!(r.value.directional[c], 0.0);
        assert!((r.value.ambient[c] as f64 - mean[c]).abs() < 1e-6);
    }

    // Negative irradiance (ringing of a light behind the surface, and a negated sky): outputs
    // stay >= 0; the negated sky has nothing positive, so both are 0.
    let behind = ShRgb::project_direction(-Vec3::Y, [5.0; 3]).unwrap();
    let r = fitter.fit_report(&behind, Vec3::Y, Vec3::Y, FitDomain::Hemisphere);
    assert!(
        r.value
            .ambient
            .iter()
            .chain(&r.value.directional)
            .all(|v| *v >= 0.0 && v.is_finite())
    );
    let mut neg = ShRgb::ZERO;
    neg.coeffs[0] = [-1.0; 3];
    let r = fitter.fit_report(&neg, Vec3::Y, Vec3::Y, FitDomain::Hemisphere);
    assert_eq!(r.bounds, [Bound::BothZero; 3]);
    assert_eq!(r.value.ambient, [0.0; 3]);

    // Huge but finite coefficients: finite outputs (clamped to f32::MAX and flagged if needed).
    let mut huge = ShRgb::ZERO;
    huge.coeffs = [[f32::MAX; 3]; 9];
    for domain in [FitDomain::Hemisphere, FitDomain::Sphere] {
        let r = fitter.fit_report(&huge, Vec3::Y, Vec3::X, domain);
        assert!(
            r.value
                .ambient
                .iter()
                .chain(&r.value.directional)
                .all(|v| v.is_finite())
        );
        assert!(r.flags.contains(FitFlags::OUTPUT_CLAMPED));
    }
}

/// The refinement never raises the objective (only strict improvements are accepted), so the
/// refined fit's error on the domain is never larger; for a sun plus a broad coloured lobe on
/// the side the L1 direction is a compromise and the refinement strictly improves it.
#[test]
fn refinement_never_lowers_fit_quality() {
    let fitter = Fitter::new();
    let mut rng = Rng::new(9);
    for _ in 0..40 {
        let sh = rng.radiance();
        let n = rng.dir();
        let start = dominant_direction(&sh, n);
        for domain in [FitDomain::Hemisphere, FitDomain::Sphere] {
            let refined = fitter.refine_direction(&sh, n, start, domain, Refinement::fast());
            let j0 = fitter.objective(&sh, n, start, domain);
            let j1 = fitter.objective(&sh, n, refined, domain);
            assert!(j1 <= j0, "objective rose: {j0} -> {j1}");
            assert!((refined.length() - 1.0).abs() < 1e-5);
        }
    }
    let sun = ShRgb::project_direction(Vec3::new(0.6, 0.8, 0.0), [4.0; 3]).unwrap();
    let side = ShRgb::from_lobe(
        &Sh9::cap(Vec3::new(-0.8, 0.3, 0.5), 1.2).unwrap(),
        [0.3, 0.6, 1.0],
    );
    let sh = sun.add(&side);
    let n = Vec3::Y;
    let start = dominant_direction(&sh, n);
    let refined =
        fitter.refine_direction(&sh, n, start, FitDomain::Hemisphere, Refinement::standard());
    let j0 = fitter.objective(&sh, n, start, FitDomain::Hemisphere);
    let j1 = fitter.objective(&sh, n, refined, FitDomain::Hemisphere);
    assert!(j1 < j0, "{j0} -> {j1}");
    let before = fitter.fit(&sh, n, start, FitDomain::Hemisphere);
    let after = fitter.fit(&sh, n, refined, FitDomain::Hemisphere);
    let e0 = hemisphere_irradiance_error(&sh, n, 128, |m| before.eval(m));
    let e1 = hemisphere_irradiance_error(&sh, n, 128, |m| after.eval(m));
    assert!(e1 < e0, "error {e0} -> {e1}");
}

/// Determinism: the same inputs give bit-identical outputs from independently built fitters.
#[test]
fn fits_are_bit_reproducible() {
    let mut rng = Rng::new(1);
    let sh = rng.radiance();
    let n = rng.dir();
    let a = Fitter::new().fit_dominant(&sh, n, FitDomain::Hemisphere, Some(Refinement::fast()));
    let b = Fitter::new().fit_dominant(&sh, n, FitDomain::Hemisphere, Some(Refinement::fast()));
    assert_eq!(
        a.value.ambient.map(f32::to_bits),
        b.value.ambient.map(f32::to_bits)
    );
    assert_eq!(
        a.value.directional.map(f32::to_bits),
        b.value.directional.map(f32::to_bits)
    );
    assert_eq!(
        a.value.direction.to_array().map(f32::to_bits),
        b.value.direction.to_array().map(f32::to_bits)
    );
}

/// Issue 12, step 3: the anchored fit holds the value at the normal exactly,
/// `C_amb + C_dir max(N . L, 0) = E_N` in every channel, with both terms >= 0, for any plausible
/// radiance and any non-negative anchor (here the band-limited value scaled by 0.8 to 1.25, as
/// an unbiased estimate of a sun differs from it).
#[test]
fn anchored_fit_holds_the_value_at_the_normal() {
    let fitter = Fitter::new();
    let mut rng = Rng::new(12);
    for _ in 0..500 {
        let sh = rng.radiance();
        let n = rng.dir();
        let l = dominant_direction(&sh, n);
        let e_sh = sh.eval_irradiance(n);
        let anchor = [0, 1, 2].map(|c| e_sh[c].max(0.0) * rng.range(0.8, 1.25));
        let r = fitter.fit_anchored(&sh, n, l, FitDomain::Hemisphere, anchor);
        let c = n.dot(r.value.direction).max(0.0);
        for ch in 0..3 {
            let (a, b) = (r.value.ambient[ch], r.value.directional[ch]);
            assert!(a >= 0.0 && b >= 0.0, "{r:?}");
            let at_normal = a + b * c;
            assert!(
                (at_normal - anchor[ch]).abs() <= 1e-5 * anchor[ch].max(1e-3),
                "{at_normal} vs {}: {r:?}",
                anchor[ch]
            );
        }
        assert!(!r.flags.contains(FitFlags::ANCHOR_REJECTED));
    }
}

/// The anchored pair is the best pair on the constraint line: no other b in [0, E_N / c] (with
/// a = E_N - b c) has a lower hemisphere error (checked by a scan of 200 values on the exact
/// error metric), and it never beats the unanchored fit (which is free of the constraint).
#[test]
fn anchored_fit_is_the_constrained_least_squares_optimum() {
    let fitter = Fitter::new();
    let mut rng = Rng::new(13);
    for _ in 0..40 {
        let sh = rng.radiance();
        let n = rng.dir();
        let l = dominant_direction(&sh, n);
        let e_sh = sh.eval_irradiance(n);
        let anchor = [0, 1, 2].map(|c| e_sh[c].max(0.0) * rng.range(0.9, 1.1));
        let fitted = fitter.fit_anchored(&sh, n, l, FitDomain::Hemisphere, anchor);
        let c = n.dot(fitted.value.direction).max(0.0);
        let err = |amb: [f32; 3], dir: [f32; 3]| {
            hemisphere_irradiance_error(&sh, n, 48, |m| {
                let h = m.dot(fitted.value.direction).max(0.0);
                [0, 1, 2].map(|k| amb[k] + dir[k] * h)
            })
        };
        let best = err(fitted.value.ambient, fitted.value.directional);
        for i in 0..=200 {
            let t = i as f32 / 200.0;
            let dir = [0, 1, 2].map(|k| {
                let hi = if c > 0.0 {
                    anchor[k] / c
                } else {
                    4.0 * anchor[k]
                };
                t * hi
            });
            let amb = [0, 1, 2].map(|k| (anchor[k] - dir[k] * c).max(0.0));
            assert!(err(amb, dir) >= best * (1.0 - 1e-3) - 1e-9, "t = {t}");
        }
        let free = fitter.fit_report(&sh, n, l, FitDomain::Hemisphere);
        assert!(err(free.value.ambient, free.value.directional) <= best * (1.0 + 1e-3) + 1e-9);
    }
}

/// Where the model is already exact the anchor costs nothing: radiance L from every direction
/// has E(n) = pi L for every normal, which the free fit reproduces exactly (so also at N), and
/// anchoring it at E_N = pi L gives the same pair. A negative or NaN anchor is rejected with a
/// flag, and that channel is fitted as without an anchor.
#[test]
fn anchored_fit_matches_the_free_fit_where_they_agree() {
    let fitter = Fitter::new();
    let n = Vec3::Y;
    let mut sh = ShRgb::ZERO;
    let k = (4.0 * std::f32::consts::PI).sqrt();
    sh.coeffs[0] = [k; 3];
    let l = dominant_direction(&sh, n);
    let free = fitter.fit_report(&sh, n, l, FitDomain::Hemisphere);
    let e = sh.eval_irradiance(n);
    let anchored = fitter.fit_anchored(&sh, n, l, FitDomain::Hemisphere, e);
    for c in 0..3 {
        assert!((anchored.value.ambient[c] - free.value.ambient[c]).abs() < 1e-5);
        assert!((anchored.value.directional[c] - free.value.directional[c]).abs() < 1e-5);
    }
    let rejected = fitter.fit_anchored(&sh, n, l, FitDomain::Hemisphere, [-1.0, f32::NAN, 1.0]);
    assert!(rejected.flags.contains(FitFlags::ANCHOR_REJECTED));
    assert_eq!(rejected.value.ambient[0], free.value.ambient[0]);
}

/// J = integral of max(n . l, 0) max(n . L, 0) over a domain, by a fine product rule about the
/// domain's pole (t = n . pole in [lo, 1], phi): the kinks cost it its exponential convergence,
/// so it is only a reference at high order (order 256: error ~1e-5 of J).
fn lobe_product_reference(pole: glam::DVec3, l: glam::DVec3, dir: glam::DVec3, lo: f64) -> f64 {
    let gl = GaussLegendre::new(sh::quadrature::MAX_ORDER).unwrap();
    let (u, v) = pole.any_orthonormal_pair();
    const PHI: usize = 720;
    let w_phi = std::f64::consts::TAU / PHI as f64;
    let mut j = 0.0;
    for (t, wt) in gl.on_interval(lo, 1.0) {
        let s = (1.0 - t * t).max(0.0).sqrt();
        for k in 0..PHI {
            let phi = (k as f64 + 0.5) * w_phi;
            let n = t * pole + s * (phi.cos() * u + phi.sin() * v);
            j += wt * w_phi * n.dot(l).max(0.0) * n.dot(dir).max(0.0);
        }
    }
    j
}

/// Issue 12, step 2: the lobe product J of the fit with an exact lobe agrees with a brute-force
/// integral, on the hemisphere (the lune rule at `LOBE_ORDER`, within 1e-4 of m2 = the value at
/// l = L) and on the sphere (closed form), for random normals, lobes and directions.
#[test]
fn lobe_product_matches_brute_force() {
    let fitter = Fitter::new();
    let mut rng = Rng::new(21);
    for _ in 0..12 {
        let n = rng.dir().as_dvec3().normalize();
        let l = rng.dir().as_dvec3().normalize();
        let dir = rng.dir().as_dvec3().normalize();
        let scale = fitter
            .moments(n.as_vec3(), dir.as_vec3(), FitDomain::Hemisphere)
            .m2
            .max(1e-3);
        let hemi = fitter.lobe_product(n, l, dir, FitDomain::Hemisphere);
        let reference = lobe_product_reference(n, l, dir, 0.0);
        assert!(
            (hemi - reference).abs() < 1e-4 * scale,
            "hemisphere: {hemi} vs {reference}"
        );
        let sphere = fitter.lobe_product(n, l, dir, FitDomain::Sphere);
        let reference = lobe_product_reference(n, l, dir, -1.0);
        assert!(
            (sphere - reference).abs() < 1e-4,
            "sphere: {sphere} vs {reference}"
        );
    }
}

/// Issue 12, step 2: a lobe on the pair's own direction is held exactly. Rest = a uniform sky
/// of radiance L (E = pi L for every normal), lobe s along a sun 60 degrees from the normal: the
/// free fit along the sun is C_amb = pi L, C_dir = s (both exact in the model), on the
/// hemisphere and on the sphere; anchored at the true E_N = pi L + s / 2 the pair is the same.
#[test]
fn lobe_on_the_pairs_direction_is_exact() {
    let fitter = Fitter::new();
    let n = Vec3::Y;
    let sun = Vec3::new(3f32.sqrt(), 1.0, 0.0).normalize();
    let (sky, s) = (0.1f32, [3.0f32, 2.0, 1.0]);
    let mut rest = ShRgb::ZERO;
    rest.coeffs[0] = [sky * (4.0 * std::f32::consts::PI).sqrt(); 3];
    let lobe = sh::Lobe {
        direction: sun,
        strength: s,
    };
    let pi = std::f32::consts::PI;
    for anchor in [None, Some(s.map(|v| pi * sky + v * 0.5))] {
        for domain in [FitDomain::Hemisphere, FitDomain::Sphere] {
            let r = fitter.fit_with_lobe(&rest, lobe, n, sun, domain, anchor);
            for c in 0..3 {
                assert!(
                    (r.value.ambient[c] - pi * sky).abs() < 1e-5,
                    "{domain:?} {r:?}"
                );
                assert!(
                    (r.value.directional[c] - s[c]).abs() < 1e-5,
                    "{domain:?} {r:?}"
                );
            }
            assert_eq!(r.value.direction, sun);
        }
    }
}

/// With the pair's direction away from the lobe's (the blend at a penumbra), the fit with a
/// lobe is the least-squares optimum of the target rest + exact lobe: it matches a brute-force
/// least squares on the hemisphere grid, and anchored it holds the value at the normal.
#[test]
fn lobe_fit_off_its_direction_is_the_least_squares_optimum() {
    let fitter = Fitter::new();
    let mut rng = Rng::new(22);
    for _ in 0..20 {
        let rest = rng.radiance();
        let n = rng.dir();
        let l = (n + rng.dir()).normalize_or(n);
        let dir = (n + 0.7 * rng.dir()).normalize_or(n);
        let lobe = sh::Lobe {
            direction: l,
            strength: rng.rgb(0.5, 4.0),
        };
        let free = fitter.fit_with_lobe(&rest, lobe, n, dir, FitDomain::Hemisphere, None);
        let grid = sh::metrics::hemisphere_grid(n, 256);
        for c in 0..3 {
            let (mut s0, mut s1, mut s2, mut r0, mut r1) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for &m in &grid {
                let h = m.dot(dir).max(0.0) as f64;
                let e = rest.eval_irradiance(m)[c] as f64
                    + lobe.strength[c] as f64 * m.dot(l).max(0.0) as f64;
                s0 += 1.0;
                s1 += h;
                s2 += h * h;
                r0 += e;
                r1 += e * h;
            }
            let det = s0 * s2 - s1 * s1;
            let (a, b) = ((s2 * r0 - s1 * r1) / det, (s0 * r1 - s1 * r0) / det);
            if a < 0.0 || b < 0.0 || free.bounds[c] != Bound::Free {
                continue;
            }
            let tol = 2e-3 * (a.abs() + b.abs()).max(1e-2);
            assert!(
                (free.value.ambient[c] as f64 - a).abs() < tol,
                "{free:?} vs {a} {b}"
            );
            assert!(
                (free.value.directional[c] as f64 - b).abs() < tol,
                "{free:?} vs {a} {b}"
            );
        }
        let e_n = [0, 1, 2]
            .map(|c| rest.eval_irradiance(n)[c].max(0.0) + lobe.strength[c] * n.dot(l).max(0.0));
        let held = fitter.fit_with_lobe(&rest, lobe, n, dir, FitDomain::Hemisphere, Some(e_n));
        let cos = n.dot(dir).max(0.0);
        for c in 0..3 {
            let v = held.value.ambient[c] + held.value.directional[c] * cos;
            assert!((v - e_n[c]).abs() <= 1e-5 * e_n[c].max(1e-3), "{held:?}");
        }
    }
}
