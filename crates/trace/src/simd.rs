//! The node test: which of a [`Node8`]'s eight child boxes the ray segment `[t_min, t_max]`
//! touches, and from which distance. All `unsafe` SIMD of the crate is here: an AVX version,
//! chosen at run time where the CPU has AVX, and its scalar twin, which the tests compare it
//! against bit for bit.
//!
//! # Formula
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

use crate::{intersect::PreparedRay, wide::Node8};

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

    fn zero_node() -> Node8 {
        Node8 {
            bounds: [[0.0; 8]; 6],
            child: [0; 8],
            count: [0; 8],
        }
    }
}
