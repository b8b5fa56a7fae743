//! Scene-level tests: BVH against brute force, filters, facing, robustness, batches.

use glam::{DVec3, Vec3};
use proptest::prelude::*;

use crate::{
    BatchOrder, BuildQuality, ErrorKind, Ray, Scene,
    procedural::{RoomScene, SplitMix64, surface_rays},
};

fn build(tris: &[[Vec3; 3]], quality: BuildQuality) -> Scene {
    let scene = Scene::build(tris, quality).expect("scene builds");
    scene.validate().expect("scene is valid");
    scene
}

/// Moller-Trumbore in f64 (an independent reference for the f32 watertight test): `(t, b1, b2)`
/// of the ray's line and the triangle's plane, or `None` when they are parallel.
fn reference_intersect(ray: &Ray, tri: &[Vec3; 3]) -> Option<(f64, f64, f64)> {
    let [v0, v1, v2] = tri.map(|v| v.as_dvec3());
    let (o, d) = (ray.origin.as_dvec3(), ray.direction.as_dvec3());
    let (e1, e2) = (v1 - v0, v2 - v0);
    let p = d.cross(e2);
    let det = e1.dot(p);
    if det.abs() < 1e-12 * e1.length() * e2.length() * d.length() {
        return None;
    }
    let s = o - v0;
    let b1 = s.dot(p) / det;
    let q = s.cross(e1);
    let b2 = d.dot(q) / det;
    Some((e2.dot(q) / det, b1, b2))
}

/// Random triangles in `[-10, 10]^3` (a few of them degenerate on purpose: the strategy may
/// repeat a vertex).
fn triangles(max: usize) -> impl Strategy<Value = Vec<[Vec3; 3]>> {
    let v = || (-10.0f32..10.0, -10.0f32..10.0, -10.0f32..10.0).prop_map(Vec3::from);
    prop::collection::vec(
        (v(), v(), v(), 0u8..20)
            .prop_map(|(a, b, c, k)| if k == 0 { [a, a, c] } else { [a, b, c] }),
        1..max,
    )
}

/// Random rays: origin in `[-12, 12]^3`, direction random or (one time in four) along an axis,
/// where the slab test's handling of zero components matters.
fn rays(count: usize) -> impl Strategy<Value = Vec<Ray>> {
    let ray = (
        (-12.0f32..12.0, -12.0f32..12.0, -12.0f32..12.0),
        (-1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0),
        0u8..8,
    )
        .prop_map(|(o, d, axis)| {
            let d = Vec3::from(d);
            let d = match axis {
                0 => Vec3::new(d.x.signum(), 0.0, 0.0),
                1 => Vec3::new(0.0, d.y.signum(), 0.0),
                2 => Vec3::new(0.0, 0.0, -d.z.signum()),
                _ if d == Vec3::ZERO => Vec3::X,
                _ => d,
            };
            Ray::new(Vec3::from(o), d)
        });
    prop::collection::vec(ray, count)
}

/// An alpha-test-like filter that depends on the triangle and the hit point.
fn holes(triangle: u32, u: f32, v: f32) -> bool {
    !triangle.is_multiple_of(3) || u + 0.5 * v < 0.4
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// The BVH finds exactly what testing every triangle finds (same intersection routine, same
    /// rule for ties): bit-identical t and the same triangle. Holds for every preset, with and
    /// without a filter, on the heap-stack path and with the scalar node test.
    #[test]
    fn bvh_matches_brute_force(tris in triangles(160), rays in rays(48)) {
        for (name, quality) in BuildQuality::all() {
            let mut scene = build(&tris, quality);
            for pass in 0..3 {
                match pass {
                    1 => scene.force_heap_stack(),
                    2 => scene.force_scalar(),
                    _ => {}
                }
                for ray in &rays {
                    for filtered in [false, true] {
                        let filter = |t, u, v| !filtered || holes(t, u, v);
                        let got = scene.closest_hit(ray, f32::INFINITY, filter);
                        let want = scene.brute_force_closest(ray, f32::INFINITY, filter);
                        prop_assert_eq!(
                            got.map(|h| (h.triangle, h.t.to_bits())),
                            want.map(|(tri, t)| (tri, t.to_bits())),
                            "{} pass {} {:?}", name, pass, ray
                        );
                        prop_assert_eq!(scene.occluded(ray, f32::INFINITY, filter), want.is_some());
                    }
                }
            }
        }
    }

    /// Against an independent f64 Moller-Trumbore: where no triangle is within 1e-4 (in
    /// barycentrics) of an edge, nor two hits within 1e-3 in t, the closest triangle is the same
    /// and t agrees to 1e-4 relative; the reported barycentrics agree to 1e-3.
    #[test]
    fn closest_hit_matches_f64_reference(tris in triangles(80), rays in rays(64)) {
        let scene = build(&tris, BuildQuality::balanced());
        for ray in &rays {
            let mut hits = Vec::new();
            let mut ambiguous = false;
            for (i, tri) in tris.iter().enumerate() {
                if (tri[1] - tri[0]).cross(tri[2] - tri[0]).normalize_or_zero() == Vec3::ZERO {
                    continue;
                }
                if let Some((t, b1, b2)) = reference_intersect(ray, tri) {
                    let margin = b1.min(b2).min(1.0 - b1 - b2);
                    if t > -1e-3 && margin.abs() < 1e-4 {
                        ambiguous = true;
                    }
                    if t >= 0.0 && margin >= 0.0 {
                        hits.push((t, i as u32, b1, b2));
                    }
                }
            }
            hits.sort_by(|a, b| a.0.total_cmp(&b.0));
            if ambiguous || (hits.len() > 1 && hits[1].0 - hits[0].0 < 1e-3) {
                continue;
            }
            let got = scene.closest_hit_opaque(ray, f32::INFINITY);
            match (got, hits.first()) {
                (None, None) => {}
                (Some(h), Some(&(t, tri, b1, b2))) => {
                    prop_assert_eq!(h.triangle, tri);
                    prop_assert!((f64::from(h.t) - t).abs() <= 1e-4 * t.max(1.0), "{} vs {}", h.t, t);
                    prop_assert!((f64::from(h.u) - b1).abs() < 1e-3 && (f64::from(h.v) - b2).abs() < 1e-3);
                    let p = ray.at(h.t);
                    let q = tris[tri as usize];
                    let interpolated = q[0] * (1.0 - h.u - h.v) + q[1] * h.u + q[2] * h.v;
                    prop_assert!((p - interpolated).length() < 1e-3 * p.length().max(1.0));
                }
                (got, want) => prop_assert!(false, "{ray:?}: {got:?} vs {want:?}"),
            }
        }
    }

    /// `occluded` answers exactly `closest_hit(..).is_some()` for the same filter and range,
    /// and the batches agree with single queries in both orders.
    #[test]
    fn occluded_agrees_with_closest_hit(tris in triangles(120), rays in rays(64), t_max in 0.5f32..30.0) {
        let scene = build(&tris, BuildQuality::fastest());
        let mut batch_hits = vec![None; rays.len()];
        let mut batch_occluded = vec![false; rays.len()];
        for order in [BatchOrder::Input, BatchOrder::Sorted] {
            scene.closest_hit_batch(&rays, t_max, holes, order, &mut batch_hits).unwrap();
            scene.occluded_batch(&rays, t_max, holes, order, &mut batch_occluded).unwrap();
            for (i, ray) in rays.iter().enumerate() {
                let hit = scene.closest_hit(ray, t_max, holes);
                prop_assert_eq!(scene.occluded(ray, t_max, holes), hit.is_some());
                prop_assert_eq!(scene.occluded_opaque(ray, t_max), scene.closest_hit_opaque(ray, t_max).is_some());
                prop_assert_eq!(batch_hits[i], hit);
                prop_assert_eq!(batch_occluded[i], hit.is_some());
            }
        }
    }

    /// Scaling the direction by k divides t by k (same triangle): t is in units of |direction|.
    #[test]
    fn t_is_in_units_of_direction_length(tris in triangles(60), rays in rays(32), k in 0.01f32..100.0) {
        let scene = build(&tris, BuildQuality::balanced());
        for ray in &rays {
            let scaled = Ray::new(ray.origin, ray.direction * k);
            if let (Some(a), Some(b)) = (scene.closest_hit_opaque(ray, f32::INFINITY),
                                         scene.closest_hit_opaque(&scaled, f32::INFINITY)) {
                prop_assert!((a.t - b.t * k).abs() <= 1e-4 * a.t.max(1.0));
            }
        }
    }
}

/// A ray through a quad: two triangles on the plane z = 0 with their vertices' (x, y).
fn quad_at(z: f32, ccw: bool) -> [[Vec3; 3]; 2] {
    let p = |x: f32, y: f32| Vec3::new(x, y, z);
    let (a, b, c, d) = (p(-1.0, -1.0), p(1.0, -1.0), p(1.0, 1.0), p(-1.0, 1.0));
    if ccw {
        [[a, b, c], [a, c, d]]
    } else {
        [[a, c, b], [a, d, c]]
    }
}

/// Two quads at z = 1 (triangles 0, 1) and z = 3 (triangles 2, 3) and a ray up the z axis
/// from the origin at (0.25, 0.5): a filter rejecting the first quad makes it invisible, so the
/// ray hits the second at exactly t = 3; rejecting both gives a miss and no occlusion.
#[test]
fn filtered_triangles_are_invisible() {
    let mut tris = quad_at(1.0, true).to_vec();
    tris.extend(quad_at(3.0, true));
    for (_, quality) in BuildQuality::all() {
        let scene = build(&tris, quality);
        let ray = Ray::new(Vec3::new(0.25, 0.5, 0.0), Vec3::Z);
        let first = scene.closest_hit_opaque(&ray, f32::INFINITY).unwrap();
        assert_eq!((first.t, first.triangle / 2), (1.0, 0));
        let behind = scene
            .closest_hit(&ray, f32::INFINITY, |t, _, _| t >= 2)
            .unwrap();
        assert_eq!((behind.t, behind.triangle / 2), (3.0, 1));
        assert!(scene.occluded(&ray, f32::INFINITY, |t, _, _| t >= 2));
        assert!(
            scene
                .closest_hit(&ray, f32::INFINITY, |_, _, _| false)
                .is_none()
        );
        assert!(!scene.occluded(&ray, f32::INFINITY, |_, _, _| false));
        // Stopping before the second quad, with the first filtered out: nothing occludes.
        assert!(!scene.occluded(&ray, 2.0, |t, _, _| t >= 2));
    }
}

/// front_face is true when the ray meets the counter-clockwise side. For the CCW quad (normal
/// +z) a ray going down is front-facing and a ray going up is not; the CW quad (normal -z) is
/// the opposite. The normal is the CCW one, unit, whichever side is hit.
#[test]
fn front_face_for_both_windings() {
    for ccw in [true, false] {
        let scene = build(&quad_at(0.0, ccw), BuildQuality::balanced());
        let normal = if ccw { Vec3::Z } else { Vec3::NEG_Z };
        for (origin_z, dir) in [(2.0, Vec3::NEG_Z), (-2.0, Vec3::Z)] {
            let ray = Ray::new(Vec3::new(0.3, -0.2, origin_z), dir);
            let hit = scene.closest_hit_opaque(&ray, f32::INFINITY).unwrap();
            assert_eq!(hit.geometric_normal, normal);
            assert_eq!(hit.front_face, dir.dot(normal) < 0.0, "ccw {ccw} dir {dir}");
            assert_eq!(hit.t, 2.0);
        }
    }
}

/// An empty scene (no triangles, or only dropped ones) builds, validates, and every query
/// misses.
#[test]
fn empty_scene_misses_everything() {
    let degenerate = [
        [Vec3::ZERO, Vec3::X, Vec3::X * 2.0],
        [Vec3::NAN, Vec3::X, Vec3::Y],
    ];
    for tris in [&[][..], &degenerate[..]] {
        let scene = build(tris, BuildQuality::balanced());
        assert!(scene.is_empty() && scene.bounds().is_none());
        let rays = [
            Ray::new(Vec3::ZERO, Vec3::X),
            Ray::new(Vec3::ONE, Vec3::NEG_Y),
        ];
        for ray in &rays {
            assert!(scene.closest_hit_opaque(ray, f32::INFINITY).is_none());
            assert!(!scene.occluded_opaque(ray, f32::INFINITY));
        }
        let mut out = vec![None; 2];
        scene
            .closest_hit_batch(
                &rays,
                f32::INFINITY,
                crate::accept_all,
                BatchOrder::Sorted,
                &mut out,
            )
            .unwrap();
        assert_eq!(out, vec![None, None]);
    }
}

/// NaN, infinite, collinear and repeated-vertex triangles are dropped and counted; the good
/// ones keep their input indices; random rays trace without panic and never report a dropped
/// triangle.
#[test]
fn bad_triangles_are_dropped() {
    let good = quad_at(0.0, true);
    let tris = vec![
        [Vec3::NAN, Vec3::X, Vec3::Y],
        good[0],
        [Vec3::ZERO, Vec3::X, Vec3::X * 3.0],
        [Vec3::INFINITY, Vec3::X, Vec3::Y],
        [Vec3::ONE, Vec3::ONE, Vec3::Y],
        good[1],
        [Vec3::new(0.0, f32::NAN, 0.0), Vec3::X, Vec3::Y],
    ];
    let scene = build(&tris, BuildQuality::best());
    let s = scene.stats();
    assert_eq!((s.input_triangles, s.kept_triangles), (7, 2));
    assert_eq!((s.dropped_non_finite, s.dropped_degenerate), (3, 2));
    let mut rng = SplitMix64::new(5);
    for _ in 0..2000 {
        let o = Vec3::new(
            rng.range(-2.0, 2.0),
            rng.range(-2.0, 2.0),
            rng.range(-2.0, 2.0),
        );
        let d = Vec3::new(
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
        );
        if let Some(hit) = scene.closest_hit_opaque(&Ray::new(o, d), f32::INFINITY) {
            assert!(hit.triangle == 1 || hit.triangle == 5, "{hit:?}");
            assert!(hit.t.is_finite() && hit.geometric_normal == Vec3::Z);
        }
    }
    // Straight down through the quad's diagonal (shared by triangles 1 and 5): a hit.
    let hit = scene.closest_hit_opaque(
        &Ray::new(Vec3::new(0.2, 0.2, 1.0), Vec3::NEG_Z),
        f32::INFINITY,
    );
    assert_eq!(hit.map(|h| h.t), Some(1.0));
}

/// Invalid rays miss and say why; a t_max below t_min or NaN misses.
#[test]
fn invalid_rays_miss() {
    let scene = build(&quad_at(0.0, true), BuildQuality::balanced());
    let ok = Ray::new(Vec3::new(0.1, 0.1, 1.0), Vec3::NEG_Z);
    assert!(ok.validate().is_ok());
    for bad in [
        Ray::new(Vec3::NAN, Vec3::NEG_Z),
        Ray::new(Vec3::Z, Vec3::ZERO),
        Ray::new(Vec3::Z, Vec3::new(0.0, f32::INFINITY, -1.0)),
        ok.with_t_min(-1.0),
        ok.with_t_min(f32::NAN),
    ] {
        assert_eq!(bad.validate().unwrap_err().kind(), ErrorKind::InvalidRay);
        assert!(scene.closest_hit_opaque(&bad, f32::INFINITY).is_none());
        assert!(!scene.occluded_opaque(&bad, f32::INFINITY));
    }
    assert!(scene.closest_hit_opaque(&ok, f32::NAN).is_none());
    assert!(scene.closest_hit_opaque(&ok.with_t_min(0.5), 0.4).is_none());
    let mut out = vec![None; 1];
    let err = scene
        .closest_hit_batch(
            &[ok, ok],
            f32::INFINITY,
            crate::accept_all,
            BatchOrder::Input,
            &mut out,
        )
        .unwrap_err();
    assert_eq!(err.kind(), ErrorKind::LengthMismatch);
}

/// Five planes at z = 1..=5 and a ray up the z axis: the hit is the first plane with t in
/// `[t_min, t_max]`. Both ends are inclusive: with `t_min` or `t_max` set to the exact t the
/// unbounded query reports (t of the watertight test is within a few ulps of the plane's z),
/// the same hit comes back.
#[test]
fn t_min_and_t_max_are_respected() {
    let tris: Vec<[Vec3; 3]> = (1..=5).flat_map(|z| quad_at(z as f32, true)).collect();
    let scene = build(&tris, BuildQuality::balanced());
    let ray = Ray::new(Vec3::new(0.3, 0.4, 0.0), Vec3::Z);
    let t = |ray: &Ray, t_max: f32| scene.closest_hit_opaque(ray, t_max).map(|h| h.t);
    let near = |got: Option<f32>, want: f32| got.is_some_and(|t| (t - want).abs() < 1e-5);
    assert!(near(t(&ray, f32::INFINITY), 1.0));
    assert!(near(t(&ray.with_t_min(2.5), f32::INFINITY), 3.0));
    assert_eq!(t(&ray.with_t_min(2.5), 2.9), None);
    assert_eq!(t(&ray.with_t_min(5.5), f32::INFINITY), None);
    let exact = t(&ray.with_t_min(3.5), f32::INFINITY).unwrap();
    assert!(near(Some(exact), 4.0));
    assert_eq!(t(&ray.with_t_min(exact), f32::INFINITY), Some(exact));
    assert_eq!(t(&ray.with_t_min(3.5), exact), Some(exact));
    assert_eq!(t(&ray.with_t_min(exact), exact), Some(exact));
    assert_eq!(t(&ray.with_t_min(3.5), exact.next_down()), None);
    assert_eq!(t(&ray.with_t_min(exact.next_up()), 4.5), None);
    assert!(!scene.occluded_opaque(&ray.with_t_min(1.1), 1.9));
    assert!(scene.occluded_opaque(&ray.with_t_min(1.1), 2.1));
}

/// Hits closer than 1e-4 are found: a ray starting 1e-6 above a plane hits it at t = 1e-6.
/// (obvhs's own box test clips at t >= 1e-4 and misses this.)
#[test]
fn very_close_hits_are_found() {
    let scene = build(&quad_at(0.0, true), BuildQuality::balanced());
    for d in [Vec3::NEG_Z, Vec3::new(0.3, 0.2, -1.0)] {
        let ray = Ray::new(Vec3::new(0.1, 0.1, 1e-6), d);
        let hit = scene.closest_hit_opaque(&ray, f32::INFINITY).unwrap();
        assert!((hit.t - 1e-6).abs() < 1e-12, "{}", hit.t);
    }
}

/// Watertightness on a grid: a 24 x 24 height field of jittered quads (2 triangles each,
/// shared vertices bit-identical). Rays from above and below aimed exactly at grid vertices
/// and at points on shared edges must all hit: the surface covers its whole domain, so a miss
/// would be a ray slipping through a crack.
#[test]
fn shared_edges_are_watertight() {
    let n = 24;
    let mut rng = SplitMix64::new(11);
    let mut grid = vec![Vec3::ZERO; (n + 1) * (n + 1)];
    for j in 0..=n {
        for i in 0..=n {
            let jitter = |rng: &mut SplitMix64| {
                if i == 0 || i == n || j == 0 || j == n {
                    0.0
                } else {
                    rng.range(-0.3, 0.3)
                }
            };
            let (jx, jy) = (jitter(&mut rng), jitter(&mut rng));
            grid[j * (n + 1) + i] = Vec3::new(i as f32 + jx, j as f32 + jy, rng.range(-0.2, 0.2));
        }
    }
    let p = |i: usize, j: usize| grid[j * (n + 1) + i];
    let mut tris = Vec::new();
    for j in 0..n {
        for i in 0..n {
            tris.push([p(i, j), p(i + 1, j), p(i + 1, j + 1)]);
            tris.push([p(i, j), p(i + 1, j + 1), p(i, j + 1)]);
        }
    }
    // Every interior edge: right, up and the diagonal of each cell.
    let mut targets = Vec::new();
    for j in 1..n - 1 {
        for i in 1..n - 1 {
            let a = p(i, j);
            targets.push(a);
            for b in [p(i + 1, j), p(i, j + 1), p(i + 1, j + 1)] {
                for s in [0.5f32, 1.0 / 3.0, 0.125, 0.9] {
                    targets.push(a + s * (b - a));
                }
            }
        }
    }
    for (_, quality) in BuildQuality::all() {
        let scene = build(&tris, quality);
        let mut misses = 0;
        for (k, &target) in targets.iter().enumerate() {
            for side in [1.0f32, -1.0] {
                let offset = Vec3::new(rng.range(-3.0, 3.0), rng.range(-3.0, 3.0), 4.0 * side);
                // Every fourth ray is vertical: zero x and y direction components.
                let origin = if k % 4 == 0 {
                    target + Vec3::Z * 4.0 * side
                } else {
                    target + offset
                };
                let ray = Ray::new(origin, target - origin);
                if scene.closest_hit_opaque(&ray, f32::INFINITY).is_none() {
                    misses += 1;
                }
                if !scene.occluded_opaque(&ray, 2.0) {
                    misses += 1;
                }
            }
        }
        assert_eq!(
            misses,
            0,
            "{} rays of {} slipped through",
            misses,
            4 * targets.len()
        );
    }
}

/// On the small room scene with GI-like rays from its surfaces, the BVH agrees with brute force
/// for every ray (the room is closed, so nearly every ray hits: this checks real hits, not misses),
/// the build is deterministic (twice the same input gives the same hits), and the scalar node
/// test gives the same hits as the SIMD one.
#[test]
fn room_scene_matches_brute_force() {
    let tris = RoomScene::small().triangles();
    let scene = build(&tris, BuildQuality::balanced());
    let again = build(&tris, BuildQuality::balanced());
    let mut scalar = again.clone();
    scalar.force_scalar();
    let rays = surface_rays(&tris, 600, 21);
    let mut hits = 0;
    for ray in &rays {
        let got = scene.closest_hit_opaque(ray, f32::INFINITY);
        assert_eq!(got, again.closest_hit_opaque(ray, f32::INFINITY));
        assert_eq!(got, scalar.closest_hit_opaque(ray, f32::INFINITY));
        let want = scene.brute_force_closest(ray, f32::INFINITY, crate::accept_all);
        assert_eq!(got.map(|h| h.t.to_bits()), want.map(|w| w.1.to_bits()));
        hits += usize::from(got.is_some());
    }
    // Rays start 1e-3 inside a closed room; only rays leaving a box or sphere corner at a
    // grazing angle could escape, and none does.
    assert_eq!(hits, rays.len());
    assert!(
        scene.stats().dropped_degenerate > 0,
        "the sphere poles are dropped"
    );
}

/// A brute-force check of the reference itself: straight down onto the triangle (0,0,0),
/// (1,0,0), (0,1,0) from (0.25, 0.5, 2) is t = 2, b1 = 0.25, b2 = 0.5.
#[test]
fn reference_is_right() {
    let tri = [Vec3::ZERO, Vec3::X, Vec3::Y];
    let (t, b1, b2) =
        reference_intersect(&Ray::new(Vec3::new(0.25, 0.5, 2.0), Vec3::NEG_Z), &tri).unwrap();
    assert_eq!(DVec3::new(t, b1, b2), DVec3::new(2.0, 0.25, 0.5));
}

/// Of hits at exactly the same distance the lowest input index wins, whatever the tree: three
/// copies of one quad (input triangles 1, 2 / 4, 5 / 7, 8, between unrelated triangles) and rays
/// straight down onto it from random points above report triangle 1 or 2 (the first copy), for
/// every preset and both node tests.
#[test]
fn issue_13_ties_go_to_the_lowest_index() {
    let far = |z: f32| {
        [
            Vec3::new(5.0, 5.0, z),
            Vec3::new(6.0, 5.0, z),
            Vec3::new(5.0, 6.0, z),
        ]
    };
    let q = quad_at(0.0, true);
    let tris = vec![
        far(1.0),
        q[0],
        q[1],
        far(2.0),
        q[0],
        q[1],
        far(3.0),
        q[0],
        q[1],
    ];
    let mut rng = SplitMix64::new(13);
    for (name, quality) in BuildQuality::all() {
        let mut scene = build(&tris, quality);
        for pass in 0..2 {
            if pass == 1 {
                scene.force_scalar();
            }
            for _ in 0..200 {
                let o = Vec3::new(rng.range(-0.9, 0.9), rng.range(-0.9, 0.9), 2.0);
                let hit = scene
                    .closest_hit_opaque(&Ray::new(o, Vec3::NEG_Z), f32::INFINITY)
                    .unwrap();
                assert!(hit.triangle == 1 || hit.triangle == 2, "{name}: {hit:?}");
                assert_eq!(hit.t, 2.0);
            }
        }
    }
}

/// Spatial pre-splits (`best`): a few long slanted triangles across the whole scene among many
/// small ones are split into pieces in several leaves (more leaf references than triangles). The tree stays
/// valid and every ray finds what brute force finds, including hits on the big triangles far
/// from the piece a leaf box was built around.
#[test]
fn split_triangles_are_found_from_every_leaf() {
    let mut tris = Vec::new();
    let mut rng = SplitMix64::new(23);
    for _ in 0..400 {
        let c = Vec3::new(
            rng.range(-8.0, 8.0),
            rng.range(-8.0, 8.0),
            rng.range(-8.0, 8.0),
        );
        tris.push([
            c,
            c + Vec3::new(0.3, 0.0, 0.1),
            c + Vec3::new(0.0, 0.3, -0.1),
        ]);
    }
    // Long slanted slivers along the box diagonals: their boxes are the whole scene, so the
    // pre-split cuts them into pieces with much smaller boxes.
    for k in 0..4 {
        let s = [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)][k];
        let a = Vec3::new(-10.0 * s.0, -10.0 * s.1, -10.0);
        let b = -a;
        tris.push([a, b, b + Vec3::new(0.0, 0.0, -3.0)]);
    }
    let scene = build(&tris, BuildQuality::best());
    assert!(
        scene.stats().references > scene.stats().kept_triangles,
        "the big triangles are split: {:?}",
        scene.stats()
    );
    let mut big_hits = 0;
    for _ in 0..3000 {
        let o = Vec3::new(
            rng.range(-9.0, 9.0),
            rng.range(-9.0, 9.0),
            rng.range(-9.0, 9.0),
        );
        let d = Vec3::new(
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
        );
        let ray = Ray::new(o, d);
        let got = scene.closest_hit_opaque(&ray, f32::INFINITY);
        let want = scene.brute_force_closest(&ray, f32::INFINITY, crate::accept_all);
        assert_eq!(got.map(|h| (h.triangle, h.t)), want, "{ray:?}");
        assert_eq!(scene.occluded_opaque(&ray, f32::INFINITY), want.is_some());
        big_hits += usize::from(got.is_some_and(|h| h.triangle >= 400));
    }
    assert!(big_hits > 100, "{big_hits} hits on the big triangles");
}
