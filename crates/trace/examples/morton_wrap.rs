//! The diagnosis of issue 13's tree: obvhs's PLOC binary tree over `RoomScene::benchmark()` as
//! obvhs's own `PlocBuilder::build` makes it, and with the Morton bounds padded the way
//! `trace::Scene::build` pads them (`scene::morton_bounds`), per obvhs preset: the inner-node
//! SAH (sum of the inner nodes' half areas over the root's), the depth, and the node visits and
//! triangle tests per ray of a plain closest-hit traversal on the exact binary boxes (nearest
//! child first, a popped child skipped once a closer hit is known), on 20k of the benchmark's GI
//! rays. Counts, so independent of the machine's load.
//!
//! `cargo run --release -p trace --example morton_wrap`
//!
//! obvhs encodes `floor(c * 2^b)` of each box centre `c` normalized to `[0, 1]` over the boxes'
//! bounds, masked to `b` bits: a centre on the upper bound (the ceiling and two walls of the
//! room) becomes 0, and PLOC pairs those triangles with the ones of the opposite face.

use glam::{Vec3, Vec3A};
use obvhs::{
    BvhBuildParams,
    aabb::Aabb,
    bvh2::{Bvh2, node::Bvh2Node, reinsertion::ReinsertionOptimizer},
    ploc::{PlocBuilder, PlocSearchDistance},
    triangle::Triangle,
};
use trace::{
    Ray,
    procedural::{RoomScene, surface_rays},
};

fn half_area(a: &Aabb) -> f64 {
    let d = (a.max - a.min).as_dvec3();
    d.x * d.y + d.y * d.z + d.z * d.x
}

/// Inner-node SAH and depth.
fn sah_and_depth(b: &Bvh2) -> (f64, usize) {
    let root = half_area(b.nodes[0].aabb());
    let (mut sah, mut depth) = (0.0, 0);
    let mut pending = vec![(0usize, 0usize)];
    while let Some((i, d)) = pending.pop() {
        depth = depth.max(d);
        let n = &b.nodes[i];
        if !n.is_leaf() {
            sah += half_area(n.aabb()) / root;
            let first = n.first_index as usize;
            pending.extend([(first, d + 1), (first + 1, d + 1)]);
        }
    }
    (sah, depth)
}

/// Entry distance of a box, or infinity when the ray misses it before `t_max`.
fn slab(a: &Aabb, o: Vec3A, inv: Vec3A, t_max: f32) -> f32 {
    let (t1, t2) = ((a.min - o) * inv, (a.max - o) * inv);
    let near = t1.min(t2).max_element().max(0.0);
    let far = t1.max(t2).min_element();
    if near <= far && near <= t_max {
        near
    } else {
        f32::INFINITY
    }
}

/// Node visits and triangle tests per ray.
fn visits(b: &Bvh2, tris: &[Triangle], rays: &[Ray]) -> (f64, f64) {
    let (mut nodes, mut tests) = (0u64, 0u64);
    for r in rays {
        let o = Vec3A::from(r.origin);
        let inv = Vec3A::ONE / Vec3A::from(r.direction);
        let ray = obvhs::ray::Ray::new(o, r.direction.into(), 0.0, f32::INFINITY);
        let mut t_max = f32::INFINITY;
        let mut stack = vec![(0usize, 0.0f32)];
        while let Some((i, t_near)) = stack.pop() {
            if t_near > t_max {
                continue;
            }
            nodes += 1;
            let n = &b.nodes[i];
            if n.is_leaf() {
                for k in n.first_index..n.first_index + n.prim_count {
                    tests += 1;
                    t_max =
                        t_max.min(tris[b.primitive_indices[k as usize] as usize].intersect(&ray));
                }
                continue;
            }
            let (l, r) = (n.first_index as usize, n.first_index as usize + 1);
            let (tl, tr) = (
                slab(b.nodes[l].aabb(), o, inv, t_max),
                slab(b.nodes[r].aabb(), o, inv, t_max),
            );
            let mut children = [(l, tl), (r, tr)];
            if tl < tr {
                children.swap(0, 1);
            }
            stack.extend(children.into_iter().filter(|c| c.1.is_finite()));
        }
    }
    let n = rays.len() as f64;
    (nodes as f64 / n, tests as f64 / n)
}

/// PLOC over `tris` with obvhs's own bounds (`padded = false`) or the padded ones, then
/// obvhs's reinsertion, as `trace` calls them (without pre-splits: nothing here is large).
fn build(tris: &[Triangle], p: &BvhBuildParams, padded: bool) -> Bvh2 {
    let indices: Vec<u32> = (0..tris.len() as u32).collect();
    let mut bvh = if padded {
        let mut total = Aabb::empty();
        for t in tris {
            let a = t.aabb();
            total.extend(a.min);
            total.extend(a.max);
        }
        let raised = total.max + (total.max - total.min) * 1e-5;
        total.max = raised.max(Vec3A::from(total.max.to_array().map(f32::next_up)));
        let mut bvh = Bvh2::zeroed(tris.len());
        let mut builder = PlocBuilder::with_capacity(tris.len());
        builder.current_nodes = tris
            .iter()
            .zip(&indices)
            .map(|(t, &i)| Bvh2Node::new(t.aabb(), 1, i))
            .collect();
        bvh.primitive_indices = indices;
        let (s, d) = (p.sort_precision, p.search_depth_threshold);
        match p.ploc_search_distance {
            PlocSearchDistance::Minimum => {
                builder.build_ploc_from_leaves::<1, false>(&mut bvh, total, s, d)
            }
            PlocSearchDistance::Medium => {
                builder.build_ploc_from_leaves::<14, false>(&mut bvh, total, s, d)
            }
            PlocSearchDistance::High => {
                builder.build_ploc_from_leaves::<24, false>(&mut bvh, total, s, d)
            }
            other => panic!("no preset uses {other:?}"),
        }
        bvh
    } else {
        PlocBuilder::with_capacity(tris.len()).build(
            p.ploc_search_distance,
            tris,
            indices,
            p.sort_precision,
            p.search_depth_threshold,
        )
    };
    ReinsertionOptimizer::default().run(&mut bvh, p.reinsertion_batch_ratio, None);
    bvh
}

fn main() {
    let all = RoomScene::benchmark().triangles();
    let tris: Vec<Triangle> = all
        .iter()
        .filter(|t| (t[1] - t[0]).cross(t[2] - t[0]).normalize_or_zero() != Vec3::ZERO)
        .map(|t| Triangle {
            v0: t[0].into(),
            v1: t[1].into(),
            v2: t[2].into(),
        })
        .collect();
    let rays = surface_rays(&all, 20_000, 1);
    println!(
        "| obvhs preset | Morton bounds | inner SAH | depth | node visits per ray | triangle tests per ray |"
    );
    println!("|---|---|---|---|---|---|");
    for (name, p) in [
        ("fastest_build", BvhBuildParams::fastest_build()),
        ("medium_build", BvhBuildParams::medium_build()),
        ("slow_build", BvhBuildParams::slow_build()),
    ] {
        for padded in [false, true] {
            let bvh = build(&tris, &p, padded);
            let (sah, depth) = sah_and_depth(&bvh);
            let (nodes, tests) = visits(&bvh, &tris, &rays);
            let bounds = if padded { "padded" } else { "obvhs's" };
            println!("| {name} | {bounds} | {sah:.1} | {depth} | {nodes:.1} | {tests:.1} |");
        }
    }
}
