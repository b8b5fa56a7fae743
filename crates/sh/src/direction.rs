//! The dominant light direction of a texel: the normalized luminance-weighted L1 vector.
//!
//! # Definition
//!
//! ```text
//!   l_k  = 0.2126 L_k,R + 0.7152 L_k,G + 0.0722 L_k,B          (luminance coefficients)
//!   v    = (l_(1,1), l_(1,-1), l_(1,0))  as (x, y, z)           (L1 vector: Y_1,1 ~ x, ...)
//!   L    = v / |v|         if |v| > L1_THRESHOLD |l_(0,0)| and |v| > 0,
//!   L    = the caller's normal (normalized; +Y if it cannot be)   otherwise.
//! ```
//!
//! The L1 band of radiance arriving from a direction d is proportional to Y_1m(d), i.e. to d, so v
//! points towards where the light comes from. For a single delta light |v| / l_00 = sqrt(3); a
//! uniform sky has v = 0. The threshold 1e-4 calls a texel non-directional when its L1 vector is
//! below 1/17000 of what a single light would give: the direction is then noise, and the normal
//! is the neutral choice (C_dir max(n . N, 0) then acts like more ambient light on flat surfaces).
//! Non-finite coefficients are treated as 0.
//!
//! # Why this representation?
//!
//! The L1 vector is linear in the SH, so it can be low-pass filtered across texels (weighted by
//! its length, the directional strength) before the fit, which keeps directions stable at shadow
//! boundaries (the talk's bonus slide). [`crate::Fitter::refine_direction`] then optionally moves
//! it to where the fit is best.
//!
//! # References
//!
//! - P.-P. Sloan, "Stupid Spherical Harmonics (SH) Tricks", GDC 2008 (optimal linear direction).
//! - M. Iwanicki, "Lighting Technology of The Last of Us", SIGGRAPH 2013.

use crate::basis::unit_or_zero;
use crate::coeffs::ShRgb;
use glam::{DVec3, Vec3};

/// |L1| at or below this fraction of |L0| (luminance) counts as no direction.
pub const L1_THRESHOLD: f64 = 1e-4;

/// The luminance-weighted L1 vector (x, y, z) of the radiance, non-finite coefficients as 0.
pub fn luminance_l1(sh: &ShRgb) -> Vec3 {
    let (sh, _) = sh.sanitized();
    let l = sh.luminance();
    l.l1_vector()
}

/// The dominant direction (see the module docs); always a finite unit vector.
pub fn dominant_direction(sh: &ShRgb, normal: Vec3) -> Vec3 {
    let (sh, _) = sh.sanitized();
    let lum = sh.luminance().to_f64();
    let v = DVec3::new(lum[3], lum[1], lum[2]);
    let len = v.length();
    if len.is_finite() && len > 0.0 && len > L1_THRESHOLD * lum[0].abs() {
        return (v / len).as_vec3();
    }
    let n = unit_or_zero(normal);
    if n == DVec3::ZERO {
        Vec3::Y
    } else {
        n.as_vec3()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A single delta light: the dominant direction is the light's direction (to f32 precision).
    #[test]
    fn single_light_direction_is_exact() {
        let d = Vec3::new(0.3, 0.8, -0.52).normalize();
        let sh = ShRgb::project_direction(d, [3.0, 2.0, 1.0]).unwrap();
        assert!(dominant_direction(&sh, Vec3::Y).distance(d) < 1e-6);
    }

    /// No L1 (all zero, or uniform sky): the normal comes back; an unusable normal gives +Y.
    #[test]
    fn no_l1_gives_normal() {
        assert_eq!(
            dominant_direction(&ShRgb::ZERO, Vec3::new(0.0, 0.0, 2.0)),
            Vec3::Z
        );
        let mut sky = ShRgb::ZERO;
        sky.coeffs[0] = [1.0; 3];
        sky.coeffs[2] = [1e-6, 1e-6, 1e-6];
        assert_eq!(dominant_direction(&sky, Vec3::X), Vec3::X);
        assert_eq!(dominant_direction(&ShRgb::ZERO, Vec3::NAN), Vec3::Y);
        let mut nan = ShRgb::ZERO;
        nan.coeffs[3] = [f32::NAN; 3];
        assert_eq!(dominant_direction(&nan, Vec3::X), Vec3::X);
    }
}
