//! Ellipsoid occluders by the talk's scaled-sphere approximation.
//!
//! # Definition
//!
//! An ellipsoid is the unit sphere scaled by radii `(r_x, r_y, r_z)` in its local frame, rotated by
//! `R` and placed at `c`. Let `r_min` be its smallest radius and
//!
//! ```text
//! M v = diag(r_min / r_x, r_min / r_y, r_min / r_z) R^-1 v
//! ```
//!
//! the linear map that squashes it into the sphere of radius `r_min` about the origin ("scale it
//! down along its axis so it becomes a sphere"). Both occlusion terms are evaluated against that
//! sphere, from the mapped point:
//!
//! ```text
//! cone (directional):  apex 0, centre M (c - p), axis normalize(M L), half-angle psi UNCHANGED
//! ambient:             point 0, centre M (c - p), normal normalize(M^-T n),
//!                      M^-T n = diag(r_x / r_min, r_y / r_min, r_z / r_min) R^-1 n
//! ```
//!
//! # Why this representation?
//!
//! The talk: "we transform the cone to the space of the ellipsoid and scale it down along the main
//! axis, so the ellipsoid becomes a sphere. The direction of the cone is scaled as well, but we don't
//! change the cone angle. We should squash it along the scaling axis, but it would [make the cone]
//! non-radially symmetric". Keeping the cone round reuses the sphere's table; the price is an error
//! that grows with the ellipsoid's aspect ratio (the tests measure it against ray casting). Scaling
//! by `r_min / r_i` rather than `1 / r_i` makes a sphere written as an ellipsoid map to itself with
//! no rounding (identity rotation), so it gives the sphere's answer bit for bit.
//!
//! For the ambient term the normal maps by the inverse transpose, which maps the horizon plane onto
//! the horizon plane: a point inside the ellipsoid stays inside (occlusion 1) and an ellipsoid
//! wholly below the horizon stays below (0), exactly. Cosine weighting is not preserved by a
//! non-uniform scale, so in between it is an approximation of the same kind as the cone's.
//!
//! # References
//!
//! - M. Iwanicki, "Lighting Technology of The Last of Us", SIGGRAPH 2013, "Ellipsoids" slide.

use crate::cone::{ConeModel, cone_occlusion_f64};
use crate::occluder::Ellipsoid;
use crate::sphere_ao::sphere_ambient_occlusion_f64;
use glam::{DQuat, DVec3, Vec3};

impl Ellipsoid {
    fn rotation_f64(&self) -> DQuat {
        let q = self.rotation;
        // Renormalized in f64 so the rotation is orthogonal to f64 precision.
        DQuat::from_xyzw(
            f64::from(q.x),
            f64::from(q.y),
            f64::from(q.z),
            f64::from(q.w),
        )
        .normalize()
    }

    fn min_radius(&self) -> f64 {
        f64::from(self.radii.min_element())
    }

    /// `M v`: into the space where the ellipsoid is a sphere of radius `r_min`.
    fn squash(&self, v: DVec3) -> DVec3 {
        let scale = DVec3::splat(self.min_radius()) / self.radii.as_dvec3();
        (self.rotation_f64().inverse() * v) * scale
    }

    /// `M^-T n`: normals into the same space (keeps the tangent plane a tangent plane).
    fn squash_normal(&self, n: DVec3) -> DVec3 {
        let scale = self.radii.as_dvec3() / DVec3::splat(self.min_radius());
        (self.rotation_f64().inverse() * n) * scale
    }
}

/// Fraction of the cone (apex `p`, axis `axis`, half-angle `psi` radians) covered by `ellipsoid`,
/// by the scaled-sphere approximation (module docs). Exactly the sphere's answer for a sphere.
pub fn ellipsoid_cone_occlusion(
    p: Vec3,
    axis: Vec3,
    psi: f32,
    ellipsoid: &Ellipsoid,
    model: ConeModel<'_>,
) -> f32 {
    let to_c = ellipsoid.squash(ellipsoid.center.as_dvec3() - p.as_dvec3());
    let axis = ellipsoid.squash(axis.as_dvec3());
    cone_occlusion_f64(to_c, axis, f64::from(psi), ellipsoid.min_radius(), model) as f32
}

/// Ambient occlusion of `ellipsoid` at `p` with normal `n`: the sphere form factor in the squashed
/// space (module docs). Exactly the sphere's answer for a sphere.
pub fn ellipsoid_ambient_occlusion(p: Vec3, n: Vec3, ellipsoid: &Ellipsoid) -> f32 {
    let to_c = ellipsoid.squash(ellipsoid.center.as_dvec3() - p.as_dvec3());
    let n = ellipsoid.squash_normal(n.as_dvec3());
    sphere_ambient_occlusion_f64(DVec3::ZERO, n, to_c, ellipsoid.min_radius()) as f32
}
