//! Closed-form ambient occlusion of a sphere: the sphere's form factor, horizon clipping included.
//!
//! # Definition
//!
//! A point `p` with unit normal `n` sees a sphere (centre `c`, radius `r`) at distance `d = |c - p|`
//! as a cap of half-angle `sigma` with `sin sigma = r / d`, centred on `w = (c - p) / d`, at angle
//! `omega` from the normal (`cos omega = n . w`). The ambient occlusion is the cosine-weighted
//! fraction of the hemisphere that the sphere covers, i.e. the point-to-sphere form factor
//!
//! ```text
//! F = (1 / pi) * integral over the cap, above the horizon, of (n . v) dv
//! ```
//!
//! # Formula
//!
//! ```text
//! s = sin sigma,  x = cot sigma = sqrt(1/s^2 - 1),  y = -x cos omega / sin omega
//!
//! cos omega >= s          (cap wholly above the horizon):  F = s^2 cos omega
//! cos omega <= -s         (cap wholly below the horizon):  F = 0
//! otherwise (clipped):    F = [ (cos omega acos y - x sin omega sqrt(1 - y^2)) s^2
//!                               + atan(sin omega sqrt(1 - y^2) / x) ] / pi
//! d < r (p inside):       F = 1
//! d = r (p on the sphere): F = (1 + cos omega) / 2   (the clipped formula's limit as s -> 1:
//!                                                     a hemisphere of directions is blocked)
//! ```
//!
//! Derivation. By the Nusselt analog, `pi F` is the area of the orthographic projection, onto the
//! plane of the horizon, of the visible part of the cap. The cap's boundary circle (radius `s`,
//! centre at `cos sigma * w`) projects to an ellipse centred `cos sigma sin omega` from the origin
//! with semi-axes `s` (across the tilt) and `s cos omega` (along it). Unclipped, the projection is
//! that ellipse: `pi F = pi s^2 cos omega`, the textbook `cos(alpha) sin^2(theta_s)`. When the
//! horizon cuts the cap, the boundary crosses the horizon at the azimuths `+-acos(y)` from the
//! tilt direction (the law of cosines in the triangle normal, `w`, crossing point gives
//! `cos = -cot sigma cot omega = y`), and the ellipse becomes internally tangent to the unit circle
//! there. The visible region is bounded by the ellipse arc between those points and the unit-circle
//! arc between them; the ellipse sector gives the `s^2 (cos omega acos y - x sin omega sqrt(1-y^2))`
//! term and the circle segment the `atan` term. At `cos omega = s` (tangent to the horizon from
//! above) `y = -1`, the clipped expression equals `s^2 cos omega`; at `cos omega = -s` `y = 1` and it
//! is 0: the branches join continuously, and the tests check this and the whole formula against
//! Monte Carlo.
//!
//! # Why this representation?
//!
//! The runtime multiplies the ambient term by `1 - F` per sphere (the talk, "Occluders"), so `F`
//! must be cheap and exact: this is one `acos`, one `atan` and a few square roots, with no table.
//! Computed in `f64` because the clipped branch subtracts nearly equal terms near the tangent cases.
//!
//! # References
//!
//! - S. Lagarde, C. de Rousiers, "Moving Frostbite to Physically Based Rendering", SIGGRAPH 2014
//!   course notes, section 4.7.2 (sphere area light form factor with horizon handling,
//!   `illuminanceSphereOrDisk`).
//! - J. Snyder, "Area light sources for real-time graphics", Microsoft Research MSR-TR-96-11 (1996).
//! - M. Iwanicki, "Lighting Technology of The Last of Us", SIGGRAPH 2013 (the occluder slides).

use crate::occluder::Sphere;
use glam::{DVec3, Vec3};
use std::f64::consts::PI;

/// Form factor of a cap of angular radius `sigma` (given as `sin_sigma = r / d`) whose centre is at
/// angle `omega` (given as `cos_omega`) from the normal: the cosine-weighted fraction of the
/// hemisphere it covers, in `[0, 1]`. Inputs are clamped (`sin_sigma` to `[0, 1]`, `cos_omega` to
/// `[-1, 1]`); `sin_sigma = 1` is the point-on-sphere limit `(1 + cos omega) / 2`.
pub fn sphere_form_factor(cos_omega: f64, sin_sigma: f64) -> f64 {
    if cos_omega.is_nan() || sin_sigma.is_nan() {
        return 0.0;
    }
    let c = cos_omega.clamp(-1.0, 1.0);
    let s = sin_sigma.clamp(0.0, 1.0);
    let s2 = s * s;
    if s >= 1.0 {
        return 0.5 * (1.0 + c);
    }
    if c >= s {
        return s2 * c;
    }
    if c <= -s {
        return 0.0;
    }
    // Here |c| < s < 1, so sin omega > 0 and x > 0.
    let sin_w = ((1.0 - c) * (1.0 + c)).sqrt();
    let x = (1.0 / s2 - 1.0).sqrt();
    let y = (-x * c / sin_w).clamp(-1.0, 1.0);
    let q = sin_w * ((1.0 - y) * (1.0 + y)).max(0.0).sqrt();
    let e = (c * y.acos() - x * q) * s2 + q.atan2(x);
    (e / PI).clamp(0.0, 1.0)
}

/// Ambient occlusion of `sphere` at point `p` with normal `n` (normalized here; a zero normal
/// gives 0): [`sphere_form_factor`] of the sphere's cap, 1 when `p` is strictly inside.
pub fn sphere_ambient_occlusion(p: Vec3, n: Vec3, sphere: &Sphere) -> f32 {
    sphere_ambient_occlusion_f64(
        p.as_dvec3(),
        n.as_dvec3(),
        sphere.center.as_dvec3(),
        f64::from(sphere.radius),
    ) as f32
}

pub(crate) fn sphere_ambient_occlusion_f64(p: DVec3, n: DVec3, c: DVec3, r: f64) -> f64 {
    let n = n.normalize_or_zero();
    if n == DVec3::ZERO {
        return 0.0;
    }
    let to_c = c - p;
    let d = to_c.length();
    if d < r {
        return 1.0;
    }
    if d == 0.0 {
        return 0.0; // r == 0 and p == c: an empty sphere
    }
    sphere_form_factor(n.dot(to_c) / d, r / d)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::{Frame, jittered, sample_uniform_cone};
    use rand::SeedableRng;
    use rand::rngs::Xoshiro256PlusPlus;

    /// Monte Carlo estimate of `F`: stratified uniform samples over the sphere's cap (pdf
    /// 1/Omega), integrand max(n . v, 0) / pi. Independent of the closed form's derivation.
    fn mc_form_factor(omega: f64, sigma: f64, k: u32, seed: u64) -> f64 {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let w = DVec3::new(omega.sin(), 0.0, omega.cos());
        let frame = Frame::from_normal(w);
        let mut sum = 0.0f64;
        for i in 0..k {
            for j in 0..k {
                let v = frame.to_world(sample_uniform_cone(
                    jittered(i, j, k, &mut rng),
                    sigma.cos(),
                ));
                sum += v.z.max(0.0);
            }
        }
        let omega_cap = crate::cap::cap_solid_angle(sigma);
        sum / f64::from(k * k) * omega_cap / PI
    }

    /// Closed form within 0.5% relative of Monte Carlo (or 2e-6 absolute where F < 4e-4, since
    /// then 0.5% is below the estimator's noise) over distances d/r in [1.01, 20] and angles omega
    /// in [0, 180] degrees: unclipped, clipped and wholly-below-horizon spheres.
    #[test]
    fn matches_monte_carlo() {
        let mut seed = 7;
        for d_over_r in [1.01, 1.2, 1.5, 2.0, 3.0, 6.0, 20.0] {
            let sigma = (1.0f64 / d_over_r).asin();
            for deg in (0..=180).step_by(10) {
                let omega = f64::from(deg).to_radians();
                let exact = sphere_form_factor(omega.cos(), sigma.sin());
                let mc = mc_form_factor(omega, sigma, 160, seed);
                seed += 1;
                let err = (exact - mc).abs();
                let ok = if exact >= 4e-4 {
                    err <= 0.005 * exact
                } else {
                    err <= 2e-6
                };
                assert!(ok, "d/r={d_over_r} omega={deg}: exact {exact} mc {mc}");
            }
        }
    }

    proptest::proptest! {
        /// Mirror identity: the cap at omega and its mirror image through the horizon plane (at
        /// pi - omega) split the cap's signed cosine integral, pi s^2 cos omega, into its positive
        /// and negative parts, so F(omega) - F(pi - omega) = s^2 cos omega exactly; this pins the
        /// clipped branch on both sides of the horizon. Also F is in [0, 1], at least the unclipped
        /// s^2 cos omega (clipping only drops negative contributions) and non-increasing in omega.
        #[test]
        fn mirror_identity_and_bounds(omega in 0.0..PI, s in 0.0..0.999f64, dw in 0.0..0.3f64) {
            let (c, f) = (omega.cos(), sphere_form_factor(omega.cos(), s));
            let mirrored = sphere_form_factor((PI - omega).cos(), s);
            proptest::prop_assert!((f - mirrored - s * s * c).abs() < 1e-12, "omega {} s {}: {} {}", omega, s, f, mirrored);
            proptest::prop_assert!((0.0..=1.0).contains(&f));
            proptest::prop_assert!(f >= s * s * c - 1e-15);
            let further = sphere_form_factor((omega + dw).min(PI).cos(), s);
            proptest::prop_assert!(further <= f + 1e-12);
        }
    }

    /// Exact values: unclipped F = cos(omega) sin^2(sigma); fully below horizon 0; at the two
    /// horizon-tangent configurations the clipped branch meets the others; on the sphere the value
    /// is (1 + cos omega)/2 and the clipped formula tends to it.
    #[test]
    fn analytic_cases() {
        assert_eq!(sphere_form_factor(1.0, 0.5), 0.25);
        assert_eq!(sphere_form_factor(-0.9, 0.4), 0.0);
        for s in [0.1f64, 0.5, 0.9] {
            let eps = 1e-9;
            let above = sphere_form_factor(s + eps, s);
            let just_clipped = sphere_form_factor(s - eps, s);
            assert!(
                (above - just_clipped).abs() < 1e-7,
                "s={s}: {above} vs {just_clipped}"
            );
            assert!(sphere_form_factor(-s + eps, s) < 1e-7);
        }
        for c in [-0.5f64, 0.0, 0.7] {
            let limit = sphere_form_factor(c, 1.0 - 1e-12);
            assert!((limit - 0.5 * (1.0 + c)).abs() < 1e-5, "c={c}: {limit}");
        }
        let p = Vec3::ZERO;
        let inside = Sphere {
            center: Vec3::new(0.1, 0.0, 0.0),
            radius: 1.0,
        };
        assert_eq!(sphere_ambient_occlusion(p, Vec3::Z, &inside), 1.0);
        let overhead = Sphere {
            center: Vec3::new(0.0, 0.0, 2.0),
            radius: 1.0,
        };
        assert!((sphere_ambient_occlusion(p, Vec3::Z, &overhead) - 0.25).abs() < 1e-7);
    }
}
