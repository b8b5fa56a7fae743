//! Spherical caps: solid angle and the exact area of the intersection of two caps.
//!
//! # Definition
//!
//! A cap of half-angle `a` about the unit direction `c` is `{ w in S^2 : angle(w, c) <= a }`.
//! Its solid angle is
//!
//! ```text
//! Omega(a) = 2 pi (1 - cos a) = 4 pi sin^2(a / 2)
//! ```
//!
//! (the second form keeps precision for small `a`).
//!
//! # Intersection of two caps
//!
//! Caps of half-angles `a`, `b` whose centres are `d` apart (all in radians, `a, b in [0, pi]`,
//! `d in [0, pi]`). Five cases:
//!
//! ```text
//! a = 0 or b = 0 ........................ 0                     (an empty cap)
//! d >= a + b ............................ 0                     (disjoint)
//! d <= |a - b| .......................... Omega(min(a, b))      (one inside the other; d = 0 too)
//! d >= 2 pi - a - b ..................... Omega(a) + Omega(b) - 4 pi
//!                                                               (the complements are disjoint)
//! otherwise (two boundary crossings) .... 2 [ pi - beta - gamma_a cos a - gamma_b cos b ]
//!
//!   cos beta    = (cos d - cos a cos b) / (sin a sin b)
//!   cos gamma_a = (cos b - cos d cos a) / (sin d sin a)
//!   cos gamma_b = (cos a - cos d cos b) / (sin d sin b)
//! ```
//!
//! Derivation of the last case (Gauss-Bonnet). The lens is bounded by two circle arcs that meet at
//! two corners `P`, `P'`. In the spherical triangle (centre A, centre B, corner P) with sides `a`,
//! `b`, `d`, the law of cosines gives the angle `gamma_a` at A, `gamma_b` at B and `beta` at P as
//! above. The arc of circle A inside cap B spans `2 gamma_a` at A; its length is `2 gamma_a sin a`
//! and its geodesic curvature is `cot a`, so it contributes `2 gamma_a cos a` of turning; likewise
//! for B. The tangents of the two circles at P are perpendicular to PA and PB, so the exterior angle
//! at each corner is `beta`. Gauss-Bonnet on the unit sphere (area = 2 pi - total turning) gives
//! `2 pi - 2 beta - 2 gamma_a cos a - 2 gamma_b cos b`. It tends to `Omega(min(a, b))` as
//! `d -> |a - b|` and to 0 as `d -> a + b`, so the cases join continuously.
//!
//! # Why this representation?
//!
//! The cone-sphere table entry is exactly `cap_intersection(psi, theta, phi) / Omega(psi)`, so this
//! closed form is the ground truth the Monte Carlo table is tested against, and the runtime reference
//! can use it directly where a table is not wanted. Everything is in `f64`: near the tangent cases the
//! `acos` arguments approach +-1 and `f32` would lose most digits.
//!
//! # References
//!
//! - A. Tovchigrechko, I. A. Vakser, "How common is the funnel-like energy landscape in
//!   protein-protein interactions?", Protein Science 10 (2001), appendix: the cap-intersection area.
//! - O. Mazonka, "Solid angle of conical surfaces, polyhedral cones, and intersecting spherical
//!   caps", arXiv:1205.1396 (2012).

use std::f64::consts::PI;

/// Solid angle of a spherical cap of half-angle `a` radians: `2 pi (1 - cos a)`, written as
/// `4 pi sin^2(a/2)` for precision at small angles. `a` is clamped to `[0, pi]`.
pub fn cap_solid_angle(a: f64) -> f64 {
    let a = a.clamp(0.0, PI);
    let s = (0.5 * a).sin();
    4.0 * PI * s * s
}

/// Solid angle of the intersection of two spherical caps of half-angles `a` and `b` whose centres
/// are `d` radians apart (see the module docs for the formula and its cases).
///
/// Inputs are clamped to `[0, pi]`; a NaN input gives 0. The result lies in
/// `[0, min(Omega(a), Omega(b))]` and is symmetric in `a` and `b`.
pub fn cap_intersection(a: f64, b: f64, d: f64) -> f64 {
    if a.is_nan() || b.is_nan() || d.is_nan() {
        return 0.0;
    }
    let (a, b, d) = (a.clamp(0.0, PI), b.clamp(0.0, PI), d.clamp(0.0, PI));
    // Order the pair so the result is bit-for-bit symmetric in (a, b).
    let (a, b) = if a <= b { (a, b) } else { (b, a) };
    if a == 0.0 || d >= a + b {
        return 0.0;
    }
    if d <= b - a {
        return cap_solid_angle(a);
    }
    if d >= 2.0 * PI - a - b {
        return (cap_solid_angle(a) + cap_solid_angle(b) - 4.0 * PI).max(0.0);
    }
    let (sa, ca) = a.sin_cos();
    let (sb, cb) = b.sin_cos();
    let (sd, cd) = d.sin_cos();
    let acos = |x: f64| x.clamp(-1.0, 1.0).acos();
    let beta = acos((cd - ca * cb) / (sa * sb));
    let gamma_a = acos((cb - cd * ca) / (sd * sa));
    let gamma_b = acos((ca - cd * cb) / (sd * sb));
    let area = 2.0 * (PI - beta - gamma_a * ca - gamma_b * cb);
    area.clamp(0.0, cap_solid_angle(a))
}

/// Fraction of a cone of half-angle `psi` (solid angle `Omega(psi)`) covered by a cap of half-angle
/// `theta` whose centre is `phi` from the cone axis: `cap_intersection(psi, theta, phi) / Omega(psi)`,
/// the exact value the cone-sphere table approximates. Returns 0 for `psi <= 0`.
pub fn cone_cap_coverage(psi: f64, theta: f64, phi: f64) -> f64 {
    let cone = cap_solid_angle(psi);
    if cone <= 0.0 || cone.is_nan() {
        return 0.0;
    }
    (cap_intersection(psi, theta, phi) / cone).clamp(0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::{Frame, sample_uniform_cone};
    use glam::DVec3;
    use proptest::prelude::*;
    use rand::SeedableRng;
    use rand::rngs::Xoshiro256PlusPlus;

    /// Monte Carlo estimate of the intersection: stratified uniform samples over cap `a`, the fraction
    /// inside cap `b`, times `Omega(a)`. Returns (estimate, standard-error bound).
    fn mc_intersection(a: f64, b: f64, d: f64, k: u32, seed: u64) -> (f64, f64) {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let axis_b = DVec3::new(d.sin(), 0.0, d.cos());
        let frame = Frame::from_normal(DVec3::Z);
        let cos_b = b.cos();
        let mut inside = 0u64;
        for i in 0..k {
            for j in 0..k {
                let u = crate::sampling::jittered(i, j, k, &mut rng);
                let w = frame.to_world(sample_uniform_cone(u, a.cos()));
                if w.dot(axis_b) >= cos_b {
                    inside += 1;
                }
            }
        }
        let n = f64::from(k * k);
        let p = inside as f64 / n;
        let p_bound = (inside as f64 + 1.0) / (n + 2.0);
        let se = (p_bound * (1.0 - p_bound) / n).sqrt();
        (p * cap_solid_angle(a), se * cap_solid_angle(a))
    }

    /// The closed form agrees with Monte Carlo within 4 standard errors over a grid of partially
    /// overlapping configurations (including caps larger than a hemisphere).
    #[test]
    fn matches_monte_carlo() {
        let angles = [0.1f64, 0.4, 0.9, 1.5, 2.2];
        let mut seed = 1;
        for &a in &angles {
            for &b in &angles {
                for t in [0.15, 0.5, 0.85] {
                    // A separation strictly between containment and disjointness.
                    let lo = (a - b).abs();
                    let hi = (a + b).min(PI);
                    let d = lo + t * (hi - lo);
                    let exact = cap_intersection(a, b, d);
                    let (mc, se) = mc_intersection(a, b, d, 200, seed);
                    seed += 1;
                    assert!(
                        (exact - mc).abs() <= 4.0 * se + 1e-12,
                        "a={a} b={b} d={d}: exact {exact} mc {mc} se {se}"
                    );
                }
            }
        }
    }

    /// Limits: disjoint caps give exactly 0; a cap inside another (including coincident centres)
    /// gives exactly the smaller cap's solid angle; caps whose complements are disjoint give
    /// Omega(a) + Omega(b) - 4 pi; an empty cap gives 0.
    #[test]
    fn limits() {
        assert_eq!(cap_intersection(0.3, 0.4, 0.7), 0.0); // d = a + b: touching
        assert_eq!(cap_intersection(0.3, 0.4, 1.2), 0.0);
        assert_eq!(cap_intersection(0.3, 1.0, 0.0), cap_solid_angle(0.3)); // coincident centres
        assert_eq!(cap_intersection(0.3, 1.0, 0.5), cap_solid_angle(0.3)); // inside
        assert_eq!(cap_intersection(1.0, 1.0, 0.0), cap_solid_angle(1.0)); // identical caps
        assert_eq!(cap_intersection(0.0, 1.0, 0.0), 0.0);
        let (a, b, d) = (2.5, 2.0, 3.0); // d >= 2 pi - a - b
        let expected = cap_solid_angle(a) + cap_solid_angle(b) - 4.0 * PI;
        assert!((cap_intersection(a, b, d) - expected).abs() < 1e-12);
        // Two hemispheres at right angles meet in a quarter sphere: pi.
        assert!((cap_intersection(PI / 2.0, PI / 2.0, PI / 2.0) - PI).abs() < 1e-12);
        // Cap of pi is the whole sphere: intersecting it gives the other cap.
        assert!((cap_intersection(PI, 0.7, 1.3) - cap_solid_angle(0.7)).abs() < 1e-12);
        assert!((cap_solid_angle(PI) - 4.0 * PI).abs() < 1e-12);
    }

    /// The general branch joins the containment and disjoint branches continuously.
    #[test]
    fn continuous_at_branch_boundaries() {
        for (a, b) in [(0.2, 0.5), (1.0, 1.3), (0.05, 0.05), (1.5, 1.5)] {
            let eps = 1e-9;
            let inner = cap_intersection(a, b, (a - b).abs() + eps);
            assert!(
                (inner - cap_solid_angle(a.min(b))).abs() < 1e-6,
                "a={a} b={b} inner {inner}"
            );
            let outer = cap_intersection(a, b, a + b - eps);
            assert!(outer.abs() < 1e-6, "a={a} b={b} outer {outer}");
        }
    }

    proptest! {
        /// Symmetric in the two half-angles, bounded by the smaller cap, and never increasing as the
        /// centres move apart.
        #[test]
        fn symmetric_bounded_monotone(a in 0.0..PI, b in 0.0..PI, d in 0.0..PI, dd in 0.0..0.5f64) {
            let x = cap_intersection(a, b, d);
            prop_assert_eq!(x, cap_intersection(b, a, d));
            prop_assert!(x >= 0.0);
            prop_assert!(x <= cap_solid_angle(a.min(b)) + 1e-12);
            let further = cap_intersection(a, b, (d + dd).min(PI));
            prop_assert!(further <= x + 1e-9, "d={} -> {}, d+dd -> {}", d, x, further);
        }
    }
}
