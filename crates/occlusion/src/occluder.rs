//! Occluder shapes: spheres and ellipsoids, with exact ray tests for the brute-force references.
//!
//! [`Occluder`] is the list element the runtime reference takes; it is `#[non_exhaustive]` so the
//! occlusion volumes (a later stage) can join it without breaking callers.

use crate::error::{Error, ErrorKind, Result};
use glam::{DQuat, DVec3, Quat, Vec3};

/// A sphere occluder.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sphere {
    /// Centre, world space.
    pub center: Vec3,
    /// Radius, world units, positive.
    pub radius: f32,
}

impl Sphere {
    /// A validated sphere.
    pub fn new(center: Vec3, radius: f32) -> Result<Self> {
        let s = Self { center, radius };
        s.validate()?;
        Ok(s)
    }

    /// Checks a finite centre and a positive finite radius.
    pub fn validate(&self) -> Result<()> {
        if !(self.center.is_finite() && self.radius.is_finite() && self.radius > 0.0) {
            return Err(Error::new(
                ErrorKind::InvalidOccluder,
                format!(
                    "sphere at {} with radius {}: the centre must be finite and the radius positive",
                    self.center, self.radius
                ),
            ));
        }
        Ok(())
    }

    /// Whether the ray `origin + t dir`, `t > 0`, meets the sphere (always, from inside).
    pub fn hits_ray(&self, origin: DVec3, dir: DVec3) -> bool {
        ray_hits_sphere(origin - self.center.as_dvec3(), dir, f64::from(self.radius))
    }
}

/// An ellipsoid occluder: the unit sphere scaled by `radii` along its local axes, rotated by
/// `rotation` (local to world) and moved to `center`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ellipsoid {
    /// Centre, world space.
    pub center: Vec3,
    /// Rotation from the ellipsoid's local frame to world space (unit quaternion).
    pub rotation: Quat,
    /// Semi-axis lengths along the local x, y, z axes, positive.
    pub radii: Vec3,
}

impl Ellipsoid {
    /// A validated ellipsoid; the rotation is normalized.
    pub fn new(center: Vec3, rotation: Quat, radii: Vec3) -> Result<Self> {
        if !rotation.is_finite() || rotation.length_squared() < 1e-12 {
            return Err(Error::new(
                ErrorKind::InvalidOccluder,
                format!("ellipsoid at {center}: rotation {rotation} cannot be normalized"),
            ));
        }
        let e = Self {
            center,
            rotation: rotation.normalize(),
            radii,
        };
        e.validate()?;
        Ok(e)
    }

    /// A sphere written as an ellipsoid (equal radii, identity rotation).
    pub fn from_sphere(sphere: &Sphere) -> Self {
        Self {
            center: sphere.center,
            rotation: Quat::IDENTITY,
            radii: Vec3::splat(sphere.radius),
        }
    }

    /// Checks a finite centre, a unit rotation (within 1e-4) and positive finite radii.
    pub fn validate(&self) -> Result<()> {
        let radii_ok = self.radii.is_finite() && self.radii.min_element() > 0.0;
        let rot_ok = self.rotation.is_finite() && (self.rotation.length() - 1.0).abs() < 1e-4;
        if !self.center.is_finite() || !radii_ok || !rot_ok {
            return Err(Error::new(
                ErrorKind::InvalidOccluder,
                format!(
                    "ellipsoid at {} (radii {}, rotation {}): need a finite centre, positive radii and a unit rotation",
                    self.center, self.radii, self.rotation
                ),
            ));
        }
        Ok(())
    }

    /// World vector to the ellipsoid's local frame, divided by the radii: the ellipsoid becomes
    /// the unit sphere.
    pub(crate) fn unit_space(&self, v: DVec3) -> DVec3 {
        let q = DQuat::from_xyzw(
            f64::from(self.rotation.x),
            f64::from(self.rotation.y),
            f64::from(self.rotation.z),
            f64::from(self.rotation.w),
        )
        .normalize();
        q.inverse() * v / self.radii.as_dvec3()
    }

    /// Whether the ray `origin + t dir`, `t > 0`, meets the ellipsoid (exact; always, from inside).
    pub fn hits_ray(&self, origin: DVec3, dir: DVec3) -> bool {
        let o = self.unit_space(origin - self.center.as_dvec3());
        let d = self.unit_space(dir);
        ray_hits_sphere(o, d, 1.0)
    }
}

/// Ray (origin relative to the sphere's centre, direction of any length) against a sphere of
/// radius `r`: true when the origin is inside, or the nearer intersection is ahead.
fn ray_hits_sphere(o: DVec3, d: DVec3, r: f64) -> bool {
    let c = o.length_squared() - r * r;
    if c < 0.0 {
        return true;
    }
    let a = d.length_squared();
    let b = o.dot(d);
    b < 0.0 && b * b - a * c >= 0.0
}

/// One occluder in the runtime's list.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum Occluder {
    /// A sphere: exact ambient form factor, table cone test.
    Sphere(Sphere),
    /// An ellipsoid: the talk's scaled-sphere approximation for both terms.
    Ellipsoid(Ellipsoid),
}

impl Occluder {
    /// Checks the shape's invariants.
    pub fn validate(&self) -> Result<()> {
        match self {
            Occluder::Sphere(s) => s.validate(),
            Occluder::Ellipsoid(e) => e.validate(),
        }
    }

    /// Exact ray test against the shape (brute-force references).
    pub fn hits_ray(&self, origin: DVec3, dir: DVec3) -> bool {
        match self {
            Occluder::Sphere(s) => s.hits_ray(origin, dir),
            Occluder::Ellipsoid(e) => e.hits_ray(origin, dir),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Ray tests: a ray through the centre hits, one pointing away misses, one passing at
    /// distance just above/below the radius misses/hits; inside always hits; an ellipsoid with
    /// radii (2, 1, 1) is hit at lateral offset 1.9 along x but not along y.
    #[test]
    fn ray_hits() {
        let s = Sphere::new(Vec3::new(0.0, 0.0, 5.0), 1.0).unwrap();
        assert!(s.hits_ray(DVec3::ZERO, DVec3::Z));
        assert!(!s.hits_ray(DVec3::ZERO, -DVec3::Z));
        assert!(s.hits_ray(DVec3::new(0.99, 0.0, 0.0), DVec3::Z));
        assert!(!s.hits_ray(DVec3::new(1.01, 0.0, 0.0), DVec3::Z));
        assert!(s.hits_ray(DVec3::new(0.0, 0.0, 5.0), -DVec3::Z));
        let e = Ellipsoid::new(
            Vec3::new(0.0, 0.0, 5.0),
            Quat::IDENTITY,
            Vec3::new(2.0, 1.0, 1.0),
        )
        .unwrap();
        assert!(e.hits_ray(DVec3::new(1.9, 0.0, 0.0), DVec3::Z));
        assert!(!e.hits_ray(DVec3::new(0.0, 1.1, 0.0), DVec3::Z));
        // Rotating by 90 degrees about z swaps the long axis to y.
        let r = Ellipsoid::new(
            e.center,
            Quat::from_rotation_z(std::f32::consts::FRAC_PI_2),
            e.radii,
        )
        .unwrap();
        assert!(r.hits_ray(DVec3::new(0.0, 1.9, 0.0), DVec3::Z));
        assert!(!r.hits_ray(DVec3::new(1.1, 0.0, 0.0), DVec3::Z));
    }

    /// Bad shapes are errors, not panics.
    #[test]
    fn invalid_shapes() {
        assert_eq!(
            Sphere::new(Vec3::ZERO, 0.0).unwrap_err().kind(),
            ErrorKind::InvalidOccluder
        );
        assert!(Sphere::new(Vec3::new(f32::NAN, 0.0, 0.0), 1.0).is_err());
        assert!(Ellipsoid::new(Vec3::ZERO, Quat::IDENTITY, Vec3::new(1.0, -1.0, 1.0)).is_err());
        assert!(
            Ellipsoid::new(Vec3::ZERO, Quat::from_xyzw(0.0, 0.0, 0.0, 0.0), Vec3::ONE).is_err()
        );
        assert!(Ellipsoid::new(Vec3::ZERO, Quat::from_xyzw(0.0, 0.0, 0.0, 2.0), Vec3::ONE).is_ok());
    }
}
