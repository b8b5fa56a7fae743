//! The 8-wide BVH with uncompressed `f32` child boxes that the queries traverse, collapsed from
//! obvhs's binary tree.
//!
//! # Data layout
//!
//! ```text
//!   Node8 (256 bytes, 64-byte aligned, four cache lines):
//!     bounds[6][8]  f32   per plane, per child lane: min x, max x, min y, max y, min z, max z
//!     child[8]      u32   inner child: index of its Node8; leaf: index of its first triangle
//!     count[8]      u8    0: inner child; 1..=MAX_LEAF: leaf of that many triangles;
//!                         EMPTY: unused lane (bounds min = +inf, max = -inf)
//!     (24 bytes of padding)
//! ```
//!
//! The node test of [`crate::simd`] reads one plane of all eight lanes as one 256-bit load. Leaf
//! triangles are contiguous in the scene's triangle array, in depth-first order of the tree.
//!
//! # Collapse
//!
//! Each wide node starts from one binary node and opens, while it has fewer than 8 lanes, the
//! lane whose box has the largest surface area among those that are inner nodes not kept as
//! leaves (the usual greedy collapse; Embree's BVH8 builder opens its binary SAH splits the same
//! way). A binary subtree of at most `max_leaf` triangles becomes one leaf when its SAH cost as
//! a leaf, `C_tri n`, is no more than its cost as a tree,
//! `C_node + (A_l cost_l + A_r cost_r) / A`, with `C_node = 2`, `C_tri = 1`: a node visit costs
//! more than a triangle test because it is mostly a wait for four cache lines. On the benchmark
//! room (best preset) that gives 66k nodes instead of 96k with `C_node = 1`, and 5 to 12% more
//! rays per second in four alternating rounds, closest and occluded, for a few more triangle
//! tests; `C_node = 4` (every subtree of at most 4 triangles a leaf, 54k nodes) was no better.
//!
//! # Why this representation?
//!
//! obvhs's CWBVH stores child boxes as 8-bit offsets in a parent frame (80-byte nodes): made for
//! GPUs, where bandwidth is scarce. On a CPU the 48 `u8 -> f32` conversions of each node cost
//! more than the 3.2x larger node's memory traffic (issue 13: 276 instructions per visited
//! CWBVH node against Embree's 110). Uncompressed boxes in planes of eight make the test of all
//! children a dozen AVX instructions.
//!
//! # References
//!
//! - I. Wald, C. Benthin, S. Boulos, "Getting rid of packets: efficient SIMD single-ray
//!   traversal using multi-branching BVHs", IEEE RT 2008.
//! - I. Wald et al., "Embree: A Kernel Framework for Efficient CPU Ray Tracing", ACM TOG 33(4),
//!   2014.

use obvhs::{aabb::Aabb, bvh2::Bvh2};

/// Most triangles in one leaf.
pub(crate) const MAX_LEAF: usize = 4;
/// `count` of an unused lane.
pub(crate) const EMPTY: u8 = u8::MAX;
/// Lanes per node.
pub(crate) const WIDTH: usize = 8;

/// One node of the 8-wide BVH; the layout is in the module doc.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
pub(crate) struct Node8 {
    /// `bounds[2 * axis]` = child minima along `axis`, `bounds[2 * axis + 1]` = maxima.
    pub bounds: [[f32; WIDTH]; 6],
    /// Inner child: node index. Leaf: first triangle.
    pub child: [u32; WIDTH],
    /// 0: inner child; `1..=MAX_LEAF`: leaf; [`EMPTY`]: unused.
    pub count: [u8; WIDTH],
}

const _: () = assert!(std::mem::size_of::<Node8>() == 256 && std::mem::align_of::<Node8>() == 64);

impl Node8 {
    /// A node with every lane unused.
    const fn empty() -> Self {
        Self {
            bounds: [
                [f32::INFINITY; WIDTH],
                [f32::NEG_INFINITY; WIDTH],
                [f32::INFINITY; WIDTH],
                [f32::NEG_INFINITY; WIDTH],
                [f32::INFINITY; WIDTH],
                [f32::NEG_INFINITY; WIDTH],
            ],
            child: [0; WIDTH],
            count: [EMPTY; WIDTH],
        }
    }

    /// The box of lane `i`.
    pub fn lane_box(&self, i: usize) -> ([f32; 3], [f32; 3]) {
        let b = &self.bounds;
        ([b[0][i], b[2][i], b[4][i]], [b[1][i], b[3][i], b[5][i]])
    }

    fn set_lane(&mut self, i: usize, aabb: &Aabb, child: u32, count: u8) {
        for axis in 0..3 {
            self.bounds[2 * axis][i] = aabb.min[axis];
            self.bounds[2 * axis + 1][i] = aabb.max[axis];
        }
        self.child[i] = child;
        self.count[i] = count;
    }
}

/// The wide tree: nodes (root first) and, for each leaf triangle slot, the index into the
/// primitives the binary tree was built over.
pub(crate) struct Wide {
    pub nodes: Vec<Node8>,
    pub primitives: Vec<u32>,
    /// Depth of the deepest node (the root is 0).
    pub max_depth: usize,
}

/// `C_node` and `C_tri` of the collapse's leaf decision.
const NODE_COST: f32 = 2.0;
const TRIANGLE_COST: f32 = 1.0;

struct Collapser<'a> {
    bvh2: &'a Bvh2,
    /// Per binary node: triangles below it.
    count: Vec<u32>,
    /// Per binary node: whether it becomes one leaf.
    leaf: Vec<bool>,
    out: Wide,
}

impl Collapser<'_> {
    /// Fills `count` and `leaf` bottom up (children are stored after their parents in PLOC's
    /// output, but reinsertion breaks that order, so this walks an explicit post-order).
    fn decide(&mut self, max_leaf: usize) {
        let nodes = &self.bvh2.nodes;
        let mut cost = vec![0.0f32; nodes.len()];
        let mut order = Vec::with_capacity(nodes.len());
        let mut pending = vec![0usize];
        while let Some(i) = pending.pop() {
            order.push(i);
            if !nodes[i].is_leaf() {
                let first = nodes[i].first_index as usize;
                pending.extend([first, first + 1]);
            }
        }
        for &i in order.iter().rev() {
            let node = &nodes[i];
            if node.is_leaf() {
                self.count[i] = node.prim_count;
                cost[i] = TRIANGLE_COST * node.prim_count as f32;
                self.leaf[i] = true;
                continue;
            }
            let (l, r) = (node.first_index as usize, node.first_index as usize + 1);
            self.count[i] = self.count[l] + self.count[r];
            let area = node.aabb().half_area();
            let tree = if area > 0.0 {
                NODE_COST
                    + (nodes[l].aabb().half_area() * cost[l]
                        + nodes[r].aabb().half_area() * cost[r])
                        / area
            } else {
                NODE_COST + cost[l] + cost[r]
            };
            let as_leaf = TRIANGLE_COST * self.count[i] as f32;
            self.leaf[i] = self.count[i] as usize <= max_leaf && as_leaf <= tree;
            cost[i] = if self.leaf[i] { as_leaf } else { tree };
        }
    }

    /// Appends the primitives below binary node `i` to the output, depth first.
    fn gather(&mut self, i: usize) {
        let mut pending = vec![i];
        while let Some(i) = pending.pop() {
            let node = &self.bvh2.nodes[i];
            if node.is_leaf() {
                let first = node.first_index as usize;
                self.out
                    .primitives
                    .extend(&self.bvh2.primitive_indices[first..first + node.prim_count as usize]);
            } else {
                let first = node.first_index as usize;
                pending.extend([first + 1, first]);
            }
        }
    }

    /// Builds the wide node for binary node `root` (opened as described in the module doc) at
    /// index `at` of the output, and its subtrees, iteratively.
    fn collapse(&mut self) {
        self.out.nodes.push(Node8::empty());
        // (binary node, wide node index to fill, depth)
        let mut pending = vec![(0usize, 0usize, 0usize)];
        while let Some((binary, at, depth)) = pending.pop() {
            self.out.max_depth = self.out.max_depth.max(depth);
            let nodes = &self.bvh2.nodes;
            let mut lanes = vec![binary];
            loop {
                if lanes.len() == WIDTH {
                    break;
                }
                let widest = lanes
                    .iter()
                    .enumerate()
                    .filter(|&(_, &n)| !self.leaf[n])
                    .max_by(|a, b| {
                        let area = |n: usize| nodes[n].aabb().half_area();
                        area(*a.1).total_cmp(&area(*b.1)).then(b.0.cmp(&a.0))
                    })
                    .map(|(k, _)| k);
                let Some(k) = widest else { break };
                let first = nodes[lanes[k]].first_index as usize;
                lanes[k] = first;
                lanes.insert(k + 1, first + 1);
            }
            let mut node = Node8::empty();
            let mut children = Vec::new();
            for (lane, &n) in lanes.iter().enumerate() {
                let aabb = *nodes[n].aabb();
                if self.leaf[n] {
                    let start = self.out.primitives.len() as u32;
                    self.gather(n);
                    let count = self.out.primitives.len() as u32 - start;
                    node.set_lane(lane, &aabb, start, count as u8);
                } else {
                    let index = self.out.nodes.len();
                    self.out.nodes.push(Node8::empty());
                    node.set_lane(lane, &aabb, index as u32, 0);
                    children.push((n, index, depth + 1));
                }
            }
            self.out.nodes[at] = node;
            // Depth first, first lane first: push in reverse.
            pending.extend(children.into_iter().rev());
        }
    }
}

/// Collapses a non-empty binary tree into the 8-wide layout, with at most
/// `max_leaf.clamp(1, MAX_LEAF)` triangles per leaf.
pub(crate) fn collapse(bvh2: &Bvh2, max_leaf: usize) -> Wide {
    let mut c = Collapser {
        bvh2,
        count: vec![0; bvh2.nodes.len()],
        leaf: vec![false; bvh2.nodes.len()],
        out: Wide {
            nodes: Vec::new(),
            primitives: Vec::with_capacity(bvh2.primitive_indices.len()),
            max_depth: 0,
        },
    };
    c.decide(max_leaf.clamp(1, MAX_LEAF));
    c.collapse();
    c.out
}
