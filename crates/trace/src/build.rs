//! The tree: obvhs's PLOC binary tree (with spatial pre-splits and reinsertion, by preset),
//! collapsed into the 8-wide layout of [`crate::wide`] by obvhs's CWBVH conversion; the build
//! presets ([`BuildQuality`]) and what a build kept ([`BuildStats`]). [`crate::Scene::build`]
//! filters the triangles and puts them in leaf order; the traversal is in `scene`.

use glam::Vec3A;
use obvhs::{
    BvhBuildParams,
    aabb::Aabb,
    bvh2::{Bvh2, node::Bvh2Node, reinsertion::ReinsertionOptimizer},
    cwbvh::bvh2_to_cwbvh::bvh2_to_cwbvh,
    ploc::{PlocBuilder, PlocSearchDistance},
    splits::split_aabbs_preset,
    triangle::Triangle,
};

use crate::wide::from_cwbvh;

/// How much effort the BVH build spends, as obvhs build parameters.
///
/// Measured on the 584k-triangle benchmark room (`QUALITY.md`, CPU time on a loaded machine):
/// `fastest` builds in 0.47 s and traces 0.59 Mrays/s closest hit (1.35 occluded), `balanced`
/// 0.53 s and 0.68 (1.51), `best` 0.93 s and 0.71 (1.38). There `balanced` and `best` give
/// nearly the same tree (13.6 and 13.7 node visits per closest-hit ray); `best` stays the
/// default because only it pre-splits large triangles, which a room without them does not show.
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

/// The binary tree of [`build_bvh2`] collapsed into the 8-wide layout by obvhs's CWBVH
/// conversion (with exact node boxes, [`crate::wide`]).
pub(crate) fn build_wide(tris: &[Triangle], params: &BvhBuildParams) -> crate::wide::Wide {
    let bvh2 = build_bvh2(tris, params);
    let cw = bvh2_to_cwbvh(&bvh2, params.max_prims_per_leaf.clamp(1, 3), true, true);
    from_cwbvh(&cw, tris)
}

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
