//! The 8-wide BVH with uncompressed `f32` child boxes that the queries traverse: obvhs's CWBVH
//! over its binary tree, with the 8-bit child boxes replaced by exact `f32` ones.
//!
//! # Data layout
//!
//! ```text
//!   Node8 (256 bytes, 64-byte aligned, four cache lines):
//!     bounds[6][8]  f32   per plane, per child lane: min x, max x, min y, max y, min z, max z
//!     child[8]      u32   inner child: index of its Node8; leaf: index of its first triangle
//!     count[8]      u8    0: inner child; 1..=3: leaf of that many triangles;
//!                         EMPTY: unused lane (bounds min = +inf, max = -inf)
//!     (24 bytes of padding)
//! ```
//!
//! The node test of [`crate::simd`] reads one plane of all eight lanes as one 256-bit load. Leaf
//! triangles are contiguous in the scene's triangle array, in depth-first order of the tree.
//!
//! # Collapse
//!
//! obvhs's `bvh2_to_cwbvh` chooses the wide nodes: the SAH-optimal collapse of the binary tree
//! into nodes of up to 8 children and leaves of up to 3 triangles (Ylitie et al.'s dynamic
//! program), with each node's exact box kept (`include_exact_node_aabbs`). [`from_cwbvh`] then
//! replaces the CWBVH's 8-bit child boxes by those exact boxes (a leaf's box is the union of its
//! triangles' boxes, clipped to its node's box: with spatial splits a leaf holds pieces of
//! triangles) in the layout above; the nodes, their order and the leaves stay obvhs's.
//! On the benchmark room (best preset) against a greedy collapse of the same tree (open the
//! largest child until 8, leaves by SAH): 58k nodes instead of 66k, 13.7 node visits and 6.0
//! triangle tests per closest-hit ray instead of 13.8 and 8.8, 10.5 and 3.3 per shadow ray
//! instead of 10.9 and 5.0, and 10 to 20% more shadow rays per second in 7 of 8 alternating
//! rounds (closest hits even).
//!
//! # Why this representation?
//!
//! obvhs's CWBVH stores child boxes as 8-bit offsets in a parent frame (80-byte nodes): made for
//! GPUs, where bandwidth is scarce. On a CPU the 48 `u8 -> f32` conversions of each node cost
//! more than the 3.2x larger node's memory traffic (issue 13: 276 instructions per visited
//! CWBVH node against Embree's 110). Uncompressed boxes in planes of eight make the test of all
//! children about twenty AVX instructions.
//!
//! # References
//!
//! - H. Ylitie, T. Karras, S. Laine, "Efficient Incoherent Ray Traversal on GPUs Through
//!   Compressed Wide BVHs", HPG 2017 (the collapse).
//! - I. Wald, C. Benthin, S. Boulos, "Getting rid of packets: efficient SIMD single-ray
//!   traversal using multi-branching BVHs", IEEE RT 2008.
//! - I. Wald et al., "Embree: A Kernel Framework for Efficient CPU Ray Tracing", ACM TOG 33(4),
//!   2014.

use obvhs::{aabb::Aabb, cwbvh::CwBvh, triangle::Triangle};

/// Most triangles in one leaf (obvhs's CWBVH limit).
pub(crate) const MAX_LEAF: usize = 3;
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

/// The wide tree of obvhs's CWBVH `cw` over `tris`, which must have been converted with
/// `include_exact_node_aabbs` (see the module doc).
pub(crate) fn from_cwbvh(cw: &CwBvh, tris: &[Triangle]) -> Wide {
    let exact = cw
        .exact_node_aabbs
        .as_ref()
        .expect("the CWBVH is converted with exact node boxes");
    let mut nodes = Vec::with_capacity(cw.nodes.len());
    for (index, node) in cw.nodes.iter().enumerate() {
        let mut out = Node8::empty();
        for c in 0..8 {
            if node.imask & (1 << c) != 0 {
                let child = node.child_node_index(c);
                out.set_lane(c, &exact[child as usize], child, 0);
            } else if !node.is_child_empty(c) {
                let (start, count) = node.child_primitives(c);
                let mut aabb = Aabb::empty();
                for p in start..start + count {
                    let t = &tris[cw.primitive_indices[p as usize] as usize];
                    aabb.extend(t.v0);
                    aabb.extend(t.v1);
                    aabb.extend(t.v2);
                }
                // With spatial splits a leaf holds pieces of its triangles, all inside the
                // node's box: clipping to it keeps the leaf box around its pieces.
                let aabb = aabb.intersection(&exact[index]);
                out.set_lane(c, &aabb, start, count as u8);
            }
        }
        nodes.push(out);
    }
    let mut max_depth = 0;
    let mut pending = vec![(0usize, 0usize)];
    while let Some((i, d)) = pending.pop() {
        max_depth = max_depth.max(d);
        for c in 0..8 {
            if nodes[i].count[c] == 0 {
                pending.push((nodes[i].child[c] as usize, d + 1));
            }
        }
    }
    Wide {
        nodes,
        primitives: cw.primitive_indices.clone(),
        max_depth,
    }
}
