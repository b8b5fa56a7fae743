//! Rays and hit records.

use glam::Vec3;

use crate::{Error, ErrorKind, intersect::PreparedRay};

/// A ray `r(t) = origin + t * direction`, for `t >= t_min`.
///
/// The direction need not be unit length: hit distances `t` are in units of `|direction|`. A
/// shadow ray from `p` to a light at `q` can use `direction = q - p` and `t_max = 1 - eps`.
///
/// A ray with a non-finite origin or direction, a zero direction, or a `t_min` that is negative
/// or not finite misses everything; [`Ray::validate`] says which rule it breaks.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// Where the ray starts (world space).
    pub origin: Vec3,
    /// Where it goes; any non-zero length.
    pub direction: Vec3,
    /// Hits closer than this (in units of `|direction|`) are ignored. Use a small positive value
    /// to step over the surface a ray leaves from.
    pub t_min: f32,
}

impl Ray {
    /// A ray from `origin` along `direction`, with `t_min = 0`.
    pub const fn new(origin: Vec3, direction: Vec3) -> Self {
        Self {
            origin,
            direction,
            t_min: 0.0,
        }
    }

    /// The same ray with another `t_min`.
    #[must_use]
    pub const fn with_t_min(self, t_min: f32) -> Self {
        Self { t_min, ..self }
    }

    /// The point at parameter `t`.
    pub fn at(&self, t: f32) -> Vec3 {
        self.origin + t * self.direction
    }

    /// Checks that the ray can hit anything: finite origin and direction, non-zero direction,
    /// finite non-negative `t_min`.
    pub fn validate(&self) -> Result<(), Error> {
        if !self.origin.is_finite() {
            return Err(Error::new(
                ErrorKind::InvalidRay,
                format!("ray origin {} is not finite", self.origin),
            ));
        }
        if !self.direction.is_finite() || self.direction == Vec3::ZERO {
            return Err(Error::new(
                ErrorKind::InvalidRay,
                format!(
                    "ray direction {} must be finite and non-zero",
                    self.direction
                ),
            ));
        }
        if !(self.t_min.is_finite() && self.t_min >= 0.0) {
            return Err(Error::new(
                ErrorKind::InvalidRay,
                format!(
                    "ray t_min {} must be finite and >= 0 (use a small positive value to leave a surface)",
                    self.t_min
                ),
            ));
        }
        Ok(())
    }

    pub(crate) fn prepare(&self) -> Option<PreparedRay> {
        PreparedRay::new(self.origin, self.direction, self.t_min)
    }
}

/// The closest accepted intersection of a ray with the scene.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Ray parameter of the hit, in units of `|direction|`.
    pub t: f32,
    /// Index of the triangle in the slice the scene was built from.
    pub triangle: u32,
    /// Barycentric weight of vertex 1.
    pub u: f32,
    /// Barycentric weight of vertex 2 (vertex 0 has `1 - u - v`).
    pub v: f32,
    /// Whether the ray hit the counter-clockwise side: `dot(direction, geometric_normal) < 0`.
    pub front_face: bool,
    /// Unit normal of the triangle, `normalize((v1 - v0) x (v2 - v0))`: it points out of the
    /// counter-clockwise side, whichever side was hit.
    pub geometric_normal: Vec3,
}

impl Hit {
    /// Barycentric weights of vertices 0, 1 and 2, for interpolating vertex attributes.
    pub fn barycentrics(&self) -> [f32; 3] {
        [1.0 - self.u - self.v, self.u, self.v]
    }
}
