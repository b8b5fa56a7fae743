//! Watertight ray/triangle intersection (Woop, Benthin and Wald 2013).
//!
//! # Definition
//!
//! A ray `r(t) = o + t d` hits triangle `(v0, v1, v2)` when some `t` in `[t_min, t_max]` and
//! barycentrics `(b0, b1, b2)`, all `>= 0` and summing to 1, satisfy
//! `o + t d = b0 v0 + b1 v1 + b2 v2`. `t` is measured in units of `|d|`: the direction need not be
//! unit length.
//!
//! # Formula
//!
//! Once per ray, pick the axis `kz` where `|d|` is largest, and the two others `kx = kz + 1`,
//! `ky = kx + 1` (mod 3), swapped when `d[kz] < 0` so the winding is kept. Shear and scale so that
//! the ray becomes the `+z` axis through the origin:
//!
//! ```text
//!   Sx = d[kx] / d[kz]    Sy = d[ky] / d[kz]    Sz = 1 / d[kz]
//!   for each vertex P (relative to o):  Px' = P[kx] - Sx P[kz]
//!                                       Py' = P[ky] - Sy P[kz]
//!                                       Pz' = Sz P[kz]
//! ```
//!
//! Then, in the sheared 2D frame, the scaled barycentrics are the 2D edge functions of the ray
//! point (the origin) against each edge, and the hit distance follows by interpolating z:
//!
//! ```text
//!   e(P, Q) = Qx' Py' - Qy' Px'
//!   U = e(v1, v2)   V = e(v2, v0)   W = e(v0, v1)      (weights of v0, v1, v2)
//!   hit  <=>  U, V, W all >= 0  or all <= 0,  and  det = U + V + W != 0
//!   t = (U v0z' + V v1z' + W v2z') / det,   b1 = V / det,   b2 = W / det
//! ```
//!
//! When an edge function rounds to exactly zero in `f32`, it is recomputed in `f64`, where the
//! products of two `f32` values are exact and the sign of the difference is therefore exact.
//!
//! # Why this representation?
//!
//! An edge shared by two triangles gets the same sheared vertex coordinates in both (they depend
//! only on the vertex and the ray), and `e(Q, P)` is bit for bit `-e(P, Q)` in IEEE arithmetic. A
//! ray through a shared edge therefore sees a consistent sign from both triangles: it hits at
//! least one of them (both, when it passes exactly through the edge). Moller-Trumbore computes
//! each triangle's barycentrics from that triangle's own edge vectors and can let rays slip
//! through the crack between neighbours; that is why this crate does not use obvhs's
//! `Triangle::intersect`. The price is a few more multiplications per test.
//!
//! # References
//!
//! - S. Woop, C. Benthin, I. Wald, "Watertight Ray/Triangle Intersection", JCGT 2(1), 2013.
//!   <https://jcgt.org/published/0002/01/05/>
//! - T. Ize, "Robust BVH Ray Traversal", JCGT 2(2), 2013 (the conservative box test of the
//!   `simd` module). <https://jcgt.org/published/0002/02/02/>

use glam::{Vec3, Vec3A};

/// Per-ray constants of the watertight test and of the BVH node test, computed once per query.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PreparedRay {
    /// Ray origin.
    pub origin: Vec3A,
    /// Ray direction, as given (not normalized).
    pub direction: Vec3A,
    /// The axes `kx`, `ky`, `kz` of the sheared frame.
    pub axes: [usize; 3],
    /// `Sx`, `Sy`, `Sz`.
    pub shear: [f32; 3],
    /// Conservative reciprocal of the direction for slab tests: `1 / d`, with components of
    /// magnitude below [`TINY_DIRECTION`] replaced by `+-1 / TINY_DIRECTION` (sign of `d < 0`).
    pub inv_direction: Vec3A,
    /// Whether each direction component is negative (`d < 0`; `-0.0` counts as positive, like
    /// the node ordering of obvhs).
    pub negative: [bool; 3],
    /// Smallest accepted hit distance.
    pub t_min: f32,
}

/// Direction components smaller than this in magnitude are treated as this small in the slab
/// test, so that `1 / d` stays finite and `q * (1 / d)` cannot overflow into `inf - inf = NaN`
/// for scene coordinates below about `1e6`.
const TINY_DIRECTION: f32 = 1.0e-30;

impl PreparedRay {
    /// Prepares a ray. Returns `None` when the ray cannot hit anything meaningfully: non-finite
    /// origin or direction, zero direction, or `t_min` negative or not finite.
    pub fn new(origin: Vec3, direction: Vec3, t_min: f32) -> Option<Self> {
        if !origin.is_finite() || !direction.is_finite() || direction == Vec3::ZERO {
            return None;
        }
        if !(t_min.is_finite() && t_min >= 0.0) {
            return None;
        }
        // Branch-free: every choice below is a select or a table lookup, since for incoherent
        // rays each branch (the dominant axis, the signs) is taken at random and mispredicted
        // about half the time; the results are those of the plain branches, bit for bit.
        let abs = direction.abs();
        let x_dominant = (abs.x >= abs.y) & (abs.x >= abs.z);
        let kz = usize::from(!x_dominant) * (2 - usize::from(abs.y >= abs.z));
        let d = direction.to_array();
        // `kx = (kz + 1) % 3`, `ky = (kx + 1) % 3`, swapped when `d[kz] < 0` (winding).
        const KX: [usize; 6] = [1, 2, 0, 2, 0, 1];
        let flip = 3 * usize::from(d[kz] < 0.0);
        let (kx, ky) = (KX[kz + flip], KX[kz + 3 - flip]);
        let dir = Vec3A::from(direction);
        let negative = dir.cmplt(Vec3A::ZERO);
        // `1 / d` in one division, with the magnitudes below `TINY_DIRECTION` raised to it on
        // the side of `d < 0` (so `-0.0` becomes `+TINY_DIRECTION`).
        let clamped = Vec3A::select(
            negative,
            dir.min(Vec3A::splat(-TINY_DIRECTION)),
            dir.max(Vec3A::splat(TINY_DIRECTION)),
        );
        let inv_direction = Vec3A::ONE / clamped;
        // `1 / d[kz]`: the reciprocal above unless `|d[kz]|` (the largest) was raised.
        let sz = if abs[kz] >= TINY_DIRECTION {
            inv_direction[kz]
        } else {
            1.0 / d[kz]
        };
        let sx = d[kx] * sz;
        let sy = d[ky] * sz;
        let neg = negative.bitmask();
        Some(Self {
            origin: origin.into(),
            direction: dir,
            axes: [kx, ky, kz],
            shear: [sx, sy, sz],
            inv_direction,
            negative: [neg & 1 != 0, neg & 2 != 0, neg & 4 != 0],
            t_min,
        })
    }

    /// Sheared and scaled coordinates `(Px', Py', Pz')` of vertex `p`, as the paper computes
    /// them (and [`crate::simd::leaf_scalar`] per lane, in the same operations).
    #[inline(always)]
    fn shear(&self, p: Vec3A) -> (f32, f32, f32) {
        let rel = (p - self.origin).to_array();
        let [kx, ky, kz] = self.axes;
        let [sx, sy, sz] = self.shear;
        (rel[kx] - sx * rel[kz], rel[ky] - sy * rel[kz], sz * rel[kz])
    }

    /// Intersects triangle `tri` over `[self.t_min, t_max]`. Returns `(t, b1, b2)`, where `b1`
    /// and `b2` are the barycentric weights of vertices 1 and 2.
    #[inline(always)]
    pub fn intersect(&self, tri: &[Vec3A; 3], t_max: f32) -> Option<(f32, f32, f32)> {
        let (ax, ay, az) = self.shear(tri[0]);
        let (bx, by, bz) = self.shear(tri[1]);
        let (cx, cy, cz) = self.shear(tri[2]);
        let mut u = cx * by - cy * bx;
        let mut v = ax * cy - ay * cx;
        let mut w = bx * ay - by * ax;
        if u == 0.0 || v == 0.0 || w == 0.0 {
            // Exact sign of each edge function: f32 * f32 is exact in f64.
            let edge = |px: f32, py: f32, qx: f32, qy: f32| {
                (f64::from(qx) * f64::from(py) - f64::from(qy) * f64::from(px)) as f32
            };
            u = edge(bx, by, cx, cy);
            v = edge(cx, cy, ax, ay);
            w = edge(ax, ay, bx, by);
        }
        if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
            return None;
        }
        let det = u + v + w;
        if det == 0.0 {
            return None;
        }
        let rcp = 1.0 / det;
        let t = (u * az + v * bz + w * cz) * rcp;
        // Written so that NaN fails the test.
        if t >= self.t_min && t <= t_max {
            Some((t, v * rcp, w * rcp))
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The per-ray constants as the plain branches of the paper compute them: what the
    /// branch-free [`PreparedRay::new`] must equal bit for bit.
    fn branchy(d: Vec3) -> ([usize; 3], [f32; 3], [f32; 3], [bool; 3]) {
        let abs = d.abs();
        let kz = if abs.x >= abs.y && abs.x >= abs.z {
            0
        } else if abs.y >= abs.z {
            1
        } else {
            2
        };
        let mut kx = (kz + 1) % 3;
        let mut ky = (kx + 1) % 3;
        if d[kz] < 0.0 {
            std::mem::swap(&mut kx, &mut ky);
        }
        let sz = 1.0 / d[kz];
        let inv = |v: f32| {
            if v < 0.0 {
                1.0 / v.min(-TINY_DIRECTION)
            } else {
                1.0 / v.max(TINY_DIRECTION)
            }
        };
        (
            [kx, ky, kz],
            [d[kx] * sz, d[ky] * sz, sz],
            [inv(d.x), inv(d.y), inv(d.z)],
            [d.x < 0.0, d.y < 0.0, d.z < 0.0],
        )
    }

    /// Branch-free preparation equals the branches: on random directions, on every
    /// combination of components from a set with signed zeros, ties, tiny and huge values,
    /// and on a direction whose largest component is below `TINY_DIRECTION`.
    #[test]
    fn preparation_equals_the_branches() {
        let values = [
            0.0, -0.0, 1.0, -1.0, 0.5, -0.5, 1e-31, -1e-31, 1e-30, 3e38, -7.25,
        ];
        let mut dirs: Vec<Vec3> = Vec::new();
        for &x in &values {
            for &y in &values {
                for &z in &values {
                    dirs.push(Vec3::new(x, y, z));
                }
            }
        }
        let mut rng = crate::procedural::SplitMix64::new(5);
        for _ in 0..100_000 {
            dirs.push(Vec3::from(std::array::from_fn(|_| rng.range(-1.0, 1.0))));
        }
        let bits = |v: [f32; 3]| v.map(f32::to_bits);
        let mut prepared = 0;
        for d in dirs {
            let Some(r) = PreparedRay::new(Vec3::ZERO, d, 0.0) else {
                assert_eq!(d, Vec3::ZERO);
                continue;
            };
            prepared += 1;
            let (axes, shear, inv, negative) = branchy(d);
            assert_eq!(r.axes, axes, "{d:?}");
            assert_eq!(bits(r.shear), bits(shear), "{d:?}");
            assert_eq!(bits(r.inv_direction.to_array()), bits(inv), "{d:?}");
            assert_eq!(r.negative, negative, "{d:?}");
        }
        assert!(prepared > 100_000);
    }

    fn tri(a: [f32; 3], b: [f32; 3], c: [f32; 3]) -> [Vec3A; 3] {
        [a.into(), b.into(), c.into()]
    }

    /// A ray straight down onto the triangle (0,0,0), (1,0,0), (0,1,0) from (0.25, 0.5, 2):
    /// the plane z = 0 is reached at t = 2 and the point (0.25, 0.5) has barycentrics
    /// b1 = x = 0.25, b2 = y = 0.5 (the triangle's vertices 1 and 2 lie on the axes).
    #[test]
    fn analytic_hit_distance_and_barycentrics() {
        let t = tri([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]);
        let ray = PreparedRay::new(Vec3::new(0.25, 0.5, 2.0), Vec3::NEG_Z, 0.0).unwrap();
        let (th, b1, b2) = ray.intersect(&t, f32::INFINITY).unwrap();
        assert_eq!(th, 2.0);
        assert_eq!(b1, 0.25);
        assert_eq!(b2, 0.5);
    }

    /// Scaling the direction by 4 divides t by 4 and leaves the barycentrics alone.
    #[test]
    fn distance_is_in_units_of_direction_length() {
        let t = tri([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]);
        let ray = PreparedRay::new(Vec3::new(0.25, 0.5, 2.0), Vec3::NEG_Z * 4.0, 0.0).unwrap();
        let (th, b1, b2) = ray.intersect(&t, f32::INFINITY).unwrap();
        assert_eq!(th, 0.5);
        assert_eq!((b1, b2), (0.25, 0.5));
    }

    /// Rays with NaN, infinite or zero direction, or a negative t_min, are refused up front.
    #[test]
    fn refuses_meaningless_rays() {
        assert!(PreparedRay::new(Vec3::NAN, Vec3::X, 0.0).is_none());
        assert!(PreparedRay::new(Vec3::ZERO, Vec3::ZERO, 0.0).is_none());
        assert!(PreparedRay::new(Vec3::ZERO, Vec3::INFINITY, 0.0).is_none());
        assert!(PreparedRay::new(Vec3::ZERO, Vec3::X, -1.0).is_none());
        assert!(PreparedRay::new(Vec3::ZERO, Vec3::X, f32::NAN).is_none());
    }

    /// A ray through a vertex or an edge point is a hit (the barycentric test is inclusive).
    #[test]
    fn edges_and_vertices_are_inclusive() {
        let t = tri([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]);
        for (x, y) in [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (0.5, 0.0), (0.5, 0.5)] {
            let ray = PreparedRay::new(Vec3::new(x, y, 1.0), Vec3::NEG_Z, 0.0).unwrap();
            assert!(ray.intersect(&t, f32::INFINITY).is_some(), "({x}, {y})");
        }
    }
}
