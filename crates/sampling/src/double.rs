//! Direction sampling in `f64`, for the Monte Carlo table and the brute-force references of
//! `occlusion` (re-exported as `occlusion::sampling`).
//!
//! Sampling routines come in threes: `sample_*` maps a point `u` of the unit square to a direction,
//! `*_pdf` is the density of that direction with respect to solid angle, and `invert_*` maps the
//! direction back to `u`. Directions are in a local frame whose +z axis is the cone axis or the
//! surface normal; [`Frame`] takes them to world space.
//!
//! ```text
//! uniform cone (half-angle psi, cos_max = cos psi):
//!     cos t = 1 - u0 (1 - cos_max),  p = 2 pi u1,   pdf = 1 / (2 pi (1 - cos_max))
//! cosine-weighted hemisphere:
//!     cos t = sqrt(1 - u0),          p = 2 pi u1,   pdf = cos t / pi
//! uniform sphere (the cone with psi = pi):
//!     cos t = 1 - 2 u0,              p = 2 pi u1,   pdf = 1 / (4 pi)
//! ```
//!
//! Both maps are area-preserving up to the constant pdf (uniform cone) or the cosine (hemisphere),
//! so stratifying `u` on a `k x k` jittered grid stratifies the directions: [`jittered`].
//!
//! # References
//!
//! - M. Pharr, W. Jakob, G. Humphreys, "Physically Based Rendering", 4th ed., sections 2.3 and A.5.
//! - T. Duff et al., "Building an Orthonormal Basis, Revisited", JCGT 6(1), 2017 (glam's
//!   `any_orthonormal_pair`).

use glam::DVec3;
use rand::Rng;
use std::f64::consts::PI;

/// A uniform double in `[0, 1)` from the top 53 bits of a `u64` (portable across platforms and
/// rand versions, unlike a distribution's internal choice).
pub fn unit_f64<R: Rng + ?Sized>(rng: &mut R) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// A jittered point in stratum `(i, j)` of a `k x k` grid over the unit square.
pub fn jittered<R: Rng + ?Sized>(i: u32, j: u32, k: u32, rng: &mut R) -> [f64; 2] {
    let inv = 1.0 / f64::from(k);
    let u0 = (f64::from(i) + unit_f64(rng)) * inv;
    let u1 = (f64::from(j) + unit_f64(rng)) * inv;
    [u0, u1]
}

/// Uniform direction within the cone of `cos_max` about +z.
pub fn sample_uniform_cone(u: [f64; 2], cos_max: f64) -> DVec3 {
    let cos_max = cos_max.clamp(-1.0, 1.0);
    let cos_t = 1.0 - u[0] * (1.0 - cos_max);
    let sin_t = ((1.0 - cos_t) * (1.0 + cos_t)).max(0.0).sqrt();
    let (sp, cp) = (2.0 * PI * u[1]).sin_cos();
    DVec3::new(sin_t * cp, sin_t * sp, cos_t)
}

/// Density (per steradian) of [`sample_uniform_cone`]: `1 / (2 pi (1 - cos_max))`; 0 for an empty
/// cone.
pub fn uniform_cone_pdf(cos_max: f64) -> f64 {
    let omega = 2.0 * PI * (1.0 - cos_max.clamp(-1.0, 1.0));
    if omega > 0.0 { 1.0 / omega } else { 0.0 }
}

/// Inverse of [`sample_uniform_cone`]: the `u` that maps to the unit direction `w` (inside the cone).
pub fn invert_uniform_cone_sample(w: DVec3, cos_max: f64) -> [f64; 2] {
    let denom = 1.0 - cos_max.clamp(-1.0, 1.0);
    let u0 = if denom > 0.0 {
        ((1.0 - w.z) / denom).clamp(0.0, 1.0)
    } else {
        0.0
    };
    [u0, azimuth_fraction(w)]
}

/// Uniform direction on the whole sphere (Archimedes' map: `z = 1 - 2 u0` is uniform in `[-1, 1]`).
pub fn sample_uniform_sphere(u: [f64; 2]) -> DVec3 {
    sample_uniform_cone(u, -1.0)
}

/// Density (per steradian) of [`sample_uniform_sphere`]: `1 / (4 pi)`.
pub fn uniform_sphere_pdf() -> f64 {
    uniform_cone_pdf(-1.0)
}

/// Inverse of [`sample_uniform_sphere`]: the `u` that maps to the unit direction `w`.
pub fn invert_uniform_sphere_sample(w: DVec3) -> [f64; 2] {
    invert_uniform_cone_sample(w, -1.0)
}

/// Cosine-weighted direction on the hemisphere about +z.
pub fn sample_cosine_hemisphere(u: [f64; 2]) -> DVec3 {
    let cos_t = (1.0 - u[0]).max(0.0).sqrt();
    let sin_t = u[0].clamp(0.0, 1.0).sqrt();
    let (sp, cp) = (2.0 * PI * u[1]).sin_cos();
    DVec3::new(sin_t * cp, sin_t * sp, cos_t)
}

/// Density (per steradian) of [`sample_cosine_hemisphere`]: `cos t / pi`, 0 below the horizon.
pub fn cosine_hemisphere_pdf(cos_t: f64) -> f64 {
    cos_t.max(0.0) / PI
}

/// Inverse of [`sample_cosine_hemisphere`] for a unit direction `w` with `w.z >= 0`.
pub fn invert_cosine_hemisphere_sample(w: DVec3) -> [f64; 2] {
    let z = w.z.clamp(0.0, 1.0);
    [1.0 - z * z, azimuth_fraction(w)]
}

fn azimuth_fraction(w: DVec3) -> f64 {
    let f = w.y.atan2(w.x) / (2.0 * PI);
    if f < 0.0 { f + 1.0 } else { f }
}

/// An orthonormal frame whose `z` is a given unit vector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    /// First tangent.
    pub x: DVec3,
    /// Second tangent.
    pub y: DVec3,
    /// The axis (normal or cone axis).
    pub z: DVec3,
}

impl Frame {
    /// Frame about the unit vector `z` (Duff et al. 2017).
    pub fn from_normal(z: DVec3) -> Self {
        let (x, y) = z.any_orthonormal_pair();
        Self { x, y, z }
    }

    /// Local coordinates to world.
    pub fn to_world(&self, v: DVec3) -> DVec3 {
        self.x * v.x + self.y * v.y + self.z * v.z
    }

    /// World coordinates to local.
    pub fn to_local(&self, v: DVec3) -> DVec3 {
        DVec3::new(v.dot(self.x), v.dot(self.y), v.dot(self.z))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// sample -> invert returns the same `u` (away from the seam u1 = 0 = 1), the direction is
        /// unit length and inside the cone.
        #[test]
        fn uniform_cone_round_trip(u0 in 0.0..1.0f64, u1 in 0.001..0.999f64, psi in 0.01..3.1f64) {
            let cos_max = psi.cos();
            let w = sample_uniform_cone([u0, u1], cos_max);
            prop_assert!((w.length() - 1.0).abs() < 1e-12);
            prop_assert!(w.z >= cos_max - 1e-12);
            let back = invert_uniform_cone_sample(w, cos_max);
            prop_assert!((back[0] - u0).abs() < 1e-9, "{:?}", back);
            prop_assert!((back[1] - u1).abs() < 1e-9, "{:?}", back);
        }

        /// Same round trip for the uniform sphere; the direction is unit length.
        #[test]
        fn uniform_sphere_round_trip(u0 in 0.0..1.0f64, u1 in 0.001..0.999f64) {
            let w = sample_uniform_sphere([u0, u1]);
            prop_assert!((w.length() - 1.0).abs() < 1e-12);
            let back = invert_uniform_sphere_sample(w);
            prop_assert!((back[0] - u0).abs() < 1e-9, "{:?}", back);
            prop_assert!((back[1] - u1).abs() < 1e-9, "{:?}", back);
        }

        /// Same round trip for the cosine hemisphere.
        #[test]
        fn cosine_hemisphere_round_trip(u0 in 0.0..1.0f64, u1 in 0.001..0.999f64) {
            let w = sample_cosine_hemisphere([u0, u1]);
            prop_assert!((w.length() - 1.0).abs() < 1e-12);
            prop_assert!(w.z >= 0.0);
            let back = invert_cosine_hemisphere_sample(w);
            prop_assert!((back[0] - u0).abs() < 1e-9);
            prop_assert!((back[1] - u1).abs() < 1e-9);
        }

        /// The frame is orthonormal and to_local inverts to_world.
        #[test]
        fn frame_round_trip(x in -1.0..1.0f64, y in -1.0..1.0f64, z in -1.0..1.0f64) {
            let n = DVec3::new(x, y, z);
            prop_assume!(n.length() > 1e-3);
            let f = Frame::from_normal(n.normalize());
            let v = DVec3::new(0.3, -0.2, 0.9);
            prop_assert!((f.to_local(f.to_world(v)) - v).length() < 1e-12);
            prop_assert!(f.x.dot(f.y).abs() < 1e-12 && f.x.dot(f.z).abs() < 1e-12);
        }
    }

    /// The pdfs integrate to one: the uniform cone pdf times the cone's solid angle is 1, and the
    /// cosine pdf integrated over the hemisphere (2 pi * integral of cos t sin t / pi dt) is 1,
    /// here by the midpoint rule in cos t.
    #[test]
    fn pdfs_normalized() {
        for psi in [0.1f64, 1.0, 2.0] {
            let omega = 2.0 * PI * (1.0 - psi.cos());
            assert!((uniform_cone_pdf(psi.cos()) * omega - 1.0).abs() < 1e-12);
        }
        // The whole sphere has solid angle 4 pi.
        assert!((uniform_sphere_pdf() * 4.0 * PI - 1.0).abs() < 1e-12);
        let n = 10_000;
        let sum: f64 = (0..n)
            .map(|i| {
                let c = (f64::from(i) + 0.5) / f64::from(n);
                cosine_hemisphere_pdf(c) * 2.0 * PI / f64::from(n)
            })
            .sum();
        assert!((sum - 1.0).abs() < 1e-6, "{sum}");
    }
}
