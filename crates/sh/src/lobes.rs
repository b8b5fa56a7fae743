//! Zonal lobes: the delta, the clamped cosine and the spherical cap, in closed form.
//!
//! # Definition
//!
//! A zonal function g(d . a) about the +z pole has only m = 0 coefficients
//! z_l = 2 pi integral_{-1}^{1} g(t) Y_l0(t) dt, with Y_l0(t) = sqrt((2l + 1) / (4 pi)) P_l(t);
//! [`crate::basis::rotate_zonal`] turns them into the 9 coefficients about any axis.
//!
//! ```text
//!   delta (unit value at a):      f_lm = Y_lm(a)
//!
//!   clamped cosine max(t, 0):     z_0 = sqrt(pi) / 2      = pi / sqrt(4 pi)       ≈ 0.886227
//!                                 z_1 = sqrt(pi / 3)      = (2 pi / 3) sqrt(3 / (4 pi)) ≈ 1.023327
//!                                 z_2 = sqrt(5 pi) / 8    = (pi / 4) sqrt(5 / (4 pi))   ≈ 0.495416
//!
//!   cap indicator [t >= c],       z_0 = sqrt(pi) (1 - c)
//!   c = cos(half-angle):          z_1 = sqrt(3 pi) / 2 (1 - c^2)
//!                                 z_2 = sqrt(5 pi) / 2 c (1 - c^2)
//! ```
//!
//! Derivation of the clamped cosine: z_l = 2 pi sqrt((2l+1)/(4 pi)) integral_0^1 t P_l(t) dt with
//! integral_0^1 t dt = 1/2, integral_0^1 t^2 dt = 1/3, integral_0^1 t (3t^2 - 1)/2 dt = 1/8.
//! The cap: integral_c^1 P_0 = 1 - c, integral_c^1 P_1 = (1 - c^2)/2,
//! integral_c^1 P_2 = (c - c^3)/2. The hemisphere is the cap with c = 0: its L2 part vanishes.
//! Integrating the cap's reconstruction over the sphere gives z_0 sqrt(4 pi) = 2 pi (1 - c), the
//! cap's solid angle, exactly (only L0 has a nonzero integral).
//!
//! # Why this representation?
//!
//! The delta is what a radiance sample or a sun contributes; the clamped cosine is the kernel of
//! irradiance and the directional term of the ambient + directional model; caps model a sun's disc
//! and a visible sky ("hemisphere minus an occluder's cap"). Closed forms are exact and cost a few
//! flops, so tests compare against them rather than against numerical integration.
//!
//! # References
//!
//! - R. Ramamoorthi, P. Hanrahan, "An Efficient Representation for Irradiance Environment Maps",
//!   SIGGRAPH 2001 (the clamped-cosine coefficients).
//! - P.-P. Sloan, "Stupid Spherical Harmonics (SH) Tricks", GDC 2008 (zonal rotation, cap lobes).

use std::f64::consts::PI;

/// Pole coefficients [z_0, z_1, z_2] of the clamped cosine max(cos theta, 0).
pub fn clamped_cosine_zonal() -> [f64; 3] {
    [PI.sqrt() / 2.0, (PI / 3.0).sqrt(), (5.0 * PI).sqrt() / 8.0]
}

/// Pole coefficients [z_0, z_1, z_2] of the indicator of the cap {theta <= half-angle}, given
/// `c = cos(half-angle)` in [-1, 1].
pub fn cap_zonal(c: f64) -> [f64; 3] {
    let s2 = 1.0 - c * c;
    [
        PI.sqrt() * (1.0 - c),
        (3.0 * PI).sqrt() / 2.0 * s2,
        (5.0 * PI).sqrt() / 2.0 * c * s2,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::basis::K1;
    use crate::quadrature::GaussLegendre;

    /// z_l = 2 pi integral g(t) Y_l0(t) dt by Gauss–Legendre on each smooth piece must match the
    /// closed forms (exact: the integrands are polynomials of degree <= 3 on each piece).
    #[test]
    fn closed_forms_match_direct_integration() {
        let gl = GaussLegendre::new(4).unwrap();
        let y = |l: usize, t: f64| {
            let p = [1.0, t, 0.5 * (3.0 * t * t - 1.0)][l];
            ((2 * l + 1) as f64 / (4.0 * PI)).sqrt() * p
        };
        let cc = clamped_cosine_zonal();
        for l in 0..3 {
            let z = 2.0 * PI * gl.integrate(0.0, 1.0, |t| t * y(l, t));
            assert!((z - cc[l]).abs() < 1e-14, "clamped cosine z_{l}");
        }
        for c in [-1.0, -0.4, 0.0, 0.3, 0.9, 1.0] {
            let cap = cap_zonal(c);
            for l in 0..3 {
                let z = 2.0 * PI * gl.integrate(c, 1.0, |t| y(l, t));
                assert!((z - cap[l]).abs() < 1e-14, "cap c={c} z_{l}");
            }
        }
    }

    /// The stated numbers: z_0 = pi / sqrt(4 pi) = 0.886227, z_1 = 1.023327 = (2 pi / 3) K1,
    /// z_2 = 0.495416.
    #[test]
    fn clamped_cosine_numbers() {
        let z = clamped_cosine_zonal();
        assert!((z[0] - PI / (4.0 * PI).sqrt()).abs() < 1e-15);
        assert!((z[0] - 0.886_227).abs() < 1e-6);
        assert!((z[1] - 2.0 * PI / 3.0 * K1).abs() < 1e-15);
        assert!((z[1] - 1.023_327).abs() < 1e-6);
        assert!((z[2] - 0.495_416).abs() < 1e-6);
    }
}
