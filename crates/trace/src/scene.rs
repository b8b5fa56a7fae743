//! The scene: triangles in leaf order plus an 8-wide BVH with `f32` child boxes over them
//! ([`crate::wide`]), obvhs's PLOC binary tree collapsed by obvhs's CWBVH conversion.
//!
//! # Data layout
//!
//! ```text
//!   nodes:      [Node8]   256 bytes each: 8 child boxes in planes of 8 f32, children, counts
//!   vertices:   [f32]     36 bytes a triangle, in leaf order (a leaf is a run of 1..=3): the
//!                         leaf of `count` triangles from triangle `first` is nine rows of
//!                         `count` floats at 9 first, row 3 vertex + axis, lane = triangle;
//!                         then 3 floats of padding
//!   original:   [u32]     original[i] = input index of leaf-order triangle i
//! ```
//!
//! # Traversal
//!
//! One loop over a fixed-size stack (a heap one for trees too deep for it) whose entries carry
//! their child's entry distance, so a subtree popped after a closer hit is skipped; the node test
//! of [`crate::simd`] over all eight children at once (AVX where the CPU has it, its scalar twin
//! elsewhere); the children hit pushed far to near, so the nearest is visited first; a leaf's
//! triangles tested together, one SSE lane each, with the watertight test of
//! [`crate::intersect`] (the leaf test of [`crate::simd`]). Occlusion queries push without
//! sorting and stop at the first accepted hit.
//!
//! Between hits at exactly the same distance the lowest input triangle index wins, so a query's
//! answer is a function of the triangles and the ray alone, not of the tree or the order of
//! traversal.
//!
//! Measured on `RoomScene::benchmark()` (576,664 triangles kept, the 100k incoherent GI rays and
//! 100k shadow rays of the throughput example, `best` preset; `QUALITY.md`): 13.7 node visits and
//! 6.0 triangle tests per closest-hit ray, 10.6 and 3.5 per shadow ray (a leaf's triangles are
//! all tested, even past the one that occludes), with SAH costs of 25.0 (nodes) and 14.2
//! (triangles). There the time goes mostly to waiting for memory: before the leaf test, a
//! profile put about 30% of the traversal on the first use of a node's planes and 25% on the
//! first use of a leaf's vertices (58k nodes of 256 bytes and 21 MB of triangles, against a 32
//! MB L3 shared with everything else), and the leaf test with the stack of `crate::stack` moved
//! single cells there by -15 to +24% (`BENCH.md`). A scene whose tree fits in the cache gains
//! more: on the 2CylinderEngine (110k triangles), where about a third of the traversal's
//! samples were in the leaf loop, the two took 4 to 12% off the whole preview's wall time
//! (`crates/atlas/PACKING.md`, a build with a small re-stitch change besides).
//!
//! # Why this representation?
//!
//! Copying triangles into leaf order makes the leaf loop read memory sequentially at the cost of
//! one `u32` per triangle to map back. Keeping the vertices rather than precomputed edge data is
//! what the watertight test needs: it shears the vertices per ray. They are stored packed, 36
//! bytes a triangle (the traversal waits on memory more than it computes: packed `[Vec3; 3]`
//! instead of `[Vec3A; 3]` made closest hits about 7% faster), and transposed within each leaf
//! so that a row is one load of all the leaf's triangles (the same 36 bytes a triangle: rows of
//! `count` floats, not of four). Why obvhs's CWBVH nodes are not traversed any more:
//! [`crate::wide`].
//!
//! # References
//!
//! - D. Meister, J. Bittner, "Parallel Locally-Ordered Clustering for Bounding Volume Hierarchy
//!   Construction", IEEE TVCG 2018 (obvhs's builder).
//! - T. Ize, "Robust BVH Ray Traversal", JCGT 2(2), 2013.

use std::mem::MaybeUninit;

use glam::{Vec3, Vec3A};
use obvhs::triangle::Triangle;

use crate::build::{BuildQuality, BuildStats, build_wide};
use crate::{
    Error, ErrorKind, Hit, Ray,
    intersect::PreparedRay,
    simd::{self, Kernel, LEAF_PADDING, LeafHits, NodeRay, test_node},
    stack::{Entry, Stack},
    wide::{EMPTY, MAX_LEAF, Node8, WIDTH},
};

/// Entries of the fixed traversal stack: a tree of depth `D` needs at most `7 (D + 1) + 1` (each
/// node visited pushes at most 7 more children than it pops), so this serves trees up to depth 17
/// (the benchmark room's is 9 or 10, by preset).
/// Deeper trees are traversed with a heap stack of the size they need.
const FIXED_STACK: usize = 128;

/// Stack entries a tree of `max_depth` needs.
const fn stack_len(max_depth: usize) -> usize {
    (WIDTH - 1) * (max_depth + 1) + 1
}

/// Triangles with a BVH, ready for ray queries. `Send + Sync`: share one scene between threads.
///
/// Built from world-space triangles `[v0, v1, v2]`; the counter-clockwise side (the side that
/// `(v1 - v0) x (v2 - v0)` points to) is the front face. Hits report the triangle's index in the
/// input slice. Degenerate and non-finite triangles are dropped at build (see [`BuildStats`]), so
/// traversal never sees NaN; an empty scene is valid and every ray misses it.
#[derive(Clone, Debug)]
pub struct Scene {
    /// Wide BVH nodes, root first; empty for an empty scene.
    nodes: Vec<Node8>,
    /// Triangles in leaf order, each leaf's transposed into rows (module doc), then
    /// [`LEAF_PADDING`] floats; empty for an empty scene.
    vertices: Vec<f32>,
    /// Input index of each leaf-order triangle.
    original: Vec<u32>,
    /// Bounds of the kept triangles (`min > max` when empty).
    bounds: (Vec3, Vec3),
    /// Whether the binary tree used spatial splits (a leaf box may then cut its triangles).
    splits: bool,
    /// Which node test this CPU runs.
    kernel: Kernel,
    /// Whether the tree is too deep for the fixed traversal stack.
    deep: bool,
    stats: BuildStats,
}

/// The SAH cost of a scene's wide tree: expected node visits and triangle tests of a random
/// line through the root box (surface-area heuristic, each node's and leaf's box area over the
/// root's).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SahCost {
    /// Sum over the wide nodes of their box's area relative to the root's.
    pub nodes: f64,
    /// Sum over the leaves of their area relative to the root's, times their triangles.
    pub triangles: f64,
}

/// Work done by queries, counted by [`Scene::traversal_cost`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TraversalCost {
    /// Rays traced.
    pub rays: u64,
    /// Wide nodes whose eight children were tested.
    pub node_visits: u64,
    /// Ray/triangle tests.
    pub triangle_tests: u64,
}

/// The closest hit so far: triangle `lane` of the leaf of `count` from triangle `first`.
#[derive(Clone, Copy, Debug)]
struct Closest {
    first: usize,
    count: usize,
    lane: usize,
    t: f32,
    u: f32,
    v: f32,
}

/// The counters of a query; `COUNT = false` compiles them away.
#[derive(Default)]
struct Counters<const COUNT: bool> {
    nodes: u64,
    triangles: u64,
}

impl<const COUNT: bool> Counters<COUNT> {
    #[inline(always)]
    fn node(&mut self) {
        if COUNT {
            self.nodes += 1;
        }
    }

    #[inline(always)]
    fn triangles(&mut self, count: usize) {
        if COUNT {
            self.triangles += count as u64;
        }
    }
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
        let kernel = Kernel::detect();
        if kept.is_empty() {
            return Ok(Self {
                nodes: Vec::new(),
                vertices: Vec::new(),
                original: Vec::new(),
                bounds,
                splits: false,
                kernel,
                deep: false,
                stats,
            });
        }
        let wide = build_wide(&kept, &quality.params());
        let ordered: Vec<[Vec3; 3]> = wide
            .primitives
            .iter()
            .map(|&i| {
                let t = &kept[i as usize];
                [t.v0, t.v1, t.v2].map(Vec3::from)
            })
            .collect();
        let original: Vec<u32> = wide
            .primitives
            .iter()
            .map(|&i| kept_index[i as usize])
            .collect();
        stats.nodes = wide.nodes.len();
        stats.references = ordered.len();
        stats.max_depth = wide.max_depth;
        let mut vertices = vec![0.0; 9 * ordered.len() + LEAF_PADDING];
        for (first, count) in leaves(&wide.nodes) {
            simd::write_leaf(&mut vertices[9 * first..], &ordered[first..first + count]);
        }
        Ok(Self {
            deep: stack_len(stats.max_depth) > FIXED_STACK,
            nodes: wide.nodes,
            vertices,
            original,
            bounds,
            splits: quality.params().pre_split,
            kernel,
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
        self.original.is_empty()
    }

    /// Axis-aligned bounds `(min, max)` of the kept triangles; `None` for an empty scene.
    pub fn bounds(&self) -> Option<(Vec3, Vec3)> {
        (!self.is_empty()).then_some(self.bounds)
    }

    /// The closest hit with `t` in `[ray.t_min, t_max]` that `filter` accepts.
    ///
    /// `filter(triangle, u, v)` is called for candidate hits nearer than the best so far (or as
    /// near, with a lower triangle index), with the input triangle index and the barycentrics of
    /// vertices 1 and 2; returning `false` makes the triangle invisible at that point (alpha
    /// masks). Of several hits at the same distance the lowest triangle index is reported.
    /// Invalid rays (see [`Ray::validate`]) and a `t_max` below `t_min` or NaN give `None`.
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
        let mut counters = Counters::<false>::default();
        let hit = self.closest_dispatch(&prepared, t_max, &filter, &mut counters)?;
        let [v0, v1, v2] = self.triangle(hit.first, hit.count, hit.lane);
        let normal = (v1 - v0).cross(v2 - v0);
        Some(Hit {
            t: hit.t,
            triangle: self.original[hit.first + hit.lane],
            u: hit.u,
            v: hit.v,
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
        let mut counters = Counters::<false>::default();
        self.occluded_dispatch(&prepared, t_max, &filter, &mut counters)
    }

    /// [`Scene::occluded`] with every triangle opaque.
    pub fn occluded_opaque(&self, ray: &Ray, t_max: f32) -> bool {
        self.occluded(ray, t_max, accept_all)
    }

    /// Counts the node visits and triangle tests of opaque closest-hit queries (`occluded =
    /// false`) or occlusion queries of `rays` up to `t_max`: the load-independent measure of the
    /// tree and the traversal that `QUALITY.md` reports.
    pub fn traversal_cost(&self, rays: &[Ray], t_max: f32, occluded: bool) -> TraversalCost {
        let mut counters = Counters::<true>::default();
        let mut traced = 0;
        for ray in rays {
            let Some(prepared) = ray.prepare() else {
                continue;
            };
            if self.nodes.is_empty() || t_max.is_nan() || t_max < prepared.t_min {
                continue;
            }
            traced += 1;
            if occluded {
                self.occluded_dispatch(&prepared, t_max, &accept_all, &mut counters);
            } else {
                self.closest_dispatch(&prepared, t_max, &accept_all, &mut counters);
            }
        }
        TraversalCost {
            rays: traced,
            node_visits: counters.nodes,
            triangle_tests: counters.triangles,
        }
    }

    /// The SAH cost of the wide tree ([`SahCost`]); zero for an empty scene.
    pub fn sah_cost(&self) -> SahCost {
        let mut cost = SahCost::default();
        let Some((lo, hi)) = self.bounds() else {
            return cost;
        };
        let half_area = |lo: [f32; 3], hi: [f32; 3]| {
            let d = [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]].map(f64::from);
            d[0] * d[1] + d[1] * d[2] + d[2] * d[0]
        };
        let root = half_area(lo.to_array(), hi.to_array());
        if root <= 0.0 {
            return cost;
        }
        cost.nodes = 1.0;
        for node in &self.nodes {
            for lane in 0..WIDTH {
                let (lo, hi) = node.lane_box(lane);
                match node.count[lane] {
                    EMPTY => {}
                    0 => cost.nodes += half_area(lo, hi) / root,
                    n => cost.triangles += f64::from(n) * half_area(lo, hi) / root,
                }
            }
        }
        cost
    }

    /// Triangle `lane` of the leaf of `count` triangles from `first`, in the form the
    /// per-triangle test takes.
    #[inline(always)]
    fn triangle(&self, first: usize, count: usize, lane: usize) -> [Vec3A; 3] {
        simd::leaf_triangle(&self.vertices[9 * first..], count, lane)
    }

    /// The leaf test of the leaf of `count` triangles from `first` (`crate::simd`), its
    /// `exact` lanes decided by the per-triangle test.
    #[inline(always)]
    fn test_leaf(
        &self,
        kernel: Kernel,
        ray: &PreparedRay,
        first: usize,
        count: usize,
        t_max: f32,
    ) -> LeafHits {
        let rows = &self.vertices[9 * first..9 * (first + count) + LEAF_PADDING];
        let mut hits = simd::test_leaf(kernel, rows, count, ray, t_max);
        for lane in simd::lanes(hits.exact) {
            if let Some((t, b1, b2)) = ray.intersect(&self.triangle(first, count, lane), t_max) {
                hits.hit |= 1 << lane;
                hits.t[lane] = t;
                hits.b1[lane] = b1;
                hits.b2[lane] = b2;
            }
        }
        hits
    }

    /// Runs the closest-hit traversal with the node test of this CPU, on a fixed or heap stack.
    #[inline(always)]
    fn closest_dispatch<const COUNT: bool>(
        &self,
        ray: &PreparedRay,
        t_max: f32,
        filter: &impl Fn(u32, f32, f32) -> bool,
        counters: &mut Counters<COUNT>,
    ) -> Option<Closest> {
        let node_ray = NodeRay::new(ray);
        let mut fixed = [const { MaybeUninit::uninit() }; FIXED_STACK];
        let mut heap = Vec::new();
        let stack = Stack::new(if self.deep {
            heap.resize_with(stack_len(self.stats.max_depth), MaybeUninit::uninit);
            &mut heap[..]
        } else {
            &mut fixed[..]
        });
        simd::dispatch(
            self.kernel,
            #[inline(always)]
            |kernel| self.closest_impl(kernel, stack, ray, &node_ray, t_max, filter, counters),
        )
    }

    /// Closest-hit traversal (module doc).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn closest_impl<const COUNT: bool>(
        &self,
        kernel: Kernel,
        mut stack: Stack,
        ray: &PreparedRay,
        node_ray: &NodeRay,
        mut t_max: f32,
        filter: &impl Fn(u32, f32, f32) -> bool,
        counters: &mut Counters<COUNT>,
    ) -> Option<Closest> {
        let mut best: Option<Closest> = None;
        let mut best_original = u32::MAX;
        let mut t_near = [0.0f32; WIDTH];
        let mut current = Entry::default();
        loop {
            if current.count == 0 {
                let node = &self.nodes[current.child as usize];
                counters.node();
                let mut mask = test_node(kernel, node, node_ray, t_max, &mut t_near);
                if mask != 0 {
                    let entry = |i: usize| Entry {
                        t: t_near[i],
                        child: node.child[i],
                        count: u32::from(node.count[i]),
                    };
                    if mask & (mask - 1) == 0 {
                        current = entry(mask.trailing_zeros() as usize);
                        continue;
                    }
                    // Push in decreasing distance (insertion into the run pushed here), then
                    // continue with the nearest, which is on top.
                    let base = stack.len();
                    while mask != 0 {
                        let e = entry(mask.trailing_zeros() as usize);
                        mask &= mask - 1;
                        if e.count == 0 {
                            simd::prefetch_node(&self.nodes[e.child as usize]);
                        }
                        stack.insert_sorted(base, e);
                    }
                    if let Some(nearest) = stack.pop() {
                        current = nearest;
                    }
                    continue;
                }
            } else {
                let (first, count) = (current.child as usize, current.count as usize);
                counters.triangles(count);
                let hits = self.test_leaf(kernel, ray, first, count, t_max);
                for lane in simd::lanes(hits.hit) {
                    // The lanes were tested against the `t_max` the leaf was entered with; a
                    // hit in an earlier lane may have lowered it since (taken one triangle
                    // after the other, as the per-triangle test would).
                    let (t, u, v) = (hits.t[lane], hits.b1[lane], hits.b2[lane]);
                    if t > t_max {
                        continue;
                    }
                    let original = self.original[first + lane];
                    if (best.is_none() || t < t_max || original < best_original)
                        && filter(original, u, v)
                    {
                        t_max = t;
                        best = Some(Closest {
                            first,
                            count,
                            lane,
                            t,
                            u,
                            v,
                        });
                        best_original = original;
                    }
                }
            }
            // Pop the nearest pending child that can still hold a hit within t_max.
            loop {
                let Some(e) = stack.pop() else {
                    return best;
                };
                if e.t <= t_max {
                    current = e;
                    break;
                }
            }
        }
    }

    /// Runs the occlusion traversal with the node test of this CPU, on a fixed or heap stack.
    #[inline(always)]
    fn occluded_dispatch<const COUNT: bool>(
        &self,
        ray: &PreparedRay,
        t_max: f32,
        filter: &impl Fn(u32, f32, f32) -> bool,
        counters: &mut Counters<COUNT>,
    ) -> bool {
        let node_ray = NodeRay::new(ray);
        let mut fixed = [const { MaybeUninit::uninit() }; FIXED_STACK];
        let mut heap = Vec::new();
        let stack = Stack::new(if self.deep {
            heap.resize_with(stack_len(self.stats.max_depth), MaybeUninit::uninit);
            &mut heap[..]
        } else {
            &mut fixed[..]
        });
        simd::dispatch(
            self.kernel,
            #[inline(always)]
            |kernel| self.occluded_impl(kernel, stack, ray, &node_ray, t_max, filter, counters),
        )
    }

    /// Any-hit traversal that stops at the first accepted hit; children are pushed in lane
    /// order, unsorted (any hit will do).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn occluded_impl<const COUNT: bool>(
        &self,
        kernel: Kernel,
        mut stack: Stack,
        ray: &PreparedRay,
        node_ray: &NodeRay,
        t_max: f32,
        filter: &impl Fn(u32, f32, f32) -> bool,
        counters: &mut Counters<COUNT>,
    ) -> bool {
        let mut t_near = [0.0f32; WIDTH];
        let mut current = Entry::default();
        loop {
            if current.count == 0 {
                let node = &self.nodes[current.child as usize];
                counters.node();
                let mut mask = test_node(kernel, node, node_ray, t_max, &mut t_near);
                while mask != 0 {
                    let i = mask.trailing_zeros() as usize;
                    mask &= mask - 1;
                    let e = Entry {
                        t: t_near[i],
                        child: node.child[i],
                        count: u32::from(node.count[i]),
                    };
                    if e.count == 0 {
                        simd::prefetch_node(&self.nodes[e.child as usize]);
                    }
                    stack.push(e);
                }
            } else {
                let (first, count) = (current.child as usize, current.count as usize);
                counters.triangles(count);
                let hits = self.test_leaf(kernel, ray, first, count, t_max);
                for lane in simd::lanes(hits.hit) {
                    if filter(self.original[first + lane], hits.b1[lane], hits.b2[lane]) {
                        return true;
                    }
                }
            }
            match stack.pop() {
                Some(e) => current = e,
                None => return false,
            }
        }
    }

    /// Reference closest hit by testing every triangle (no BVH), with the same intersection
    /// routine and the same rule for ties (lowest input index); for tests.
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
        for (first, count) in leaves(&self.nodes) {
            for lane in 0..count {
                let original = self.original[first + lane];
                if let Some((t, u, v)) =
                    prepared.intersect(&self.triangle(first, count, lane), t_max)
                    && best.is_none_or(|(b, bt)| t < bt || original < b)
                    && filter(original, u, v)
                {
                    t_max = t;
                    best = Some((original, t));
                }
            }
        }
        best
    }

    /// Forces the heap-stack traversal path used for very deep trees; for tests.
    #[cfg(test)]
    pub(crate) fn force_heap_stack(&mut self) {
        self.deep = true;
    }

    /// Forces the scalar node test; for tests.
    #[cfg(test)]
    pub(crate) fn force_scalar(&mut self) {
        self.kernel = Kernel::scalar();
    }

    /// Checks the invariants the queries rely on: every node reachable once, child and leaf
    /// indices in range, leaves of 1 to 3 triangles that together cover the triangle array once,
    /// unused lanes empty, child boxes inside their parent's lane box and leaf triangles inside
    /// theirs (without spatial splits), triangles finite with a non-zero normal, depth recorded.
    ///
    /// # Errors
    ///
    /// [`ErrorKind::BrokenInvariant`] naming the first broken invariant.
    pub fn validate(&self) -> Result<(), Error> {
        let broken = |message: String| Err(Error::new(ErrorKind::BrokenInvariant, message));
        let n = self.original.len();
        let floats = if n == 0 { 0 } else { 9 * n + LEAF_PADDING };
        if self.vertices.len() != floats {
            return broken(format!(
                "{} vertex floats for {n} triangles (expected {floats})",
                self.vertices.len()
            ));
        }
        if self.nodes.is_empty() != self.original.is_empty() {
            return broken("an empty tree must go with an empty triangle list".into());
        }
        let s = &self.stats;
        if s.kept_triangles + s.dropped_degenerate + s.dropped_non_finite != s.input_triangles {
            return broken(format!("triangle counts do not add up: {s:?}"));
        }
        if let Some(i) = self
            .original
            .iter()
            .position(|&o| o as usize >= s.input_triangles)
        {
            return broken(format!("leaf triangle {i} maps to a triangle out of range"));
        }
        if self.nodes.is_empty() {
            return Ok(());
        }
        let inside = |lo: [f32; 3], hi: [f32; 3], outer: &([f32; 3], [f32; 3])| {
            (0..3).all(|a| lo[a] >= outer.0[a] && hi[a] <= outer.1[a])
        };
        let mut node_seen = vec![false; self.nodes.len()];
        let mut reference_seen = vec![false; n];
        let everything = ([f32::NEG_INFINITY; 3], [f32::INFINITY; 3]);
        let mut pending = vec![(0usize, 0usize, everything)];
        let mut deepest = 0;
        while let Some((index, depth, outer)) = pending.pop() {
            if std::mem::replace(&mut node_seen[index], true) {
                return broken(format!("node {index} is reached twice"));
            }
            deepest = deepest.max(depth);
            let node = &self.nodes[index];
            for lane in 0..WIDTH {
                let (lo, hi) = node.lane_box(lane);
                let count = node.count[lane];
                if count == EMPTY {
                    if lo != [f32::INFINITY; 3] || hi != [f32::NEG_INFINITY; 3] {
                        return broken(format!("node {index} lane {lane} is unused but has a box"));
                    }
                    continue;
                }
                if !(0..3).all(|a| lo[a] <= hi[a] && lo[a].is_finite() && hi[a].is_finite()) {
                    return broken(format!("node {index} lane {lane} has no finite box"));
                }
                if !inside(lo, hi, &outer) {
                    return broken(format!("node {index} lane {lane} sticks out of its parent"));
                }
                let child = node.child[lane] as usize;
                if count == 0 {
                    if child >= self.nodes.len() {
                        return broken(format!("node {index} lane {lane} is out of range"));
                    }
                    pending.push((child, depth + 1, (lo, hi)));
                    continue;
                }
                let count = count as usize;
                if count > MAX_LEAF || child + count > n {
                    return broken(format!("node {index} lane {lane}: bad leaf of {count}"));
                }
                for k in 0..count {
                    let p = child + k;
                    if std::mem::replace(&mut reference_seen[p], true) {
                        return broken(format!("leaf triangle {p} is in two leaves"));
                    }
                    let t @ [v0, v1, v2] = self.triangle(child, count, k);
                    let finite = v0.is_finite() && v1.is_finite() && v2.is_finite();
                    if !finite || (v1 - v0).cross(v2 - v0).normalize_or_zero() == Vec3A::ZERO {
                        return broken(format!("leaf triangle {p} is degenerate or not finite"));
                    }
                    let within = t
                        .iter()
                        .all(|v| inside(v.to_array(), v.to_array(), &(lo, hi)));
                    if !self.splits && !within {
                        return broken(format!(
                            "leaf triangle {p} lies outside its box in node {index}"
                        ));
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
        if deepest != s.max_depth || self.deep != (stack_len(deepest) > FIXED_STACK) {
            return broken(format!(
                "recorded depth {} (deep = {}) but the tree is {deepest} deep",
                s.max_depth, self.deep
            ));
        }
        Ok(())
    }
}

/// The leaves `(first triangle, count)` of the wide tree `nodes`, in triangle order.
fn leaves(nodes: &[Node8]) -> Vec<(usize, usize)> {
    let mut leaves: Vec<(usize, usize)> = nodes
        .iter()
        .flat_map(|node| {
            (0..WIDTH)
                .filter(|&lane| !matches!(node.count[lane], 0 | EMPTY))
                .map(|lane| (node.child[lane] as usize, usize::from(node.count[lane])))
        })
        .collect();
    leaves.sort_unstable();
    leaves
}

/// A filter that accepts every hit (all triangles opaque).
pub fn accept_all(_triangle: u32, _u: f32, _v: f32) -> bool {
    true
}

const _: () = {
    const fn assert_send_sync<T: Send + Sync>() {}
    assert_send_sync::<Scene>();
};
