//! The lune H(N) ∩ H(L) where the hemisphere fit integrates (module docs, "Hemisphere").

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use glam::DVec3;

/// The frame of the lune H(N) ∩ H(L) (module docs, "Hemisphere"): the angle g from N to L
/// (its cosine and sine), V the unit direction of L's part perpendicular to N (any, when L is
/// along N), the pole A = N x V, and the lune's width pi - g in phi.
pub(super) struct Lune {
    pub cos_g: f64,
    pub sin_g: f64,
    pub g: f64,
    pub v: DVec3,
    pub a: DVec3,
    pub width: f64,
}

impl Lune {
    pub(super) fn new(n: DVec3, l: DVec3) -> Self {
        let cos_g = n.dot(l).clamp(-1.0, 1.0);
        let perp = l - cos_g * n;
        let sin_g = perp.length();
        let v = if sin_g > 1e-12 {
            perp / sin_g
        } else {
            n.any_orthonormal_vector()
        };
        let g = sin_g.atan2(cos_g);
        Self {
            cos_g,
            sin_g,
            g,
            v,
            a: n.cross(v),
            width: PI - g,
        }
    }
}

/// integral over beta in [0, pi] of sin(beta)^2 max(p cos(beta) + q sin(beta), 0), exactly: the
/// inner integral of J along a meridian of the lune (n = cos(beta) A + sin(beta) u, n . l =
/// p cos(beta) + q sin(beta), and sin(beta)^2 = the area element times h's sin(beta)). The
/// positive part is where |beta - beta0| < pi/2 with beta0 = atan2(q, p) (mod 2 pi); on it the
/// antiderivatives are sin^3 / 3 (of sin^2 cos) and cos^3 / 3 - cos (of sin^3).
pub(super) fn clamped_sin2_integral(p: f64, q: f64) -> f64 {
    let beta0 = q.atan2(p);
    let f = |b: f64| {
        let (s, c) = b.sin_cos();
        p * s * s * s / 3.0 + q * (c * c * c / 3.0 - c)
    };
    let mut total = 0.0;
    for shift in [-TAU, 0.0, TAU] {
        let lo = (beta0 - FRAC_PI_2 + shift).max(0.0);
        let hi = (beta0 + FRAC_PI_2 + shift).min(PI);
        if hi > lo {
            total += f(hi) - f(lo);
        }
    }
    total.max(0.0)
}
