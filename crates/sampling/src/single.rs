//! The integrator's sampling routines in `f32` (the `bake` crate's, re-exported as
//! `bake::sampling`).
//!
//! Each comes in three: `sample_*(u) -> x`, `*_pdf(x)`, `invert_*(x) -> u`; the tests check
//! `invert(sample(u)) = u` and that the pdf integrates to 1.
//!
//! ```text
//! uniform hemisphere:   cos(theta) = u1, phi = 2 pi u2            pdf = 1 / (2 pi)
//! cosine hemisphere:    sin(theta) = sqrt(u1), phi = 2 pi u2      pdf = cos(theta) / pi
//! uniform cone:         cos(theta) = 1 - u1 (1 - cos(theta_max))  pdf = 1 / (2 pi (1 - cos(theta_max)))
//! uniform triangle:     b1 = 1 - sqrt(u1), b2 = u2 sqrt(u1)       pdf = 1 / area
//! ```
//!
//! Directions are in a local frame with +Z along the axis; [`Frame`] maps them to world space.
//!
//! References: M. Pharr, W. Jakob, G. Humphreys, *Physically Based Rendering*, 4th ed., ch. 8 and
//! A.5; T. Duff et al., "Building an Orthonormal Basis, Revisited", JCGT 6(1), 2017.

use std::f32::consts::{PI, TAU};

use glam::{Vec2, Vec3};

/// The largest f32 below 1.
pub const ONE_MINUS_EPSILON: f32 = 1.0 - f32::EPSILON / 2.0;

/// An orthonormal frame about a unit axis (Duff et al. 2017): local +Z is the axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    /// Local +X.
    pub x: Vec3,
    /// Local +Y.
    pub y: Vec3,
    /// Local +Z, the axis.
    pub z: Vec3,
}

impl Frame {
    /// The frame about `n` (unit).
    pub fn new(n: Vec3) -> Self {
        let sign = 1.0f32.copysign(n.z);
        let a = -1.0 / (sign + n.z);
        let b = n.x * n.y * a;
        Frame {
            x: Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x),
            y: Vec3::new(b, sign + n.y * n.y * a, -n.y),
            z: n,
        }
    }

    /// Local to world.
    pub fn to_world(&self, v: Vec3) -> Vec3 {
        self.x * v.x + self.y * v.y + self.z * v.z
    }

    /// World to local.
    pub fn to_local(&self, v: Vec3) -> Vec3 {
        Vec3::new(v.dot(self.x), v.dot(self.y), v.dot(self.z))
    }
}

fn from_polar(cos_theta: f32, phi: f32) -> Vec3 {
    let sin_theta = (1.0 - cos_theta * cos_theta).max(0.0).sqrt();
    let (s, c) = phi.sin_cos();
    Vec3::new(sin_theta * c, sin_theta * s, cos_theta)
}

fn phi_unit(v: Vec3) -> f32 {
    let phi = v.y.atan2(v.x);
    let u = if phi < 0.0 { phi + TAU } else { phi } / TAU;
    u.min(ONE_MINUS_EPSILON)
}

/// Uniform direction on the hemisphere `z >= 0`.
pub fn sample_uniform_hemisphere(u: Vec2) -> Vec3 {
    from_polar(u.x, TAU * u.y)
}

/// Density of [`sample_uniform_hemisphere`] per unit solid angle: `1 / (2 pi)` above, 0 below.
pub fn uniform_hemisphere_pdf(cos_theta: f32) -> f32 {
    if cos_theta >= 0.0 { 1.0 / TAU } else { 0.0 }
}

/// The `u` that [`sample_uniform_hemisphere`] maps to `w`.
pub fn invert_uniform_hemisphere_sample(w: Vec3) -> Vec2 {
    Vec2::new(w.z.clamp(0.0, 1.0), phi_unit(w))
}

/// Cosine-weighted direction on the hemisphere `z >= 0`.
pub fn sample_cosine_hemisphere(u: Vec2) -> Vec3 {
    let r = u.x.sqrt();
    let (s, c) = (TAU * u.y).sin_cos();
    Vec3::new(r * c, r * s, (1.0 - u.x).max(0.0).sqrt())
}

/// Density of [`sample_cosine_hemisphere`]: `cos(theta) / pi`.
pub fn cosine_hemisphere_pdf(cos_theta: f32) -> f32 {
    cos_theta.max(0.0) / PI
}

/// The `u` that [`sample_cosine_hemisphere`] maps to `w`.
pub fn invert_cosine_hemisphere_sample(w: Vec3) -> Vec2 {
    Vec2::new((w.x * w.x + w.y * w.y).clamp(0.0, 1.0), phi_unit(w))
}

/// Direction on the hemisphere `z >= 0` from the defensive mixture of cosine and uniform
/// sampling with cosine weight `a` in `[0, 1]`: density
/// [`mixture_hemisphere_pdf`] `= (1 - a) / (2 pi) + a cos(theta) / pi`, so `1 / pdf` is at most
/// `2 pi / (1 - a)`. One monotone map of `u` (not a choice between the two), so a stratified
/// `u` stays stratified: `cos(theta)` has density `(1 - a) + 2 a z` on `[0, 1]` and is the root
/// of its CDF `(1 - a) z + a z^2 = u.x`, taken in the cancellation-free form
/// `2 u.x / ((1 - a) + sqrt((1 - a)^2 + 4 a u.x))`.
pub fn sample_mixture_hemisphere(u: Vec2, a: f32) -> Vec3 {
    let b = 1.0 - a;
    let den = b + (b * b + 4.0 * a * u.x).sqrt();
    let z = if den > 0.0 { 2.0 * u.x / den } else { 0.0 };
    from_polar(z.min(1.0), TAU * u.y)
}

/// Density of [`sample_mixture_hemisphere`] per unit solid angle, 0 below the horizon.
pub fn mixture_hemisphere_pdf(cos_theta: f32, a: f32) -> f32 {
    if cos_theta >= 0.0 {
        (1.0 - a) / TAU + a * cos_theta / PI
    } else {
        0.0
    }
}

/// The `u` that [`sample_mixture_hemisphere`] maps to `w`.
pub fn invert_mixture_hemisphere_sample(w: Vec3, a: f32) -> Vec2 {
    let z = w.z.clamp(0.0, 1.0);
    Vec2::new(
        ((1.0 - a) * z + a * z * z).min(ONE_MINUS_EPSILON),
        phi_unit(w),
    )
}

/// Uniform direction in the cone of half-angle `theta_max` about +Z (`cos_max = cos(theta_max)`).
pub fn sample_uniform_cone(u: Vec2, cos_max: f32) -> Vec3 {
    from_polar(1.0 - u.x * (1.0 - cos_max), TAU * u.y)
}

/// Density of [`sample_uniform_cone`]: `1 / (2 pi (1 - cos_max))` inside, 0 outside.
pub fn uniform_cone_pdf(cos_theta: f32, cos_max: f32) -> f32 {
    if cos_theta >= cos_max && cos_max < 1.0 {
        1.0 / (TAU * (1.0 - cos_max))
    } else {
        0.0
    }
}

/// The `u` that [`sample_uniform_cone`] maps to `w`.
pub fn invert_uniform_cone_sample(w: Vec3, cos_max: f32) -> Vec2 {
    let span = 1.0 - cos_max;
    let u1 = if span > 0.0 { (1.0 - w.z) / span } else { 0.0 };
    Vec2::new(u1.clamp(0.0, 1.0), phi_unit(w))
}

/// Barycentrics `[b0, b1, b2]` of a uniform point on a triangle.
pub fn sample_uniform_triangle(u: Vec2) -> [f32; 3] {
    let s = u.x.sqrt();
    let b1 = u.y * s;
    let b0 = 1.0 - s;
    [b0, b1, (1.0 - b0 - b1).max(0.0)]
}

/// Density of [`sample_uniform_triangle`] per unit area.
pub fn uniform_triangle_pdf(area: f32) -> f32 {
    if area > 0.0 { 1.0 / area } else { 0.0 }
}

/// The `u` that [`sample_uniform_triangle`] maps to barycentrics `b`.
pub fn invert_uniform_triangle_sample(b: [f32; 3]) -> Vec2 {
    let s = (1.0 - b[0]).clamp(0.0, 1.0);
    let u2 = if s > 0.0 { b[1] / s } else { 0.0 };
    Vec2::new(s * s, u2.clamp(0.0, 1.0))
}

/// Power heuristic (beta = 2) weight of a strategy with density `a` against one with `b`.
pub fn power_heuristic(a: f32, b: f32) -> f32 {
    let (a2, b2) = (a * a, b * b);
    if a2 + b2 > 0.0 && (a2 + b2).is_finite() {
        a2 / (a2 + b2)
    } else if a.is_infinite() {
        1.0
    } else {
        0.0
    }
}

/// Index `i` with `cdf[i] <= u < cdf[i + 1]` in a non-decreasing CDF that starts at 0 and ends
/// at 1 (`cdf.len() >= 2`), skipping empty bins; and the position of `u` inside the bin, in
/// `[0, 1)`.
pub fn sample_cdf(cdf: &[f64], u: f64) -> (usize, f64) {
    let n = cdf.len() - 1;
    // First index whose upper edge is above u.
    let i = cdf[1..].partition_point(|&c| c <= u).min(n - 1);
    let width = cdf[i + 1] - cdf[i];
    let frac = if width > 0.0 {
        ((u - cdf[i]) / width).clamp(0.0, 1.0 - f64::EPSILON)
    } else {
        0.0
    };
    (i, frac)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn close(a: Vec2, b: Vec2) -> bool {
        (a - b).abs().max_element() < 2e-3 || {
            // phi wraps at 0 / 1.
            (a.x - b.x).abs() < 2e-3 && ((a.y - b.y).abs() - 1.0).abs() < 2e-3
        }
    }

    proptest! {
        /// invert(sample(u)) = u for every routine (away from the poles where phi is undefined).
        #[test]
        fn round_trips(u1 in 0.001f32..0.999, u2 in 0.0f32..0.999, c in -0.9f32..0.999) {
            let u = Vec2::new(u1, u2);
            let w = sample_uniform_hemisphere(u);
            prop_assert!((w.length() - 1.0).abs() < 1e-5 && w.z >= 0.0);
            prop_assert!(close(invert_uniform_hemisphere_sample(w), u));
            let w = sample_cosine_hemisphere(u);
            prop_assert!((w.length() - 1.0).abs() < 1e-5 && w.z >= 0.0);
            prop_assert!(close(invert_cosine_hemisphere_sample(w), u));
            for a in [0.0, 0.5, 1.0] {
                let w = sample_mixture_hemisphere(u, a);
                prop_assert!((w.length() - 1.0).abs() < 1e-5 && w.z >= 0.0);
                prop_assert!(close(invert_mixture_hemisphere_sample(w, a), u), "a {a}");
            }
            let w = sample_uniform_cone(u, c);
            prop_assert!(w.z >= c - 1e-5);
            prop_assert!(close(invert_uniform_cone_sample(w, c), u));
            let b = sample_uniform_triangle(u);
            prop_assert!(b.iter().all(|&x| x >= 0.0) && (b.iter().sum::<f32>() - 1.0).abs() < 1e-5);
            prop_assert!(close(invert_uniform_triangle_sample(b), u));
        }

        /// The frame is orthonormal and right-handed for any unit axis.
        #[test]
        fn frame_is_orthonormal(x in -1.0f32..1.0, y in -1.0f32..1.0, z in -1.0f32..1.0) {
            let n = Vec3::new(x, y, z);
            prop_assume!(n.length() > 0.1);
            let f = Frame::new(n.normalize());
            prop_assert!(f.x.dot(f.y).abs() < 1e-5 && f.x.dot(f.z).abs() < 1e-5);
            prop_assert!((f.x.cross(f.y) - f.z).length() < 1e-5);
            let v = Vec3::new(0.3, -0.2, 0.9);
            prop_assert!((f.to_local(f.to_world(v)) - v).length() < 1e-5);
        }
    }

    /// Each pdf integrates to 1 over the sphere: a midpoint rule in (cos theta, phi) on a
    /// 400 x 4 grid (the pdfs do not depend on phi) gives 1 within 1%.
    #[test]
    fn pdfs_integrate_to_one() {
        let n = 400;
        let integrate = |pdf: &dyn Fn(f32) -> f32| {
            (0..n)
                .map(|i| {
                    let c = -1.0 + 2.0 * (i as f32 + 0.5) / n as f32;
                    pdf(c) as f64 * 2.0 / n as f64 * std::f64::consts::TAU
                })
                .sum::<f64>()
        };
        assert!((integrate(&uniform_hemisphere_pdf) - 1.0).abs() < 0.01);
        assert!((integrate(&cosine_hemisphere_pdf) - 1.0).abs() < 0.01);
        assert!((integrate(&|c| uniform_cone_pdf(c, 0.5)) - 1.0).abs() < 0.01);
        for a in [0.0, 0.5, 1.0] {
            assert!((integrate(&|c| mixture_hemisphere_pdf(c, a)) - 1.0).abs() < 0.01);
        }
    }

    /// CDF sampling skips empty bins and its in-bin position is exact.
    #[test]
    fn cdf_sampling() {
        let cdf = [0.0, 0.5, 0.5, 1.0];
        assert_eq!(sample_cdf(&cdf, 0.25), (0, 0.5));
        assert_eq!(sample_cdf(&cdf, 0.5).0, 2);
        assert_eq!(sample_cdf(&cdf, 0.75), (2, 0.5));
        assert_eq!(sample_cdf(&cdf, 0.999_999).0, 2);
    }
}
