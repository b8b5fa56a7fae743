//! Cone occlusion by a sphere: the directional term's test, exact or through the table.
//!
//! # Definition
//!
//! From the shaded point `p`, the directional light is modelled as a cone of half-angle `psi`
//! about the dominant direction `L` (the talk: the cone angle sets the penumbra size and is an
//! artist parameter). A sphere (centre `c`, radius `r`, distance `d = |c - p|`) covers the fraction
//!
//! ```text
//! O = T(psi, theta, phi),   sin theta = r / d,   cos phi = L . (c - p) / d
//! ```
//!
//! of the cone, with `T` the cone-sphere function of [`crate::table`]; the directional visibility is
//! `1 - O`. A point inside the sphere (`d < r`) is fully occluded, `O = 1`.
//!
//! # Why this representation?
//!
//! [`ConeModel`] lets the same reference run against the exact cap intersection (ground truth) or
//! against a built table (what the runtime samples), so a test can separate the table's error from
//! the model's.

use crate::cap::cone_cap_coverage;
use crate::occluder::Sphere;
use crate::table::ConeSphereTable;
use glam::{DVec3, Vec3};

/// Where the cone-sphere coverage `T(psi, theta, phi)` comes from.
#[derive(Debug, Clone, Copy)]
pub enum ConeModel<'a> {
    /// The exact cap-intersection fraction ([`cone_cap_coverage`]).
    Exact,
    /// A precomputed table, sampled as the runtime's 3D texture ([`ConeSphereTable::lookup`]).
    Table(&'a ConeSphereTable),
}

impl ConeModel<'_> {
    /// `T(psi, theta, phi)`, angles in radians, in `[0, 1]`.
    pub fn coverage(&self, psi: f64, theta: f64, phi: f64) -> f64 {
        match self {
            ConeModel::Exact => cone_cap_coverage(psi, theta, phi),
            ConeModel::Table(t) => {
                f64::from(t.lookup(psi as f32, theta as f32, phi as f32)).clamp(0.0, 1.0)
            }
        }
    }
}

/// Fraction of the cone (apex `p`, unit-izable axis, half-angle `psi` radians) that `sphere`
/// covers. A zero axis gives 0.
pub fn sphere_cone_occlusion(
    p: Vec3,
    axis: Vec3,
    psi: f32,
    sphere: &Sphere,
    model: ConeModel<'_>,
) -> f32 {
    let to_c = sphere.center.as_dvec3() - p.as_dvec3();
    cone_occlusion_f64(
        to_c,
        axis.as_dvec3(),
        f64::from(psi),
        f64::from(sphere.radius),
        model,
    ) as f32
}

/// Shared by spheres and (in sphere space) ellipsoids: `to_c` from the apex to the centre.
pub(crate) fn cone_occlusion_f64(
    to_c: DVec3,
    axis: DVec3,
    psi: f64,
    r: f64,
    model: ConeModel<'_>,
) -> f64 {
    let axis = axis.normalize_or_zero();
    let d = to_c.length();
    if d < r {
        return 1.0;
    }
    if axis == DVec3::ZERO || d == 0.0 {
        return 0.0;
    }
    let theta = (r / d).min(1.0).asin();
    let phi = (axis.dot(to_c) / d).clamp(-1.0, 1.0).acos();
    model.coverage(psi, theta, phi)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cap::cap_solid_angle;

    /// A sphere straight ahead that subtends more than the cone covers all of it (1); one behind
    /// covers nothing (0); a small one straight ahead covers Omega(theta)/Omega(psi); inside is 1.
    #[test]
    fn limits() {
        let p = Vec3::ZERO;
        let big = Sphere {
            center: Vec3::new(0.0, 0.0, 2.0),
            radius: 1.5,
        };
        assert_eq!(
            sphere_cone_occlusion(p, Vec3::Z, 0.3, &big, ConeModel::Exact),
            1.0
        );
        assert_eq!(
            sphere_cone_occlusion(p, -Vec3::Z, 0.3, &big, ConeModel::Exact),
            0.0
        );
        let small = Sphere {
            center: Vec3::new(0.0, 0.0, 10.0),
            radius: 1.0,
        };
        let theta = 0.1f64.asin();
        let expected = cap_solid_angle(theta) / cap_solid_angle(0.5);
        let got = f64::from(sphere_cone_occlusion(
            p,
            Vec3::Z,
            0.5,
            &small,
            ConeModel::Exact,
        ));
        assert!((got - expected).abs() < 1e-6, "{got} vs {expected}");
        let around = Sphere {
            center: Vec3::new(0.2, 0.0, 0.0),
            radius: 1.0,
        };
        assert_eq!(
            sphere_cone_occlusion(p, Vec3::X, 0.3, &around, ConeModel::Exact),
            1.0
        );
    }
}
