//! One channel's least squares: `a + b c` against the channel's irradiance over the domain,
//! from the fit's moments, with `a, b >= 0` (the bounds of the module docs), anchored or not.

use super::{Bound, FitFlags, Moments};
use crate::basis::COEFFS;
use crate::coeffs::dot9;

/// One channel's solution: `a` (ambient) and `b` (directional), the bound that was active,
/// whether the moments could not support a directional term, and the objective.
pub(super) struct ChannelFit {
    pub a: f64,
    pub b: f64,
    pub bound: Bound,
    pub unsupported: bool,
    /// F(a, b) - integral_D E^2 = a^2 m0 + 2ab m1 + b^2 m2 - 2 (a r0 + b r1).
    pub objective: f64,
}

/// r0 and r1 of irradiance coefficients `e` (see the module docs).
pub(super) fn target_moments(m: &Moments, e: &[f64; COEFFS]) -> (f64, f64) {
    (dot9(e, &m.b0), dot9(e, &m.b1))
}

pub(super) fn solve_channel(m: &Moments, (r0, r1): (f64, f64)) -> ChannelFit {
    let f =
        |a: f64, b: f64| a * a * m.m0 + 2.0 * a * b * m.m1 + b * b * m.m2 - 2.0 * (a * r0 + b * r1);
    let det = m.m0 * m.m2 - m.m1 * m.m1;
    let unsupported = !(m.m2 > 1e-12 * m.m0 && det > 1e-12 * m.m0 * m.m2);
    let amb_only = (r0 / m.m0).max(0.0);
    if unsupported {
        let bound = if amb_only > 0.0 {
            Bound::Free
        } else {
            Bound::BothZero
        };
        return ChannelFit {
            a: amb_only,
            b: 0.0,
            bound,
            unsupported,
            objective: f(amb_only, 0.0),
        };
    }
    let a = (m.m2 * r0 - m.m1 * r1) / det;
    let b = (m.m0 * r1 - m.m1 * r0) / det;
    if a >= 0.0 && b >= 0.0 {
        return ChannelFit {
            a,
            b,
            bound: Bound::Free,
            unsupported,
            objective: f(a, b),
        };
    }
    let dir_only = (r1 / m.m2).max(0.0);
    let fa = f(amb_only, 0.0);
    let fb = f(0.0, dir_only);
    let (a, b, objective) = if fa <= fb {
        (amb_only, 0.0, fa)
    } else {
        (0.0, dir_only, fb)
    };
    let bound = match (a > 0.0, b > 0.0) {
        (true, _) => Bound::DirectionalZero,
        (false, true) => Bound::AmbientZero,
        (false, false) => Bound::BothZero,
    };
    ChannelFit {
        a,
        b,
        bound,
        unsupported,
        objective,
    }
}

/// One channel of the anchored fit: a + b c = e exactly, b in [0, e / c] (see the module docs).
pub(super) fn solve_anchored(m: &Moments, (r0, r1): (f64, f64), c: f64, e: f64) -> ChannelFit {
    let f =
        |a: f64, b: f64| a * a * m.m0 + 2.0 * a * b * m.m1 + b * b * m.m2 - 2.0 * (a * r0 + b * r1);
    let d = m.m2 - 2.0 * c * m.m1 + c * c * m.m0;
    let unsupported = m.m2 <= 1e-12 * m.m0;
    let hi = if c > 0.0 { e / c } else { f64::INFINITY };
    let b = if d > 1e-12 * m.m0 {
        ((r1 - c * r0 - e * (m.m1 - c * m.m0)) / d).clamp(0.0, hi)
    } else {
        0.0
    };
    // At the upper end a is exactly 0 (not a rounding residue of e - (e / c) c).
    let a = if b >= hi { 0.0 } else { (e - b * c).max(0.0) };
    let bound = match (a > 0.0, b > 0.0) {
        (true, true) => Bound::Free,
        (true, false) => Bound::DirectionalZero,
        (false, true) => Bound::AmbientZero,
        (false, false) => Bound::BothZero,
    };
    // An all-zero anchor is not a bound that was hit: the pair is simply zero.
    let bound = if e == 0.0 { Bound::Free } else { bound };
    ChannelFit {
        a,
        b,
        bound,
        unsupported,
        objective: f(a, b),
    }
}

pub(super) fn to_output(v: f64, flags: &mut FitFlags) -> f32 {
    if !v.is_finite() {
        *flags |= FitFlags::OUTPUT_CLAMPED;
        return if v == f64::INFINITY { f32::MAX } else { 0.0 };
    }
    if v > f32::MAX as f64 {
        *flags |= FitFlags::OUTPUT_CLAMPED;
        return f32::MAX;
    }
    (v as f32).max(0.0)
}
