//! The irradiance error metric of the design brief, over the hemisphere of normals.
//!
//! # Definition
//!
//! ```text
//!   err = sqrt( sum_c integral_H(N) (I_c(n) - E_c(n))^2 dω / sum_c integral_H(N) E_c(n)^2 dω )
//! ```
//!
//! with E the SH irradiance and I any model of it, integrated by the midpoint rule on an
//! equal-area grid of `res` cells in t = n . N in [0, 1] by `2 res` cells in phi (dω = dt dphi,
//! so every cell has the same solid angle pi / res^2). It is independent of the fitter's lune
//! quadrature, and its error is O(res^-2) even across the kink of max(n . L, 0).
//!
//! # Why this representation?
//!
//! A relative RMS over the normals a surface can show is what a viewer sees when a normal map
//! tilts the shading normal; equal-area cells weight all those normals alike.

use crate::basis::unit_or_zero;
use crate::coeffs::ShRgb;
use glam::{DVec3, Vec3};

/// Unit normals at the centres of the equal-area hemisphere grid about `normal` (see the module
/// docs), each with solid angle pi / res^2; `res` is at least 1. An unusable normal gives +Y.
pub fn hemisphere_grid(normal: Vec3, res: usize) -> Vec<Vec3> {
    let res = res.max(1);
    let mut nn = unit_or_zero(normal);
    if nn == DVec3::ZERO {
        nn = DVec3::Y;
    }
    let (u, v) = nn.any_orthonormal_pair();
    let n_phi = 2 * res;
    let mut out = Vec::with_capacity(res * n_phi);
    for i in 0..res {
        let t = (i as f64 + 0.5) / res as f64;
        let s = (1.0 - t * t).max(0.0).sqrt();
        for j in 0..n_phi {
            let phi = (j as f64 + 0.5) * std::f64::consts::TAU / n_phi as f64;
            out.push((t * nn + s * (phi.cos() * u + phi.sin() * v)).as_vec3());
        }
    }
    out
}

/// Relative RMS error of `model` against the SH irradiance over the hemisphere about `normal`
/// (see the module docs); 0 when both are zero everywhere.
pub fn hemisphere_irradiance_error(
    sh: &ShRgb,
    normal: Vec3,
    res: usize,
    mut model: impl FnMut(Vec3) -> [f32; 3],
) -> f64 {
    let mut num = 0.0f64;
    let mut den = 0.0f64;
    for n in hemisphere_grid(normal, res) {
        let e = sh.eval_irradiance(n);
        let m = model(n);
        for c in 0..3 {
            let d = m[c] as f64 - e[c] as f64;
            num += d * d;
            den += e[c] as f64 * e[c] as f64;
        }
    }
    if den > 0.0 {
        (num / den).sqrt()
    } else if num > 0.0 {
        f64::INFINITY
    } else {
        0.0
    }
}
