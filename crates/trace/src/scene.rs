//! The scene: triangles in BVH order plus obvhs's compressed wide BVH (CWBVH) over them.
//!
//! # Data layout
//!
//! ```text
//!   nodes:      [CwBvhNode]       80 bytes each: 8 children, boxes quantized to 8 bits per plane
//!   triangles:  [[Vec3A; 3]]      48 bytes each, in BVH leaf order (leaf i reads triangles[i])
//!   original:   [u32]             original[i] = index of triangles[i] in the input slice
//! ```
//!
//! Traversal uses obvhs's `traverse!` macro (the CWBVH child ordering of Ylitie et al.) with two
//! replacements: the node test below and the watertight triangle test of [`crate::intersect`].
//!
//! # Node test
//!
//! Each child box is `p + e * q` with `q` in `0..=255` per plane (rounded outwards at build). The
//! slab distances are `t = q * (e / d) + (p - o) / d`, four children at a time with `glam::Vec4`.
//! Unlike obvhs's own test, this one
//!
//! - clips to the ray's `[t_min, t_max]` instead of a fixed `t >= 1e-4` (obvhs culls boxes that
//!   end before `t = 1e-4`, which loses close hits and depends on the direction's length);
//! - replaces `1 / d` of tiny direction components by `+-1e30` rather than `+-1 / f32::EPSILON`
//!   (obvhs's value is too small: for an axis-aligned ray it shrinks the slab interval and can
//!   cull a box the ray passes through);
//! - widens the far distance by `1 + 2 gamma(3)`, where `gamma(n) = n eps / (1 - n eps)`, so the
//!   rounding of the three operations above cannot cull a box the ray touches (Ize 2013).
//!
//! # Why this representation?
//!
//! Copying triangles into leaf order makes the leaf loop read memory sequentially (obvhs's own
//! advice) at the cost of one `u32` per triangle to map back. Keeping `[Vec3A; 3]` rather than
//! precomputed edge data is what the watertight test needs: it shears the vertices per ray.
//!
//! # References
//!
//! - H. Ylitie, T. Karras, S. Laine, "Efficient Incoherent Ray Traversal on GPUs Through
//!   Compressed Wide BVHs", HPG 2017.
//! - D. Meister, J. Bittner, "Parallel Locally-Ordered Clustering for Bounding Volume Hierarchy
//!   Construction", IEEE TVCG 2018 (obvhs's builder).
//! - T. Ize, "Robust BVH Ray Traversal", JCGT 2(2), 2013.

use glam::{UVec2, Vec3, Vec3A, Vec4};
use obvhs::{
    BvhBuildParams,
    aabb::Aabb,
    bvh2::{Bvh2, node::Bvh2Node, reinsertion::ReinsertionOptimizer},
    cwbvh::{CwBvh, bvh2_to_cwbvh::bvh2_to_cwbvh, node::CwBvhNode, node::extract_byte64},
    faststack::{FastStack, StackStack},
    ploc::{PlocBuilder, PlocSearchDistance},
    splits::split_aabbs_preset,
    triangle::Triangle,
};

use crate::{Error, ErrorKind, Hit, Ray, intersect::PreparedRay};

/// Depth of obvhs's fixed traversal stack. A tree at least this deep is traversed with a heap
/// stack instead (obvhs's fixed stack would silently overwrite its last entry).
const FIXED_STACK: usize = 32;

/// `1 + 2 gamma(3)` with `gamma(n) = n eps / (1 - n eps)`, `eps = 2^-24`: the widening of a slab's
/// far distance that covers the rounding of the node test (Ize 2013, section 3.3).
const FAR_WIDENING: f32 = 1.0 + 2.0 * (3.0 * f32::EPSILON * 0.5) / (1.0 - 3.0 * f32::EPSILON * 0.5);

/// How much effort the BVH build spends, as obvhs build parameters.
///
/// Measured on the 584k-triangle benchmark room (`QUALITY.md`, CPU time on a loaded machine):
/// `fastest` builds in 0.48 s and traces 0.05 Mrays/s, `balanced` 0.72-0.76 s and 0.08-0.10,
/// `best` 1.74-1.86 s and 0.10-0.12. A bake traces hundreds of millions of rays per build, so
/// `best` is the default: its extra second of build is repaid after about 10^6 rays.
#[derive(Clone, Copy, Debug)]
pub struct BuildQuality {
    params: BvhBuildParams,
}

impl BuildQuality {
    /// obvhs `fastest_build`: PLOC with the smallest search radius, no reinsertion, one
    /// triangle per leaf. For scenes rebuilt often and traced little.
    pub const fn fastest() -> Self {
        Self {
            params: BvhBuildParams::fastest_build(),
        }
    }

    /// obvhs `medium_build`: a medium PLOC search radius and some reinsertion.
    pub const fn balanced() -> Self {
        Self {
            params: BvhBuildParams::medium_build(),
        }
    }

    /// obvhs `slow_build`: spatial pre-splits of large triangles, a large PLOC search radius and
    /// more reinsertion. The default.
    pub const fn best() -> Self {
        Self {
            params: BvhBuildParams::slow_build(),
        }
    }

    /// All presets with their names, fastest build first (for tests and benchmarks).
    pub const fn all() -> [(&'static str, Self); 3] {
        [
            ("fastest", Self::fastest()),
            ("balanced", Self::balanced()),
            ("best", Self::best()),
        ]
    }

    /// Any obvhs parameter set.
    pub const fn from_params(params: BvhBuildParams) -> Self {
        Self { params }
    }

    /// The obvhs parameters.
    pub const fn params(&self) -> BvhBuildParams {
        self.params
    }
}

impl Default for BuildQuality {
    fn default() -> Self {
        Self::best()
    }
}

/// What the build kept and dropped.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct BuildStats {
    /// Triangles given.
    pub input_triangles: usize,
    /// Triangles kept (traceable).
    pub kept_triangles: usize,
    /// Triangles dropped because a vertex has a NaN or infinite coordinate.
    pub dropped_non_finite: usize,
    /// Triangles dropped because their area is zero in `f32` (collinear or repeated vertices),
    /// or their normal overflows `f32`.
    pub dropped_degenerate: usize,
    /// BVH nodes (8-wide).
    pub nodes: usize,
    /// Leaf references; more than `kept_triangles` when spatial splits put a triangle in several
    /// leaves.
    pub references: usize,
    /// Depth of the deepest node (the root is depth 0).
    pub max_depth: usize,
}

/// Triangles with a BVH, ready for ray queries. `Send + Sync`: share one scene between threads.
///
/// Built from world-space triangles `[v0, v1, v2]`; the counter-clockwise side (the side that
/// `(v1 - v0) x (v2 - v0)` points to) is the front face. Hits report the triangle's index in the
/// input slice. Degenerate and non-finite triangles are dropped at build (see [`BuildStats`]), so
/// traversal never sees NaN; an empty scene is valid and every ray misses it.
#[derive(Clone, Debug)]
pub struct Scene {
    /// CWBVH nodes; empty for an empty scene. (Named `nodes` for obvhs's `traverse!` macro.)
    nodes: Vec<CwBvhNode>,
    /// Triangles in leaf order.
    triangles: Vec<[Vec3A; 3]>,
    /// Input index of each entry of `triangles`.
    original: Vec<u32>,
    /// Bounds of the kept triangles (`min > max` when empty).
    bounds: (Vec3, Vec3),
    /// Whether the tree is too deep for the fixed traversal stack.
    deep: bool,
    stats: BuildStats,
}

/// Traversal state in the shape obvhs's `traverse!` macro expects, generic over the stack.
struct State<S> {
    stack: S,
    current_group: UVec2,
    primitive_group: UVec2,
    oct_inv4: u32,
    primitive_id: u32,
    hitmask: u32,
}

impl<S> State<S> {
    fn new(stack: S, ray: &PreparedRay) -> Self {
        // Octant of the direction, one bit per axis, replicated in 4 bytes, inverted (obvhs's
        // `ray_get_octant_inv4`, private there): children are visited near to far.
        let [nx, ny, nz] = ray.negative;
        let oct_inv4 = (if nx { 0 } else { 0x0404_0404 })
            | (if ny { 0 } else { 0x0202_0202 })
            | (if nz { 0 } else { 0x0101_0101 });
        Self {
            stack,
            current_group: UVec2::new(0, 0x8000_0000),
            primitive_group: UVec2::ZERO,
            oct_inv4,
            primitive_id: 0,
            hitmask: 0,
        }
    }
}

/// Hit mask of the children of `node` that the ray's `[t_min, t_max]` segment touches, in the
/// bit layout obvhs's traversal expects (see the module doc for the differences to obvhs).
#[inline(always)]
fn intersect_node(node: &CwBvhNode, ray: &PreparedRay, oct_inv4: u32, t_max: f32) -> u32 {
    let adj_inv = node.compute_extent() * ray.inv_direction;
    let adj_origin = (Vec3A::from(node.p) - ray.origin) * ray.inv_direction;
    let (child_bits8, bit_index8) = node.get_child_and_index_bits(oct_inv4);
    let quads = |planes: &[u8; 8], i: usize| {
        Vec4::new(
            f32::from(planes[i * 4]),
            f32::from(planes[i * 4 + 1]),
            f32::from(planes[i * 4 + 2]),
            f32::from(planes[i * 4 + 3]),
        )
    };
    let [nx, ny, nz] = ray.negative;
    let t_min4 = Vec4::splat(ray.t_min);
    let t_max4 = Vec4::splat(t_max);
    let mut hit_mask = 0u32;
    for i in 0..2 {
        let (near_x, far_x) = if nx {
            (&node.child_max_x, &node.child_min_x)
        } else {
            (&node.child_min_x, &node.child_max_x)
        };
        let (near_y, far_y) = if ny {
            (&node.child_max_y, &node.child_min_y)
        } else {
            (&node.child_min_y, &node.child_max_y)
        };
        let (near_z, far_z) = if nz {
            (&node.child_max_z, &node.child_min_z)
        } else {
            (&node.child_min_z, &node.child_max_z)
        };
        let slab = |planes: &[u8; 8], inv: f32, origin: f32| {
            quads(planes, i) * Vec4::splat(inv) + Vec4::splat(origin)
        };
        let t_near = slab(near_x, adj_inv.x, adj_origin.x)
            .max(slab(near_y, adj_inv.y, adj_origin.y))
            .max(slab(near_z, adj_inv.z, adj_origin.z))
            .max(t_min4);
        let t_far = (slab(far_x, adj_inv.x, adj_origin.x)
            .min(slab(far_y, adj_inv.y, adj_origin.y))
            .min(slab(far_z, adj_inv.z, adj_origin.z))
            * FAR_WIDENING)
            .min(t_max4);
        let mask = t_near.cmple(t_far).bitmask();
        for j in 0..4 {
            if mask & (1 << j) != 0 {
                let child = i * 4 + j;
                hit_mask |= extract_byte64(child_bits8, child) << extract_byte64(bit_index8, child);
            }
        }
    }
    hit_mask
}

/// The box PLOC's Morton codes are scaled to: the primitives' bounds with each maximum moved up
/// by at least one `f32` step (and by `1e-5` of the extent).
///
/// obvhs scales box centres into `[0, 1]` over the bounds of the boxes it is given and encodes
/// `floor(c * 2^b)` with `b` bits per axis (21 for `U64`, 42 for `U128`), masking to `b` bits: a
/// centre exactly on the upper bound gives `2^b`, which the mask turns into 0. Every triangle
/// lying in the maximum face of the scene's box (the ceiling and two walls of a room) is
/// therefore sorted among the triangles of the opposite face, and PLOC's local search pairs
/// triangles from opposite walls. On `RoomScene::benchmark()` that made the inner-node SAH 696
/// instead of 89, and 397 node visits per ray instead of 56 (the binary tree on exact boxes,
/// `QUALITY.md`). Padding the bounds keeps every normalized centre below 1.
fn morton_bounds(aabbs: impl Iterator<Item = Aabb>) -> Aabb {
    let mut total = Aabb::empty();
    for aabb in aabbs {
        total.extend(aabb.min);
        total.extend(aabb.max);
    }
    let raised = total.max + (total.max - total.min) * 1e-5;
    total.max = Vec3A::new(
        raised.x.max(total.max.x.next_up()),
        raised.y.max(total.max.y.next_up()),
        raised.z.max(total.max.z.next_up()),
    );
    total
}

/// PLOC over `aabbs` (the boxes of `indices`, in order) with the Morton bounds of
/// [`morton_bounds`]; otherwise what obvhs's `PlocBuilder::build` does.
fn ploc(params: &BvhBuildParams, aabbs: &[Aabb], indices: Vec<u32>) -> Bvh2 {
    let mut bvh2 = Bvh2::zeroed(aabbs.len());
    let mut builder = PlocBuilder::with_capacity(aabbs.len());
    builder.current_nodes = aabbs
        .iter()
        .zip(&indices)
        .map(|(aabb, &index)| Bvh2Node::new(*aabb, 1, index))
        .collect();
    bvh2.primitive_indices = indices;
    let total = morton_bounds(aabbs.iter().copied());
    let (precision, threshold) = (params.sort_precision, params.search_depth_threshold);
    macro_rules! build {
        ($distance:literal) => {
            builder
                .build_ploc_from_leaves::<$distance, false>(&mut bvh2, total, precision, threshold)
        };
    }
    // The search distances of obvhs's `PlocBuilder::build_with_bvh`.
    match params.ploc_search_distance {
        PlocSearchDistance::Minimum => build!(1),
        PlocSearchDistance::VeryLow => build!(2),
        PlocSearchDistance::Low => build!(6),
        PlocSearchDistance::Medium => build!(14),
        PlocSearchDistance::High => build!(24),
        PlocSearchDistance::VeryHigh => build!(32),
    }
    bvh2
}

/// Builds the binary tree the way obvhs's `build_cwbvh_from_tris` does, with two changes: the
/// Morton bounds of [`morton_bounds`], and no debug-build validation (which panics, instead of
/// returning an error, on trees deeper than its stack; [`Scene::validate`] checks the invariants
/// this crate relies on instead).
fn build_bvh2(tris: &[Triangle], params: &BvhBuildParams) -> Bvh2 {
    let mut aabbs: Vec<Aabb> = tris.iter().map(Triangle::aabb).collect();
    let mut indices: Vec<u32> = (0..tris.len() as u32).collect();
    if params.pre_split {
        let mut largest_half_area = 0.0f32;
        let mut area_sum = 0.0f64;
        for aabb in &aabbs {
            let half_area = aabb.half_area();
            largest_half_area = largest_half_area.max(half_area);
            area_sum += f64::from(half_area);
        }
        let avg_half_area = (area_sum / tris.len() as f64) as f32;
        split_aabbs_preset(
            &mut aabbs,
            &mut indices,
            tris,
            avg_half_area,
            largest_half_area,
        );
    }
    let mut bvh2 = ploc(params, &aabbs, indices);
    bvh2.uses_spatial_splits = params.pre_split;
    ReinsertionOptimizer::default().run(&mut bvh2, params.reinsertion_batch_ratio, None);
    bvh2
}

/// The CWBVH over [`build_bvh2`]'s tree.
fn build_cwbvh(tris: &[Triangle], params: BvhBuildParams) -> CwBvh {
    let bvh2 = build_bvh2(tris, &params);
    bvh2_to_cwbvh(&bvh2, params.max_prims_per_leaf.clamp(1, 3), true, false)
}

/// Depth of the deepest node below the root (iterative: a deep tree must not overflow the
/// thread's stack).
fn max_depth(nodes: &[CwBvhNode]) -> usize {
    let mut deepest = 0;
    let mut pending = vec![(0usize, 0usize)];
    while let Some((index, depth)) = pending.pop() {
        deepest = deepest.max(depth);
        let node = &nodes[index];
        for child in 0..8 {
            if node.imask & (1 << child) != 0 {
                pending.push((node.child_node_index(child) as usize, depth + 1));
            }
        }
    }
    deepest
}

impl Scene {
    /// Builds a scene from world-space triangles (counter-clockwise = front face).
    ///
    /// Triangles with a non-finite vertex or zero area are dropped and counted in
    /// [`Scene::stats`]; the others keep their index in `triangles` in every [`Hit`].
    ///
    /// # Errors
    ///
    /// [`ErrorKind::TooManyTriangles`] when `triangles.len()` does not fit in a `u32`.
    pub fn build(triangles: &[[Vec3; 3]], quality: BuildQuality) -> Result<Self, Error> {
        if u32::try_from(triangles.len()).is_err() {
            return Err(Error::new(
                ErrorKind::TooManyTriangles,
                format!(
                    "{} triangles given; a scene holds at most {} (split the scene)",
                    triangles.len(),
                    u32::MAX
                ),
            ));
        }
        let mut stats = BuildStats {
            input_triangles: triangles.len(),
            ..BuildStats::default()
        };
        let mut kept = Vec::with_capacity(triangles.len());
        let mut kept_index = Vec::with_capacity(triangles.len());
        let mut bounds = (Vec3::INFINITY, Vec3::NEG_INFINITY);
        for (index, &[v0, v1, v2]) in triangles.iter().enumerate() {
            if !(v0.is_finite() && v1.is_finite() && v2.is_finite()) {
                stats.dropped_non_finite += 1;
                continue;
            }
            if (v1 - v0).cross(v2 - v0).normalize_or_zero() == Vec3::ZERO {
                stats.dropped_degenerate += 1;
                continue;
            }
            bounds.0 = bounds.0.min(v0.min(v1).min(v2));
            bounds.1 = bounds.1.max(v0.max(v1).max(v2));
            kept.push(Triangle {
                v0: v0.into(),
                v1: v1.into(),
                v2: v2.into(),
            });
            kept_index.push(index as u32);
        }
        stats.kept_triangles = kept.len();
        if kept.is_empty() {
            return Ok(Self {
                nodes: Vec::new(),
                triangles: Vec::new(),
                original: Vec::new(),
                bounds,
                deep: false,
                stats,
            });
        }
        let bvh = build_cwbvh(&kept, quality.params);
        let ordered: Vec<[Vec3A; 3]> = bvh
            .primitive_indices
            .iter()
            .map(|&i| {
                let t = &kept[i as usize];
                [t.v0, t.v1, t.v2]
            })
            .collect();
        let original: Vec<u32> = bvh
            .primitive_indices
            .iter()
            .map(|&i| kept_index[i as usize])
            .collect();
        stats.nodes = bvh.nodes.len();
        stats.references = ordered.len();
        stats.max_depth = max_depth(&bvh.nodes);
        Ok(Self {
            deep: stats.max_depth + 1 >= FIXED_STACK,
            nodes: bvh.nodes,
            triangles: ordered,
            original,
            bounds,
            stats,
        })
    }

    /// What the build kept and dropped, and the tree's size.
    pub fn stats(&self) -> &BuildStats {
        &self.stats
    }

    /// Number of triangles that can be hit.
    pub fn triangle_count(&self) -> usize {
        self.stats.kept_triangles
    }

    /// Whether no triangle survived the build (every ray misses).
    pub fn is_empty(&self) -> bool {
        self.triangles.is_empty()
    }

    /// Axis-aligned bounds `(min, max)` of the kept triangles; `None` for an empty scene.
    pub fn bounds(&self) -> Option<(Vec3, Vec3)> {
        (!self.is_empty()).then_some(self.bounds)
    }

    /// The closest hit with `t` in `[ray.t_min, t_max]` that `filter` accepts.
    ///
    /// `filter(triangle, u, v)` is called for candidate hits nearer than the best so far, with
    /// the input triangle index and the barycentrics of vertices 1 and 2; returning `false` makes
    /// the triangle invisible at that point (alpha masks). Invalid rays (see [`Ray::validate`])
    /// and a `t_max` below `t_min` or NaN give `None`.
    pub fn closest_hit(
        &self,
        ray: &Ray,
        t_max: f32,
        filter: impl Fn(u32, f32, f32) -> bool,
    ) -> Option<Hit> {
        let prepared = ray.prepare()?;
        if self.nodes.is_empty() || t_max.is_nan() || t_max < prepared.t_min {
            return None;
        }
        let (index, t, u, v) = if self.deep {
            self.closest_impl(
                Vec::with_capacity(self.stats.max_depth + 1),
                &prepared,
                t_max,
                &filter,
            )
        } else {
            self.closest_impl(
                StackStack::<UVec2, FIXED_STACK>::default(),
                &prepared,
                t_max,
                &filter,
            )
        }?;
        let [v0, v1, v2] = self.triangles[index];
        let normal = (v1 - v0).cross(v2 - v0);
        Some(Hit {
            t,
            triangle: self.original[index],
            u,
            v,
            front_face: prepared.direction.dot(normal) < 0.0,
            geometric_normal: normal.normalize().into(),
        })
    }

    /// [`Scene::closest_hit`] with every triangle opaque.
    pub fn closest_hit_opaque(&self, ray: &Ray, t_max: f32) -> Option<Hit> {
        self.closest_hit(ray, t_max, accept_all)
    }

    /// Whether any hit with `t` in `[ray.t_min, t_max]` is accepted by `filter`; stops at the
    /// first one. Equal to `closest_hit(ray, t_max, filter).is_some()`, only faster.
    pub fn occluded(&self, ray: &Ray, t_max: f32, filter: impl Fn(u32, f32, f32) -> bool) -> bool {
        let Some(prepared) = ray.prepare() else {
            return false;
        };
        if self.nodes.is_empty() || t_max.is_nan() || t_max < prepared.t_min {
            return false;
        }
        if self.deep {
            self.occluded_impl(
                Vec::with_capacity(self.stats.max_depth + 1),
                &prepared,
                t_max,
                &filter,
            )
        } else {
            self.occluded_impl(
                StackStack::<UVec2, FIXED_STACK>::default(),
                &prepared,
                t_max,
                &filter,
            )
        }
    }

    /// [`Scene::occluded`] with every triangle opaque.
    pub fn occluded_opaque(&self, ray: &Ray, t_max: f32) -> bool {
        self.occluded(ray, t_max, accept_all)
    }

    /// Closest-hit traversal; returns `(leaf-order index, t, u, v)`.
    fn closest_impl<S: FastStack<UVec2>>(
        &self,
        stack: S,
        ray: &PreparedRay,
        t_max: f32,
        filter: &impl Fn(u32, f32, f32) -> bool,
    ) -> Option<(usize, f32, f32, f32)> {
        let mut t_max = t_max;
        let mut best = None;
        let mut state = State::new(stack, ray);
        let mut node;
        obvhs::traverse!(
            self,
            node,
            state,
            intersect_node(node, ray, state.oct_inv4, t_max),
            {
                let i = state.primitive_id as usize;
                if let Some((t, u, v)) = ray.intersect(&self.triangles[i], t_max)
                    && filter(self.original[i], u, v)
                {
                    t_max = t;
                    best = Some((i, t, u, v));
                }
            }
        );
        best
    }

    /// Any-hit traversal that stops at the first accepted hit.
    fn occluded_impl<S: FastStack<UVec2>>(
        &self,
        stack: S,
        ray: &PreparedRay,
        t_max: f32,
        filter: &impl Fn(u32, f32, f32) -> bool,
    ) -> bool {
        let mut state = State::new(stack, ray);
        let mut node;
        let mut hit = false;
        'search: {
            obvhs::traverse!(
                self,
                node,
                state,
                intersect_node(node, ray, state.oct_inv4, t_max),
                {
                    let i = state.primitive_id as usize;
                    if let Some((_, u, v)) = ray.intersect(&self.triangles[i], t_max)
                        && filter(self.original[i], u, v)
                    {
                        hit = true;
                        break 'search;
                    }
                }
            );
        }
        hit
    }

    /// Reference closest hit by testing every triangle (no BVH), with the same intersection
    /// routine; for tests.
    #[cfg(test)]
    pub(crate) fn brute_force_closest(
        &self,
        ray: &Ray,
        t_max: f32,
        filter: impl Fn(u32, f32, f32) -> bool,
    ) -> Option<(u32, f32)> {
        let prepared = ray.prepare()?;
        let mut best: Option<(u32, f32)> = None;
        let mut t_max = t_max;
        for (i, tri) in self.triangles.iter().enumerate() {
            if let Some((t, u, v)) = prepared.intersect(tri, t_max)
                && filter(self.original[i], u, v)
            {
                t_max = t;
                best = Some((self.original[i], t));
            }
        }
        best
    }

    /// Forces the heap-stack traversal path used for very deep trees; for tests.
    #[cfg(test)]
    pub(crate) fn force_heap_stack(&mut self) {
        self.deep = true;
    }

    /// Checks the invariants the queries rely on: every node reachable once, child and leaf
    /// indices in range, every kept triangle referenced, leaf triangles inside their boxes
    /// (without spatial splits), triangles finite with a non-zero normal, depth recorded.
    ///
    /// # Errors
    ///
    /// [`ErrorKind::BrokenInvariant`] naming the first broken invariant.
    pub fn validate(&self) -> Result<(), Error> {
        let broken = |message: String| Err(Error::new(ErrorKind::BrokenInvariant, message));
        if self.triangles.len() != self.original.len() {
            return broken(format!(
                "{} triangles but {} original indices",
                self.triangles.len(),
                self.original.len()
            ));
        }
        if self.nodes.is_empty() != self.triangles.is_empty() {
            return broken("an empty tree must go with an empty triangle list".into());
        }
        let s = &self.stats;
        if s.kept_triangles + s.dropped_degenerate + s.dropped_non_finite != s.input_triangles {
            return broken(format!("triangle counts do not add up: {s:?}"));
        }
        for (i, &[v0, v1, v2]) in self.triangles.iter().enumerate() {
            let finite = v0.is_finite() && v1.is_finite() && v2.is_finite();
            if !finite || (v1 - v0).cross(v2 - v0).normalize_or_zero() == Vec3A::ZERO {
                return broken(format!("leaf triangle {i} is degenerate or not finite"));
            }
            if self.original[i] as usize >= s.input_triangles {
                return broken(format!("leaf triangle {i} maps to a triangle out of range"));
            }
        }
        if self.nodes.is_empty() {
            return Ok(());
        }
        let splits = self.triangles.len() != s.kept_triangles;
        let mut node_seen = vec![false; self.nodes.len()];
        let mut reference_seen = vec![false; self.triangles.len()];
        let mut pending = vec![(0usize, 0usize)];
        let mut deepest = 0;
        while let Some((index, depth)) = pending.pop() {
            if std::mem::replace(&mut node_seen[index], true) {
                return broken(format!("node {index} is reached twice"));
            }
            deepest = deepest.max(depth);
            let node = &self.nodes[index];
            for child in 0..8 {
                if node.imask & (1 << child) != 0 {
                    let c = node.child_node_index(child) as usize;
                    if c >= self.nodes.len() {
                        return broken(format!("node {index} child {child} is out of range"));
                    }
                    pending.push((c, depth + 1));
                } else if !node.is_child_empty(child) {
                    let (start, count) = node.child_primitives(child);
                    let aabb = node.child_aabb(child);
                    for p in start..start + count {
                        let p = p as usize;
                        if p >= self.triangles.len() {
                            return broken(format!("node {index} leaf {child} is out of range"));
                        }
                        reference_seen[p] = true;
                        let tolerance = 1e-4 * (aabb.max - aabb.min).max_element().max(1.0);
                        let inside = self.triangles[p].iter().all(|&v| {
                            v.cmpge(aabb.min - tolerance).all()
                                && v.cmple(aabb.max + tolerance).all()
                        });
                        if !splits && !inside {
                            return broken(format!(
                                "leaf triangle {p} lies outside its box in node {index}"
                            ));
                        }
                    }
                }
            }
        }
        if let Some(i) = node_seen.iter().position(|&seen| !seen) {
            return broken(format!("node {i} is unreachable"));
        }
        if let Some(i) = reference_seen.iter().position(|&seen| !seen) {
            return broken(format!("leaf triangle {i} is in no leaf"));
        }
        let mut covered = vec![false; s.input_triangles];
        for &o in &self.original {
            covered[o as usize] = true;
        }
        if covered.iter().filter(|&&c| c).count() != s.kept_triangles {
            return broken("some kept triangle is missing from the tree".into());
        }
        if deepest != s.max_depth || self.deep != (deepest + 1 >= FIXED_STACK) {
            return broken(format!(
                "recorded depth {} (deep = {}) but the tree is {deepest} deep",
                s.max_depth, self.deep
            ));
        }
        Ok(())
    }
}

/// A filter that accepts every hit (all triangles opaque).
pub fn accept_all(_triangle: u32, _u: f32, _v: f32) -> bool {
    true
}

const _: () = {
    const fn assert_send_sync<T: Send + Sync>() {}
    assert_send_sync::<Scene>();
};

#[cfg(test)]
mod build_tests {
    use super::*;

    /// Inner-node SAH of a binary tree: the sum of the inner nodes' half areas over the root's
    /// (the expected number of inner nodes a random line through the root box visits).
    fn inner_sah(bvh2: &Bvh2) -> f64 {
        let root = f64::from(bvh2.nodes[0].aabb().half_area());
        let mut sum = 0.0;
        let mut pending = vec![0usize];
        while let Some(i) = pending.pop() {
            let node = &bvh2.nodes[i];
            if !node.is_leaf() {
                sum += f64::from(node.aabb().half_area()) / root;
                pending.extend([node.first_index as usize, node.first_index as usize + 1]);
            }
        }
        sum
    }

    /// The two triangles of each cell of an `n x n` grid over the unit square at height `z`.
    fn grid(n: u32, z: f32) -> Vec<Triangle> {
        let p = |a: u32, b: u32| Vec3A::new(a as f32 / n as f32, b as f32 / n as f32, z);
        let mut out = Vec::new();
        for j in 0..n {
            for i in 0..n {
                out.push(Triangle {
                    v0: p(i, j),
                    v1: p(i + 1, j),
                    v2: p(i, j + 1),
                });
                out.push(Triangle {
                    v0: p(i + 1, j),
                    v1: p(i + 1, j + 1),
                    v2: p(i, j + 1),
                });
            }
        }
        out
    }

    /// Issue 13: triangles lying exactly in the upper face of the scene's box must not be
    /// sorted among those of the lower face. Two 64 x 64 grids over the unit square, at z = 0
    /// and z = 1 (the upper face). A good tree separates the grids at its root (half area 3)
    /// and under it is two trees of one grid each (half area 1): its inner SAH is
    /// `1 + 2 S / 3`, with `S` the SAH of the tree over one grid alone. Every preset stays
    /// within 1.1x of that (it is 9.7 against 9.7 when this was written); with obvhs's Morton
    /// codes wrapping at the bound it was 171, the parents of the leaves pairing triangles of
    /// the two grids a unit apart.
    #[test]
    fn issue_13_triangles_on_the_upper_bound_keep_the_tree_tight() {
        for (name, quality) in BuildQuality::all() {
            let mut both = grid(64, 0.0);
            both.extend(grid(64, 1.0));
            let got = inner_sah(&build_bvh2(&both, &quality.params()));
            let one = inner_sah(&build_bvh2(&grid(64, 0.0), &quality.params()));
            let ideal = 1.0 + 2.0 * one / 3.0;
            assert!(
                got < 1.1 * ideal,
                "{name}: SAH {got:.1} over two grids, {ideal:.1} from one grid's tree"
            );
        }
    }

    /// The padded Morton bounds contain the input bounds and raise every maximum, also where
    /// the extent is zero (a flat scene) and where `1e-5` of the extent is below one ulp.
    #[test]
    fn morton_bounds_raise_the_maximum() {
        let boxes = [
            Aabb::new(Vec3A::new(0.0, 5.0, 1e6), Vec3A::new(1.0, 5.0, 1e6 + 1.0)),
            Aabb::new(Vec3A::new(-1.0, 5.0, 1e6), Vec3A::new(0.5, 5.0, 1e6)),
        ];
        let total = morton_bounds(boxes.into_iter());
        assert_eq!(total.min, Vec3A::new(-1.0, 5.0, 1e6));
        assert!(
            total.max.cmpgt(Vec3A::new(1.0, 5.0, 1e6 + 1.0)).all(),
            "{total:?}"
        );
    }
}
