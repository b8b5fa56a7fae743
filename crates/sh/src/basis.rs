//! The real L2 spherical-harmonic basis (bands L0, L1, L2; 9 functions).
//!
//! # Definition
//!
//! For a unit direction d = (x, y, z) in glTF world space (Y up; the basis is a fixed function of
//! the direction and does not care which axis is up), coefficient index k and band (l, m):
//!
//! ```text
//!   k  (l, m)   Y_k(d)
//!   0  (0, 0)   0.282095                     = 1 / (2 sqrt(pi))
//!   1  (1,-1)   0.488603 y                   = sqrt(3 / (4 pi)) y
//!   2  (1, 0)   0.488603 z
//!   3  (1, 1)   0.488603 x
//!   4  (2,-2)   1.092548 x y                 = sqrt(15 / (4 pi)) x y
//!   5  (2,-1)   1.092548 y z
//!   6  (2, 0)   0.315392 (3 z^2 - 1)         = sqrt(5 / (16 pi)) (3 z^2 - 1)
//!   7  (2, 1)   1.092548 x z
//!   8  (2, 2)   0.546274 (x^2 - y^2)         = sqrt(15 / (16 pi)) (x^2 - y^2)
//! ```
//!
//! The functions are orthonormal on the sphere: integral Y_i Y_j dω = delta_ij.
//!
//! A zonal function f(d) = g(d . a) about a unit axis a has coefficients
//!
//! ```text
//!   f_lm = sqrt(4 pi / (2l + 1)) z_l Y_lm(a),     z_l = 2 pi integral_{-1}^{1} g(t) Y_l0(t) dt,
//! ```
//!
//! where z_l are its coefficients when the axis is the +z pole (the addition theorem).
//!
//! # Why this representation?
//!
//! L2 SH is what the bake accumulates (27 floats per texel) and what the ambient + directional fit
//! reads: irradiance, a cosine convolution, is captured by bands L0..L2 to within a few percent
//! (Ramamoorthi and Hanrahan), and every quantity here is a quadratic polynomial in d, so products
//! with a clamped cosine integrate exactly or with fast-converging rules. The (l, m) order and signs
//! are the usual graphics convention (Sloan), so other tools read the `sh.exr` layer unchanged.
//!
//! # References
//!
//! - R. Ramamoorthi, P. Hanrahan, "An Efficient Representation for Irradiance Environment Maps",
//!   SIGGRAPH 2001.
//! - P.-P. Sloan, "Stupid Spherical Harmonics (SH) Tricks", GDC 2008.

use glam::{DVec3, Vec3};
use std::f64::consts::PI;

/// Number of coefficients per channel.
pub const COEFFS: usize = 9;

/// The band l of each coefficient index.
pub const BAND: [usize; COEFFS] = [0, 1, 1, 1, 2, 2, 2, 2, 2];

/// The (l, m) of each coefficient index.
pub const LM: [(i32, i32); COEFFS] = [
    (0, 0),
    (1, -1),
    (1, 0),
    (1, 1),
    (2, -2),
    (2, -1),
    (2, 0),
    (2, 1),
    (2, 2),
];

/// 1 / (2 sqrt(pi)): Y_00.
pub const K00: f64 = 0.282_094_791_773_878_14;
/// sqrt(3 / (4 pi)): the L1 constant.
pub const K1: f64 = 0.488_602_511_902_919_9;
/// sqrt(15 / (4 pi)): the xy, yz, xz constant.
pub const K2A: f64 = 1.092_548_430_592_079_2;
/// sqrt(5 / (16 pi)): the (3 z^2 - 1) constant.
pub const K20: f64 = 0.315_391_565_252_520_04;
/// sqrt(15 / (16 pi)): the (x^2 - y^2) constant.
pub const K22: f64 = 0.546_274_215_296_039_6;

/// The 9 basis values at a unit direction, in f64 (the direction is not normalized here).
#[inline]
pub fn basis_f64(d: DVec3) -> [f64; COEFFS] {
    let (x, y, z) = (d.x, d.y, d.z);
    [
        K00,
        K1 * y,
        K1 * z,
        K1 * x,
        K2A * x * y,
        K2A * y * z,
        K20 * (3.0 * z * z - 1.0),
        K2A * x * z,
        K22 * (x * x - y * y),
    ]
}

/// The 9 basis values at a direction, in f32 (computed in f64); `d` is normalized first, and a
/// zero or non-finite `d` gives the L0 value alone.
pub fn basis(d: Vec3) -> [f32; COEFFS] {
    basis_f64(unit_or_zero(d)).map(|v| v as f32)
}

/// `d` normalized in f64, or zero when it cannot be.
pub(crate) fn unit_or_zero(d: Vec3) -> DVec3 {
    let d = d.as_dvec3();
    let len = d.length();
    if len.is_finite() && len > 0.0 {
        d / len
    } else {
        DVec3::ZERO
    }
}

/// Coefficients of the zonal function with pole coefficients `z = [z_0, z_1, z_2]` rotated to the
/// unit `axis` (see the module docs): f_lm = sqrt(4 pi / (2l + 1)) z_l Y_lm(axis).
pub fn rotate_zonal(z: [f64; 3], axis: DVec3) -> [f64; COEFFS] {
    let y = basis_f64(axis);
    let scale = [
        (4.0 * PI).sqrt() * z[0],
        (4.0 * PI / 3.0).sqrt() * z[1],
        (4.0 * PI / 5.0).sqrt() * z[2],
    ];
    std::array::from_fn(|k| scale[BAND[k]] * y[k])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quadrature::SphereRule;

    /// The constants are the closed forms the docs state.
    #[test]
    fn constants_match_closed_forms() {
        assert!((K00 - 0.5 / PI.sqrt()).abs() < 1e-16);
        assert!((K1 - (3.0 / (4.0 * PI)).sqrt()).abs() < 1e-16);
        assert!((K2A - (15.0 / (4.0 * PI)).sqrt()).abs() < 1e-15);
        assert!((K20 - (5.0 / (16.0 * PI)).sqrt()).abs() < 1e-16);
        assert!((K22 - (15.0 / (16.0 * PI)).sqrt()).abs() < 1e-16);
    }

    /// Orthonormality: with the sphere product rule of order 3 (exact to degree 5, and basis
    /// products have degree 4) the Gram matrix integral Y_i Y_j dω is the 9x9 identity.
    #[test]
    fn basis_is_orthonormal_under_the_sphere_rule() {
        let rule = SphereRule::new(3).unwrap();
        for i in 0..COEFFS {
            for j in 0..COEFFS {
                let g = rule.integrate(|d| basis_f64(d)[i] * basis_f64(d)[j]);
                let expected = if i == j { 1.0 } else { 0.0 };
                assert!((g - expected).abs() < 1e-13, "Gram[{i}][{j}] = {g}");
            }
        }
    }

    /// The sign convention: Y_1,-1 ~ +y, Y_1,0 ~ +z, Y_1,1 ~ +x.
    #[test]
    fn l1_follows_y_z_x() {
        let by = basis(Vec3::Y);
        let bz = basis(Vec3::Z);
        let bx = basis(Vec3::X);
        assert!((by[1] as f64 - K1).abs() < 1e-7 && by[2] == 0.0 && by[3] == 0.0);
        assert!((bz[2] as f64 - K1).abs() < 1e-7 && bz[1] == 0.0 && bz[3] == 0.0);
        assert!((bx[3] as f64 - K1).abs() < 1e-7 && bx[1] == 0.0 && bx[2] == 0.0);
    }

    /// Rotating a zonal function: the pole coefficients of the delta at +z are z_l = Y_l0(+z), and
    /// rotated to any axis a they must equal Y_lm(a) (the addition theorem).
    #[test]
    fn rotate_zonal_of_delta_is_basis() {
        let z = [K00, K1, 2.0 * K20];
        let a = DVec3::new(0.3, -0.5, 0.81).normalize();
        let got = rotate_zonal(z, a);
        let expected = basis_f64(a);
        for k in 0..COEFFS {
            assert!((got[k] - expected[k]).abs() < 1e-14, "k={k}");
        }
    }
}
