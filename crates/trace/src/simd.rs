//! The two tests of the traversal: which of a [`Node8`]'s eight child boxes the ray segment
//! `[t_min, t_max]` touches, and from which distance (the node test); which of a leaf's
//! triangles it hits (the leaf test). All `unsafe` SIMD of the crate is here: an AVX node test
//! and an SSE leaf test, chosen at run time where the CPU has AVX, and their scalar twins,
//! which the tests compare them against bit for bit.
//!
//! # Formula of the node test
//!
//! Per lane, with `near[a]` the plane of axis `a` the ray enters through (the minimum for a
//! non-negative direction component, the maximum for a negative one) and `far[a]` the other:
//!
//! ```text
//!   t_near = max((near_x - o_x) / d_x, (near_y - o_y) / d_y, (near_z - o_z) / d_z, t_min)
//!   t_far  = min(min((far_x - o_x) / d_x, ..y, ..z) * (1 + 2 gamma(3)), t_max)
//!   hit    = t_near <= t_far
//! ```
//!
//! with `1 / d` precomputed ([`crate::intersect`]: tiny components replaced by `+-1e30`, so no
//! product is NaN; an unused lane's `+inf` / `-inf` planes give `t_near = +inf`, a miss). The
//! widening of `t_far` covers the rounding of the subtraction, the multiplication and the
//! reciprocal (Ize 2013), so a box the ray touches is never culled. Both versions do the same
//! operations in the same order (no fused multiply-add), so they agree exactly.
//!
//! # The leaf test
//!
//! [`crate::intersect`]'s watertight test of a leaf's one to three triangles at once, one lane
//! per triangle, in the same operations as the per-triangle test (no fused multiply-add), so
//! that each lane's distance and barycentrics are that test's bit for bit. The leaf's vertices
//! are stored as nine rows, `(vertex, axis)` in that order, of `count` floats each (the layout
//! of `crate::scene`): a row is one unaligned 4-lane load, whose lanes past `count` read the
//! next row (or the padding after the last leaf) and are masked off. A lane where an edge
//! function rounds to zero is not decided here but flagged `exact`: the caller runs the
//! per-triangle test, which recomputes those edges in `f64`. Testing the triangles together
//! trades three unpredictable branches per triangle (the edge signs) for one per leaf.
//!
//! # Dispatch
//!
//! [`Kernel::detect`] picks the kernel once per scene; [`dispatch`] runs a whole query inside a
//! function compiled with AVX enabled when the kernel is AVX, so that the traversal loop and the
//! node test inline into one AVX function (a `#[target_feature]` function cannot inline into a
//! caller without the feature).
//!
//! # References
//!
//! - T. Ize, "Robust BVH Ray Traversal", JCGT 2(2), 2013. <https://jcgt.org/published/0002/02/02/>

#![allow(unsafe_code)]

use crate::{
    intersect::PreparedRay,
    wide::{MAX_LEAF, Node8},
};

/// `1 + 2 gamma(3)` with `gamma(n) = n eps / (1 - n eps)`, `eps = 2^-24`: the widening of a slab's
/// far distance that covers the rounding of the node test (Ize 2013, section 3.3).
pub(crate) const FAR_WIDENING: f32 =
    1.0 + 2.0 * (3.0 * f32::EPSILON * 0.5) / (1.0 - 3.0 * f32::EPSILON * 0.5);

/// Per-ray constants of the node test.
#[derive(Clone, Copy, Debug)]
pub(crate) struct NodeRay {
    origin: [f32; 3],
    inv_direction: [f32; 3],
    /// Row of `Node8::bounds` the ray enters through, per axis.
    near: [usize; 3],
    /// Row it leaves through.
    far: [usize; 3],
    t_min: f32,
}

impl NodeRay {
    pub fn new(ray: &PreparedRay) -> Self {
        let plane = |axis: usize, max: bool| 2 * axis + usize::from(max);
        let n = ray.negative;
        Self {
            origin: ray.origin.to_array(),
            inv_direction: ray.inv_direction.to_array(),
            near: [plane(0, n[0]), plane(1, n[1]), plane(2, n[2])],
            far: [plane(0, !n[0]), plane(1, !n[1]), plane(2, !n[2])],
            t_min: ray.t_min,
        }
    }
}

/// Which node test a CPU runs. Only [`Kernel::detect`] makes an AVX kernel, so holding one
/// proves the CPU has AVX.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Kernel(Isa);

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Isa {
    Scalar,
    #[cfg(target_arch = "x86_64")]
    Avx,
}

impl Kernel {
    /// The fastest kernel this CPU supports.
    pub fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx") {
            return Self(Isa::Avx);
        }
        Self(Isa::Scalar)
    }

    /// The scalar kernel, which every CPU runs (for tests: the production path uses
    /// [`Kernel::detect`]).
    #[cfg(test)]
    pub const fn scalar() -> Self {
        Self(Isa::Scalar)
    }
}

/// The node test of `kernel`: [`test_scalar`] or [`test_avx`].
#[inline(always)]
pub(crate) fn test_node(
    kernel: Kernel,
    node: &Node8,
    ray: &NodeRay,
    t_max: f32,
    t_near: &mut [f32; 8],
) -> u32 {
    match kernel.0 {
        Isa::Scalar => test_scalar(node, ray, t_max, t_near),
        #[cfg(target_arch = "x86_64")]
        // SAFETY: an AVX kernel exists only where AVX was detected.
        Isa::Avx => unsafe { test_avx(node, ray, t_max, t_near) },
    }
}

/// Asks the CPU to start loading the 256-byte node at `node` (all four cache lines) into L1, so
/// that the misses of the children a node test found overlap instead of following one another.
#[inline(always)]
pub(crate) fn prefetch_node(node: &Node8) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
        let p = std::ptr::from_ref(node).cast::<i8>();
        for line in 0..4 {
            // SAFETY: a prefetch never faults and changes no memory; the address is inside `node`.
            unsafe { _mm_prefetch::<_MM_HINT_T0>(p.add(64 * line)) };
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = node;
}

/// Runs `query(kernel)`, inside a function compiled with AVX when `kernel` is AVX.
#[inline(always)]
pub(crate) fn dispatch<R>(kernel: Kernel, query: impl FnOnce(Kernel) -> R) -> R {
    match kernel.0 {
        Isa::Scalar => query(kernel),
        #[cfg(target_arch = "x86_64")]
        // SAFETY: an AVX kernel exists only where AVX was detected.
        Isa::Avx => unsafe { with_avx(kernel, query) },
    }
}

/// `query(kernel)` compiled with AVX enabled.
///
/// # Safety
///
/// The CPU must support AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn with_avx<R>(kernel: Kernel, query: impl FnOnce(Kernel) -> R) -> R {
    query(kernel)
}

/// The scalar node test: the hit mask (bit `i` for lane `i`), with each lane's `t_near` written
/// to `t_near` (meaningful for the lanes in the mask).
#[inline(always)]
pub(crate) fn test_scalar(node: &Node8, ray: &NodeRay, t_max: f32, t_near: &mut [f32; 8]) -> u32 {
    let b = &node.bounds;
    let mut mask = 0;
    for (i, t_near) in t_near.iter_mut().enumerate() {
        let slab =
            |row: usize, axis: usize| (b[row][i] - ray.origin[axis]) * ray.inv_direction[axis];
        let near = slab(ray.near[0], 0)
            .max(slab(ray.near[1], 1))
            .max(slab(ray.near[2], 2).max(ray.t_min));
        let far = (slab(ray.far[0], 0)
            .min(slab(ray.far[1], 1))
            .min(slab(ray.far[2], 2))
            * FAR_WIDENING)
            .min(t_max);
        *t_near = near;
        mask |= u32::from(near <= far) << i;
    }
    mask
}

/// [`test_scalar`] with AVX: one 256-bit register per plane.
///
/// Not itself a `#[target_feature]` function: LLVM does not inline one of those into the
/// traversal loop, which cost a call per node visit (a fifth of the time). Always inlined, it
/// becomes part of its caller, which [`dispatch`] compiles with AVX; called elsewhere (the
/// tests), the intrinsics stay out-of-line calls, slower but the same.
///
/// # Safety
///
/// The CPU must support AVX ([`Kernel::detect`]).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub(crate) unsafe fn test_avx(
    node: &Node8,
    ray: &NodeRay,
    t_max: f32,
    t_near: &mut [f32; 8],
) -> u32 {
    use std::arch::x86_64::{
        _CMP_LE_OQ, _mm256_cmp_ps, _mm256_load_ps, _mm256_max_ps, _mm256_min_ps,
        _mm256_movemask_ps, _mm256_mul_ps, _mm256_set1_ps, _mm256_storeu_ps, _mm256_sub_ps,
    };
    let b = &node.bounds;
    // SAFETY: every row of `bounds` is 32 bytes at a multiple of 32 from the start of a 64-byte
    // aligned `Node8`, so the aligned loads are in bounds and aligned; `t_near` holds 8 f32.
    unsafe {
        macro_rules! slab {
            ($row:expr, $axis:expr) => {
                _mm256_mul_ps(
                    _mm256_sub_ps(
                        _mm256_load_ps(b[$row].as_ptr()),
                        _mm256_set1_ps(ray.origin[$axis]),
                    ),
                    _mm256_set1_ps(ray.inv_direction[$axis]),
                )
            };
        }
        let near = _mm256_max_ps(
            _mm256_max_ps(slab!(ray.near[0], 0), slab!(ray.near[1], 1)),
            _mm256_max_ps(slab!(ray.near[2], 2), _mm256_set1_ps(ray.t_min)),
        );
        let far = _mm256_min_ps(
            _mm256_mul_ps(
                _mm256_min_ps(
                    _mm256_min_ps(slab!(ray.far[0], 0), slab!(ray.far[1], 1)),
                    slab!(ray.far[2], 2),
                ),
                _mm256_set1_ps(FAR_WIDENING),
            ),
            _mm256_set1_ps(t_max),
        );
        _mm256_storeu_ps(t_near.as_mut_ptr(), near);
        _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(near, far)) as u32
    }
}

/// Lanes of the leaf test: a leaf's triangles, at most [`MAX_LEAF`].
pub(crate) const LEAF_LANES: usize = 4;
const _: () = assert!(MAX_LEAF <= LEAF_LANES);

/// Floats after the last leaf's rows, so that its last row's 4-lane load stays inside the array.
pub(crate) const LEAF_PADDING: usize = LEAF_LANES - 1;

/// What the leaf test found, per lane (triangle `k` of the leaf in lane `k`).
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct LeafHits {
    /// Bit `k`: triangle `k` is hit at a distance in `[t_min, t_max]`.
    pub hit: u32,
    /// Bit `k`: an edge function of triangle `k` rounded to zero; it needs the per-triangle
    /// test (and its bit of `hit` is clear).
    pub exact: u32,
    /// Hit distance (meaningful where `hit` is set).
    pub t: [f32; LEAF_LANES],
    /// Barycentric weight of vertex 1.
    pub b1: [f32; LEAF_LANES],
    /// Barycentric weight of vertex 2.
    pub b2: [f32; LEAF_LANES],
}

/// Offset in a leaf's rows of the row of `axis` of `vertex`, for a leaf of `count` triangles
/// (module doc): the one statement of the layout, which the scene writes with [`write_leaf`]
/// and reads with [`leaf_triangle`].
#[inline(always)]
pub(crate) const fn leaf_row(vertex: usize, axis: usize, count: usize) -> usize {
    (3 * vertex + axis) * count
}

/// Writes `triangles` (a leaf, lane `k` = triangle `k`) into `rows` in the leaf test's layout.
pub(crate) fn write_leaf(rows: &mut [f32], triangles: &[[glam::Vec3; 3]]) {
    let count = triangles.len();
    for (lane, triangle) in triangles.iter().enumerate() {
        for (vertex, p) in triangle.iter().enumerate() {
            for axis in 0..3 {
                rows[leaf_row(vertex, axis, count) + lane] = p[axis];
            }
        }
    }
}

/// Triangle `lane` of the leaf of `count` triangles in `rows`, in the form the per-triangle
/// test takes.
#[inline(always)]
pub(crate) fn leaf_triangle(rows: &[f32], count: usize, lane: usize) -> [glam::Vec3A; 3] {
    let at = |vertex: usize, axis: usize| rows[leaf_row(vertex, axis, count) + lane];
    std::array::from_fn(|vertex| glam::Vec3A::new(at(vertex, 0), at(vertex, 1), at(vertex, 2)))
}

/// The lanes whose bit is set in `mask`, lowest first.
#[inline(always)]
pub(crate) fn lanes(mut mask: u32) -> impl Iterator<Item = usize> {
    std::iter::from_fn(move || {
        let lane = (mask != 0).then(|| mask.trailing_zeros() as usize)?;
        mask &= mask - 1;
        Some(lane)
    })
}

/// The leaf test of `kernel` on the `count` triangles whose rows start `rows` (module doc;
/// `rows` holds at least `9 count + LEAF_PADDING` floats).
#[inline(always)]
pub(crate) fn test_leaf(
    kernel: Kernel,
    rows: &[f32],
    count: usize,
    ray: &PreparedRay,
    t_max: f32,
) -> LeafHits {
    match kernel.0 {
        Isa::Scalar => leaf_scalar(rows, count, ray, t_max),
        #[cfg(target_arch = "x86_64")]
        // SSE is part of x86_64; an AVX kernel marks a CPU with the VEX forms besides.
        Isa::Avx => leaf_sse(rows, count, ray, t_max),
    }
}

/// The scalar leaf test: per lane, the operations of `PreparedRay::intersect`.
#[inline(always)]
pub(crate) fn leaf_scalar(rows: &[f32], count: usize, ray: &PreparedRay, t_max: f32) -> LeafHits {
    assert!((1..=MAX_LEAF).contains(&count) && rows.len() >= 9 * count);
    let o = ray.origin.to_array();
    let [kx, ky, kz] = ray.axes;
    let [sx, sy, sz] = ray.shear;
    let mut out = LeafHits::default();
    for k in 0..count {
        let at = |vertex: usize, axis: usize| rows[leaf_row(vertex, axis, count) + k] - o[axis];
        let sheared = |vertex: usize| {
            let z = at(vertex, kz);
            (at(vertex, kx) - sx * z, at(vertex, ky) - sy * z, sz * z)
        };
        let (ax, ay, az) = sheared(0);
        let (bx, by, bz) = sheared(1);
        let (cx, cy, cz) = sheared(2);
        let u = cx * by - cy * bx;
        let v = ax * cy - ay * cx;
        let w = bx * ay - by * ax;
        if u == 0.0 || v == 0.0 || w == 0.0 {
            out.exact |= 1 << k;
            continue;
        }
        if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
            continue;
        }
        let det = u + v + w;
        if det == 0.0 {
            continue;
        }
        let rcp = 1.0 / det;
        let t = (u * az + v * bz + w * cz) * rcp;
        if t >= ray.t_min && t <= t_max {
            out.hit |= 1 << k;
            out.t[k] = t;
            out.b1[k] = v * rcp;
            out.b2[k] = w * rcp;
        }
    }
    out
}

/// [`leaf_scalar`] with SSE: one 128-bit register per row, one lane per triangle.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub(crate) fn leaf_sse(rows: &[f32], count: usize, ray: &PreparedRay, t_max: f32) -> LeafHits {
    use std::arch::x86_64::{
        __m128, _mm_add_ps, _mm_and_ps, _mm_andnot_ps, _mm_cmpeq_ps, _mm_cmpge_ps, _mm_cmpgt_ps,
        _mm_cmple_ps, _mm_cmplt_ps, _mm_div_ps, _mm_loadu_ps, _mm_movemask_ps, _mm_mul_ps,
        _mm_or_ps, _mm_set1_ps, _mm_setzero_ps, _mm_storeu_ps, _mm_sub_ps,
    };
    assert!((1..=MAX_LEAF).contains(&count) && rows.len() >= 9 * count + LEAF_PADDING);
    let o = ray.origin.to_array();
    let [kx, ky, kz] = ray.axes;
    let [sx, sy, sz] = ray.shear;
    let lanes = (1u32 << count) - 1;
    let mut out = LeafHits::default();
    // SAFETY: SSE is part of x86_64. The largest row offset is `8 count`, and its load reads
    // four floats, which the assertion keeps inside `rows`.
    unsafe {
        let p = rows.as_ptr();
        let at = |vertex: usize, axis: usize| -> __m128 {
            _mm_sub_ps(
                _mm_loadu_ps(p.add(leaf_row(vertex, axis, count))),
                _mm_set1_ps(o[axis]),
            )
        };
        let sheared = |vertex: usize| {
            let z = at(vertex, kz);
            (
                _mm_sub_ps(at(vertex, kx), _mm_mul_ps(_mm_set1_ps(sx), z)),
                _mm_sub_ps(at(vertex, ky), _mm_mul_ps(_mm_set1_ps(sy), z)),
                _mm_mul_ps(_mm_set1_ps(sz), z),
            )
        };
        let (ax, ay, az) = sheared(0);
        let (bx, by, bz) = sheared(1);
        let (cx, cy, cz) = sheared(2);
        let u = _mm_sub_ps(_mm_mul_ps(cx, by), _mm_mul_ps(cy, bx));
        let v = _mm_sub_ps(_mm_mul_ps(ax, cy), _mm_mul_ps(ay, cx));
        let w = _mm_sub_ps(_mm_mul_ps(bx, ay), _mm_mul_ps(by, ax));
        let zero = _mm_setzero_ps();
        // Lanes where any of the three edge functions compares to zero as `cmp` does.
        macro_rules! any_edge {
            ($cmp:ident) => {
                _mm_or_ps(_mm_or_ps($cmp(u, zero), $cmp(v, zero)), $cmp(w, zero))
            };
        }
        let on_edge = _mm_movemask_ps(any_edge!(_mm_cmpeq_ps)) as u32 & lanes;
        let mixed = _mm_and_ps(any_edge!(_mm_cmplt_ps), any_edge!(_mm_cmpgt_ps));
        let det = _mm_add_ps(_mm_add_ps(u, v), w);
        let rcp = _mm_div_ps(_mm_set1_ps(1.0), det);
        let t = _mm_mul_ps(
            _mm_add_ps(
                _mm_add_ps(_mm_mul_ps(u, az), _mm_mul_ps(v, bz)),
                _mm_mul_ps(w, cz),
            ),
            rcp,
        );
        let in_range = _mm_and_ps(
            _mm_cmpge_ps(t, _mm_set1_ps(ray.t_min)),
            _mm_cmple_ps(t, _mm_set1_ps(t_max)),
        );
        let accepted = _mm_andnot_ps(_mm_or_ps(mixed, _mm_cmpeq_ps(det, zero)), in_range);
        out.hit = _mm_movemask_ps(accepted) as u32 & lanes & !on_edge;
        out.exact = on_edge;
        _mm_storeu_ps(out.t.as_mut_ptr(), t);
        _mm_storeu_ps(out.b1.as_mut_ptr(), _mm_mul_ps(v, rcp));
        _mm_storeu_ps(out.b2.as_mut_ptr(), _mm_mul_ps(w, rcp));
    }
    out
}

#[cfg(test)]
mod tests {
    use glam::Vec3;

    use super::*;
    use crate::procedural::SplitMix64;

    /// A node with random boxes (some lanes unused, some flat) and random rays, some along an
    /// axis: the AVX test gives the same mask and the same `t_near` bits as the scalar twin, and
    /// the scalar twin agrees with an f64 slab test wherever that one is not within 1e-4 of a
    /// tie (the widening may only add hits, never remove one).
    #[test]
    fn kernels_agree_with_each_other_and_with_f64() {
        let mut rng = SplitMix64::new(3);
        let mut node: Node8 = zero_node();
        let (mut compared, mut hits) = (0, 0);
        for _ in 0..2000 {
            for lane in 0..8 {
                if rng.index(8) == 0 {
                    for axis in 0..3 {
                        node.bounds[2 * axis][lane] = f32::INFINITY;
                        node.bounds[2 * axis + 1][lane] = f32::NEG_INFINITY;
                    }
                    continue;
                }
                for axis in 0..3 {
                    let a = rng.range(-5.0, 5.0);
                    let w = if rng.index(6) == 0 {
                        0.0
                    } else {
                        rng.range(0.0, 4.0)
                    };
                    node.bounds[2 * axis][lane] = a;
                    node.bounds[2 * axis + 1][lane] = a + w;
                }
            }
            let o = Vec3::new(
                rng.range(-8.0, 8.0),
                rng.range(-8.0, 8.0),
                rng.range(-8.0, 8.0),
            );
            // Aimed at a random point of a random lane's box, so that many lanes hit.
            let (lo, hi) = node.lane_box(rng.index(8));
            let aim = Vec3::from(lo).lerp(Vec3::from(hi), rng.next_f32());
            let aim = if aim.is_finite() { aim } else { Vec3::ZERO };
            let mut d = (aim - o) * rng.range(0.1, 2.0);
            match rng.index(4) {
                0 => d = Vec3::new(d.x.signum(), 0.0, 0.0),
                1 => d.y = 0.0,
                _ => {}
            }
            let t_min = if rng.index(2) == 0 {
                0.0
            } else {
                rng.range(0.0, 3.0)
            };
            let t_max = if rng.index(2) == 0 {
                f32::INFINITY
            } else {
                rng.range(0.0, 20.0)
            };
            let Some(prepared) = PreparedRay::new(o, d, t_min) else {
                continue;
            };
            let ray = NodeRay::new(&prepared);
            let mut scalar_t = [0.0; 8];
            let scalar = test_scalar(&node, &ray, t_max, &mut scalar_t);
            #[cfg(target_arch = "x86_64")]
            if Kernel::detect() != Kernel::scalar() {
                let mut avx_t = [0.0; 8];
                // SAFETY: AVX was detected.
                let avx = unsafe { test_avx(&node, &ray, t_max, &mut avx_t) };
                assert_eq!(avx, scalar);
                for lane in 0..8 {
                    if scalar & (1 << lane) != 0 {
                        assert_eq!(
                            avx_t[lane].to_bits() & 0x7fff_ffff,
                            scalar_t[lane].to_bits() & 0x7fff_ffff
                        );
                    }
                }
            }
            for lane in 0..8 {
                let (lo, hi) = node.lane_box(lane);
                if lo[0] > hi[0] {
                    assert_eq!(scalar & (1 << lane), 0, "an unused lane is never hit");
                    continue;
                }
                let (mut near, mut far) = (f64::from(t_min), f64::from(t_max));
                let mut margin = f64::INFINITY;
                for axis in 0..3 {
                    let (oa, da) = (f64::from(o[axis]), f64::from(d[axis]));
                    let (l, h) = (f64::from(lo[axis]), f64::from(hi[axis]));
                    if da == 0.0 {
                        if oa < l || oa > h {
                            far = -1.0;
                        }
                        margin = margin.min((oa - l).abs()).min((oa - h).abs());
                        continue;
                    }
                    let (t0, t1) = ((l - oa) / da, (h - oa) / da);
                    near = near.max(t0.min(t1));
                    far = far.min(t0.max(t1));
                }
                let exact = near <= far;
                let tie = (near - far).abs() < 1e-4 * near.abs().max(1.0) || margin < 1e-4;
                let got = scalar & (1 << lane) != 0;
                if !tie {
                    assert_eq!(got, exact, "lane {lane}: {near} {far}");
                    compared += 1;
                    hits += usize::from(exact);
                } else if exact && near + 1e-4 * near.abs().max(1.0) < f64::from(t_max) {
                    // Not a tie with t_max (which is not widened): the widening must keep it.
                    assert!(got, "lane {lane}: a touched box is culled");
                }
            }
        }
        assert!(
            compared > 8000 && hits > 400,
            "{compared} lanes compared, {hits} hits"
        );
    }

    /// Random leaves of one to three triangles, on an integer grid half of the time so that
    /// rays through their vertices and edges make edge functions exactly zero, and random rays
    /// aimed at them: every lane of the SSE and the scalar leaf test is the per-triangle test's
    /// answer bit for bit, or flagged `exact` (which the per-triangle test then decides).
    #[test]
    fn leaf_tests_agree_with_the_triangle_test() {
        let mut rng = SplitMix64::new(11);
        let (mut hits, mut exact, mut lanes) = (0, 0, 0);
        for round in 0..20_000 {
            let count = 1 + rng.index(MAX_LEAF);
            let grid = round % 2 == 0;
            let coordinate = |rng: &mut SplitMix64| {
                if grid {
                    rng.index(5) as f32 - 2.0
                } else {
                    rng.range(-2.0, 2.0)
                }
            };
            let leaf: Vec<[Vec3; 3]> = (0..count)
                .map(|_| {
                    std::array::from_fn(|_| {
                        Vec3::from(std::array::from_fn(|_| coordinate(&mut rng)))
                    })
                })
                .collect();
            let triangles: Vec<[glam::Vec3A; 3]> =
                leaf.iter().map(|t| t.map(glam::Vec3A::from)).collect();
            let mut rows = vec![f32::NAN; 9 * count + LEAF_PADDING];
            write_leaf(&mut rows, &leaf);
            let o = Vec3::from(std::array::from_fn(|_| coordinate(&mut rng) * 2.0));
            let target = triangles[rng.index(count)][rng.index(3)];
            let mut d = Vec3::from(target) - o;
            if !grid {
                d += Vec3::new(rng.range(-0.5, 0.5), rng.range(-0.5, 0.5), 0.0);
            }
            let t_min = if rng.index(4) == 0 { 0.5 } else { 0.0 };
            let t_max = if rng.index(3) == 0 {
                rng.range(0.0, 2.0)
            } else {
                f32::INFINITY
            };
            let Some(ray) = PreparedRay::new(o, d, t_min) else {
                continue;
            };
            let scalar = leaf_scalar(&rows, count, &ray, t_max);
            #[cfg(target_arch = "x86_64")]
            {
                let sse = leaf_sse(&rows, count, &ray, t_max);
                assert_eq!((sse.hit, sse.exact), (scalar.hit, scalar.exact));
                for lane in 0..count {
                    if sse.hit & (1 << lane) != 0 {
                        let bits =
                            |h: &LeafHits| [h.t[lane], h.b1[lane], h.b2[lane]].map(f32::to_bits);
                        assert_eq!(bits(&sse), bits(&scalar));
                    }
                }
            }
            for (lane, triangle) in triangles.iter().enumerate() {
                lanes += 1;
                let bit = 1 << lane;
                if scalar.exact & bit != 0 {
                    assert_eq!(scalar.hit & bit, 0, "an exact lane is left to the caller");
                    exact += 1;
                    continue;
                }
                let expected = ray
                    .intersect(triangle, t_max)
                    .map(|(t, b1, b2)| [t, b1, b2].map(f32::to_bits));
                let got = (scalar.hit & bit != 0)
                    .then(|| [scalar.t[lane], scalar.b1[lane], scalar.b2[lane]].map(f32::to_bits));
                assert_eq!(got, expected, "round {round} lane {lane}");
                hits += usize::from(got.is_some());
            }
        }
        assert!(
            hits > 2000 && exact > 5000,
            "{lanes} lanes: {hits} hits, {exact} exact"
        );
    }

    fn zero_node() -> Node8 {
        Node8 {
            bounds: [[0.0; 8]; 6],
            child: [0; 8],
            count: [0; 8],
        }
    }
}
